//! Just-in-time frames for an unthrottled rig: carve asks capture for the next frame set late
//! enough that its silhouettes reach fit just as fit becomes free, instead of waiting in the
//! queue (that wait is end-to-end latency and buys no throughput: fit is the slowest stage).
//!
//! Fit says when it takes a frame ("taken"); the ideal moment to ask for the next one is a
//! fit's duration later minus the time capture and carve's maps need. Neither is known in
//! advance and both vary, so the delay is learned from what each pose reports: its queue (fit's
//! start − carve's send). A queue under `SHORT_QUEUE_NS` means fit (nearly) waited for the
//! frame — throughput lost — and shortens the delay by a large step; any other lengthens it
//! by a small one. The delay settles where only `IDLE_SHARE` of the frames come that late (a
//! quantile tracker), so latency falls without costing throughput.

/// A queue this short means fit waited, or nearly (ns).
pub const SHORT_QUEUE_NS: i64 = 150_000;
/// Share of frames allowed to arrive that late.
pub const IDLE_SHARE: f64 = 0.05;
/// Step (ns) on a late frame; an early one lengthens the delay by IDLE_SHARE/(1 − IDLE_SHARE)
/// of it.
const STEP_NS: f64 = 200_000.0;
/// Largest delay (ns): a frame is never asked for later than this after "taken".
pub const MAX_DELAY_NS: i64 = 20_000_000;

#[derive(Clone, Debug, Default)]
pub struct Pacing {
    delay_ns: f64,
}

impl Pacing {
    /// How long after "taken" to ask for the next frame set.
    pub fn delay_ns(&self) -> u64 {
        self.delay_ns as u64
    }

    /// One pose's queue: fit took the frame `queue_ns` after carve sent it.
    pub fn observe(&mut self, queue_ns: i64) {
        let step = if queue_ns < SHORT_QUEUE_NS {
            -STEP_NS
        } else {
            STEP_NS * IDLE_SHARE / (1.0 - IDLE_SHARE)
        };
        self.delay_ns = (self.delay_ns + step).clamp(0.0, MAX_DELAY_NS as f64);
    }

    /// Back to asking at once (e.g. fit restarted).
    pub fn reset(&mut self) {
        self.delay_ns = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simulated pipeline with jitter: fit takes `fit` ns a frame ± 10 %, a frame's
    /// silhouettes are sent `lead` ns ± 25 % after they are asked for. Returns the median queue
    /// and the mean period over the last 1000 of 3000 frames, paced or asking at once.
    fn simulate(fit: i64, lead: i64, paced: bool) -> (i64, f64) {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut jitter = move |x: i64, share: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            x + (x as f64 * share * u) as i64
        };
        let mut p = Pacing::default();
        let (mut fit_free, mut taken) = (0i64, 0i64);
        let (mut queues, mut starts) = (Vec::new(), Vec::new());
        for _ in 0..3000 {
            let delay = if paced { p.delay_ns() as i64 } else { 0 };
            let sent = taken + delay + jitter(lead, 0.25);
            let start = sent.max(fit_free);
            p.observe(start - sent);
            queues.push(start - sent);
            starts.push(start);
            taken = start;
            fit_free = start + jitter(fit, 0.1);
        }
        let mut tail = queues[2000..].to_vec();
        tail.sort();
        (
            tail[tail.len() / 2],
            (starts[2999] - starts[2000]) as f64 / 999.0,
        )
    }

    /// Pacing cuts the queue's median by at least half (or to a few hundred µs) and costs at
    /// most 4 % of the throughput of asking at once, whether fit or the lead is the longer.
    #[test]
    fn the_delay_cuts_the_queue_without_costing_throughput() {
        for (fit, lead) in [
            (4_600_000i64, 1_800_000i64),
            (9_000_000, 2_500_000),
            (3_000_000, 2_900_000),
            (2_000_000, 3_000_000),
        ] {
            let (q0, period0) = simulate(fit, lead, false);
            let (q, period) = simulate(fit, lead, true);
            assert!(
                period <= period0 * 1.04,
                "fit {fit} lead {lead}: period {period} vs {period0} at once"
            );
            assert!(
                q <= (q0 / 2).max(SHORT_QUEUE_NS * 3),
                "fit {fit} lead {lead}: median queue {q} ns vs {q0} at once"
            );
        }
    }

    #[test]
    fn a_long_stall_does_not_throw_the_delay_off() {
        let mut p = Pacing::default();
        p.observe(5_000_000_000);
        assert!(p.delay_ns() as i64 <= MAX_DELAY_NS);
        p.reset();
        assert_eq!(p.delay_ns(), 0);
    }
}
