//! The run's statistics in bounded memory: a soak of hours keeps no per-pose record. Each
//! quantity goes into a log-spaced histogram (200 bins a decade, 1e-4 ms to 1e5 ms: quantiles
//! within 0.6 %, min, max and mean exact); losses are followed as they happen. The per-window
//! reports and the live status keep their own poses, cleared every window.

use super::metrics::{LossTracker, Losses, PoseRecord, Quantiles, StageLatency, TrustedByError};

const BINS_PER_DECADE: f64 = 200.0;
const LOWEST: f64 = 1e-4;
const DECADES: f64 = 9.0;
const BINS: usize = (BINS_PER_DECADE * DECADES) as usize + 2;

/// Log-spaced histogram of non-negative values (ms, mm).
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Vec<u64>,
    n: u64,
    sum: f64,
    min: f64,
    max: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            counts: vec![0; BINS],
            n: 0,
            sum: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Histogram {
    fn bin(v: f64) -> usize {
        if v < LOWEST {
            0
        } else {
            (((v / LOWEST).log10() * BINS_PER_DECADE) as usize + 1).min(BINS - 1)
        }
    }

    /// A bin's value: its geometric centre (bin 0 holds everything below LOWEST).
    fn value(b: usize) -> f64 {
        if b == 0 {
            0.0
        } else {
            LOWEST * 10f64.powf((b as f64 - 0.5) / BINS_PER_DECADE)
        }
    }

    pub fn add(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.counts[Self::bin(v)] += 1;
        self.n += 1;
        self.sum += v;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    #[cfg(test)]
    pub fn count(&self) -> u64 {
        self.n
    }

    /// As `metrics::quantiles` (the order statistic at rank round((n − 1)·q)), to the bin.
    pub fn quantiles(&self) -> Quantiles {
        if self.n == 0 {
            return Quantiles::default();
        }
        let at = |q: f64| {
            let rank = ((self.n - 1) as f64 * q).round() as u64;
            let mut seen = 0;
            for (b, &c) in self.counts.iter().enumerate() {
                seen += c;
                if seen > rank {
                    return Self::value(b).clamp(self.min, self.max);
                }
            }
            self.max
        };
        Quantiles {
            p50: at(0.5),
            p99: at(0.99),
            max: self.max,
            mean: self.sum / self.n as f64,
        }
    }
}

/// Everything the run's report says about its poses, fed one pose at a time.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    pub poses: u64,
    first_received_ns: Option<u64>,
    last_received_ns: u64,
    tracking: u64,
    e2e: Histogram,
    fill: Histogram,
    frames_ipc: Histogram,
    carve: Histogram,
    octree_ipc: Histogram,
    fit: Histogram,
    pose_ipc: Histogram,
    frames_handover: Histogram,
    octree_handover: Histogram,
    truth: Histogram,
    pub trusted_by_error: TrustedByError,
    ipc_ms: f64,
    e2e_ms: f64,
    losses: LossTracker,
}

impl RunSummary {
    pub fn add(&mut self, p: &PoseRecord) {
        self.poses += 1;
        self.first_received_ns.get_or_insert(p.received_ns);
        self.last_received_ns = p.received_ns;
        self.tracking += p.tracking as u64;
        self.e2e.add(p.e2e_ms);
        self.fill.add(p.fill_ms);
        self.frames_ipc.add(p.frames_ipc_ms);
        self.carve.add(p.carve_ms);
        self.octree_ipc.add(p.octree_ipc_ms);
        self.fit.add(p.fit_ms);
        self.pose_ipc.add(p.pose_ipc_ms);
        self.frames_handover.add(p.frames_handover_ms);
        self.octree_handover.add(p.octree_handover_ms);
        if p.tracking {
            if let Some(e) = p.truth_mean_mm {
                self.truth.add(e);
                self.trusted_by_error.add(e);
            }
        }
        self.ipc_ms += p.fill_ms + p.frames_handover_ms + p.octree_handover_ms;
        self.e2e_ms += p.e2e_ms;
        self.losses.add(p);
    }

    /// Poses a second between the first and the last.
    pub fn throughput_hz(&self) -> f64 {
        let span = match self.first_received_ns {
            Some(a) if self.poses > 1 => (self.last_received_ns - a) as f64 / 1e9,
            _ => 0.0,
        };
        if span > 0.0 {
            (self.poses - 1) as f64 / span
        } else {
            0.0
        }
    }

    pub fn stage_latency(&self) -> StageLatency {
        StageLatency {
            end_to_end: self.e2e.quantiles(),
            fill: self.fill.quantiles(),
            frames_ipc: self.frames_ipc.quantiles(),
            carve: self.carve.quantiles(),
            octree_ipc: self.octree_ipc.quantiles(),
            fit: self.fit.quantiles(),
            pose_ipc: self.pose_ipc.quantiles(),
            frames_handover: self.frames_handover.quantiles(),
            octree_handover: self.octree_handover.quantiles(),
        }
    }

    /// Share of end to end spent passing data (see `metrics::ipc_fraction`).
    pub fn ipc_fraction(&self) -> f64 {
        if self.e2e_ms > 0.0 {
            self.ipc_ms / self.e2e_ms
        } else {
            0.0
        }
    }

    pub fn tracking_fraction(&self) -> f64 {
        self.tracking as f64 / self.poses.max(1) as f64
    }

    /// Ground-truth error of the tracked poses.
    pub fn truth_error(&self) -> Quantiles {
        self.truth.quantiles()
    }

    pub fn losses(&self) -> Losses {
        self.losses.report()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::metrics::quantiles;

    #[test]
    fn histogram_quantiles_are_the_exact_ones_to_the_bin() {
        let mut seed = 7u64;
        let mut values = Vec::new();
        let mut h = Histogram::default();
        for i in 0..20_000 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            // A latency-like mix: mostly 4–8 ms, a tail to 60 ms, a few zeros.
            let v = if i % 997 == 0 {
                0.0
            } else {
                4.0 + 4.0 * u + if u > 0.98 { 50.0 * u } else { 0.0 }
            };
            values.push(v);
            h.add(v);
        }
        h.add(f64::NAN);
        let (a, b) = (quantiles(values.iter().copied()), h.quantiles());
        for (x, y) in [(a.p50, b.p50), (a.p99, b.p99)] {
            assert!((x - y).abs() <= x * 0.006 + 1e-9, "{x} vs {y}");
        }
        assert_eq!(a.max, b.max);
        assert!((a.mean - b.mean).abs() < 1e-9);
        assert_eq!(h.count(), 20_000);
        assert_eq!(Histogram::default().quantiles().max, 0.0);
    }
}
