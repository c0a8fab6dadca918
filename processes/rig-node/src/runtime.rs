//! What every stage process shares: the clock, core pinning, the stop paths, the event loop
//! (iceoryx2 WaitSet: blocks, never spins) and the stats publisher.

use crate::ports::{self, Srv};
use anyhow::{Context, Result};
use handclay_ipc_types::{control, service, NodeStats, Stage};
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Time source (copper-style: passed in, so a test can substitute its own).
pub trait Clock: Send + Sync {
    /// Nanoseconds on CLOCK_MONOTONIC: system-wide, so stamps compare across processes.
    fn now_ns(&self) -> u64;
}

pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we pass; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Pins the calling thread (the whole process when called before other threads start).
pub fn pin_to_cpu(cpu: usize) -> Result<()> {
    // SAFETY: cpu_set_t is plain data; CPU_SET writes within it (cpu < CPU_SETSIZE checked).
    unsafe {
        anyhow::ensure!(cpu < libc::CPU_SETSIZE as usize, "cpu {cpu} out of range");
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            anyhow::bail!(
                "sched_setaffinity(cpu {cpu}): {}",
                std::io::Error::last_os_error()
            );
        }
    }
    Ok(())
}

/// Where a stage process runs: the run's names and iceoryx2 config, the clock, a stop flag.
pub struct NodeContext {
    /// Per-run service-name prefix and iceoryx2 file prefix.
    pub run_id: String,
    pub iox: Config,
    pub clock: Arc<dyn Clock>,
    /// Set from outside (tests); the control service's STOP and SIGTERM/SIGINT also stop.
    pub stop: Arc<AtomicBool>,
    /// Fault injection ([`fault`]): the stop request and SIGTERM are ignored.
    pub ignore_stop: bool,
}

/// Deliberate misbehaviour for the supervisor's fault tests, by stage: `HANDCLAY_FAULT=fit:ignore-stop`
/// (comma-separated `stage:fault`). `ignore-stop`: the stage works normally but ignores the
/// stop request and SIGTERM, so only the stop ladder's SIGKILL ends it.
/// `capture:drop-camera:N:AFTER`: from its AFTER-th frame set on, capture marks camera N
/// missing (its image zeroed), as an unplugged camera under `on_unplug = "continue"` is.
pub const FAULT_ENV: &str = "HANDCLAY_FAULT";

pub fn fault(stage: Stage, kind: &str) -> bool {
    let want = format!("{}:{kind}", stage.name());
    std::env::var(FAULT_ENV).is_ok_and(|v| v.split(',').any(|f| f.trim() == want))
}

/// A parameterised fault's arguments, one per mention: `capture:drop-camera:1:30` → `["1:30"]`
/// for (capture, "drop-camera").
pub fn fault_args(stage: Stage, kind: &str) -> Vec<String> {
    let prefix = format!("{}:{kind}:", stage.name());
    let v = std::env::var(FAULT_ENV).unwrap_or_default();
    v.split(',')
        .filter_map(|f| f.trim().strip_prefix(&prefix).map(str::to_string))
        .collect()
}

/// `capture:drop-camera:N:AFTER` (see [`FAULT_ENV`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DroppedCamera {
    pub camera: usize,
    /// Frame sets sent before the camera is gone.
    pub after_frames: u64,
}

impl DroppedCamera {
    /// The faults in the environment (several cameras may be dropped), checked against the
    /// rig's camera count.
    pub fn from_env(cameras: usize) -> Result<Vec<Self>> {
        fault_args(Stage::Capture, "drop-camera")
            .iter()
            .map(|a| Self::parse(a, cameras))
            .collect()
    }

    pub fn parse(args: &str, cameras: usize) -> Result<Self> {
        let bad = || {
            anyhow::anyhow!(
                "{FAULT_ENV}: capture:drop-camera:{args}: expected N:AFTER_FRAMES, N a camera \
                 (0..{cameras})"
            )
        };
        let (n, after) = args.split_once(':').ok_or_else(bad)?;
        let camera: usize = n.trim().parse().map_err(|_| bad())?;
        let after_frames: u64 = after.trim().parse().map_err(|_| bad())?;
        // Bit N of a frame set's missing views.
        if camera >= cameras || camera >= 32 {
            return Err(bad());
        }
        Ok(DroppedCamera {
            camera,
            after_frames,
        })
    }
}

impl NodeContext {
    pub fn new(run_id: &str) -> Result<Self> {
        Ok(NodeContext {
            run_id: run_id.to_string(),
            iox: ports::iox_config(run_id)?,
            clock: Arc::new(MonotonicClock),
            stop: Arc::new(AtomicBool::new(false)),
            ignore_stop: false,
        })
    }

    pub fn node(&self, stage: Stage) -> Result<Node<Srv>> {
        ports::node(
            &self.iox,
            &format!("{}-{}", self.run_id, stage.name()),
            true,
        )
        .map_err(Into::into)
    }
}

/// Why the event loop woke the stage.
#[derive(Default, Debug)]
pub struct Wake {
    /// Per input listener: event ids received (empty = none).
    pub inputs: Vec<Vec<usize>>,
    /// The periodic tick fired (stats, pacing, re-checks after missed events).
    pub tick: bool,
    /// Control events other than STOP (handclay_ipc_types::control).
    pub control: Vec<usize>,
}

impl Wake {
    pub fn input(&self, i: usize, id: usize) -> bool {
        self.inputs.get(i).is_some_and(|v| v.contains(&id))
    }
}

/// Blocks on `inputs`, the run's control event and a `tick` interval; calls `step` after every
/// wake-up until it returns false, the control service says STOP, SIGTERM/SIGINT arrive or the
/// stop flag is set. `step` is also called on the tick so missed events cost at most one tick.
pub fn event_loop(
    ctx: &NodeContext,
    node: &Node<Srv>,
    inputs: &[&Listener<Srv>],
    tick: Duration,
    mut step: impl FnMut(&Wake) -> Result<bool>,
) -> Result<()> {
    let control_service = ports::event(node, &service::control(&ctx.run_id))?;
    let control = control_service
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("control listener: {e:?}"))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(if ctx.ignore_stop {
            SignalHandlingMode::Disabled
        } else {
            SignalHandlingMode::HandleTerminationRequests
        })
        .create::<Srv>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let guards = inputs
        .iter()
        .map(|l| waitset.attach_notification(*l))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("waitset attach: {e:?}"))?;
    let control_guard = waitset
        .attach_notification(&control)
        .map_err(|e| anyhow::anyhow!("waitset attach control: {e:?}"))?;
    let tick_guard = waitset
        .attach_interval(tick)
        .map_err(|e| anyhow::anyhow!("waitset interval: {e:?}"))?;
    let mut wake = Wake {
        inputs: vec![Vec::new(); inputs.len()],
        tick: false,
        control: Vec::new(),
    };
    loop {
        let mut stop = false;
        for v in &mut wake.inputs {
            v.clear();
        }
        wake.tick = false;
        wake.control.clear();
        let r = waitset
            .wait_and_process_once(|id| {
                for (i, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let ids = &mut wake.inputs[i];
                        let _ = inputs[i].try_wait(|e| ids.push(e.id.as_value()));
                    }
                }
                if id.has_event_from(&control_guard) {
                    let _ = control.try_wait(|e| match e.id.as_value() {
                        control::STOP => stop |= !ctx.ignore_stop,
                        other => wake.control.push(other),
                    });
                }
                if id.has_event_from(&tick_guard) {
                    wake.tick = true;
                }
                CallbackProgression::Continue
            })
            .map_err(|e| anyhow::anyhow!("waitset wait: {e:?}"))?;
        if matches!(
            r,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            tracing::info!("termination request: stopping");
            return Ok(());
        }
        if stop || ctx.stop.load(Ordering::Relaxed) {
            tracing::info!("stop request: stopping");
            return Ok(());
        }
        if !step(&wake).context("stage step")? {
            return Ok(());
        }
    }
}

/// Cumulative counters of one stage, published on the run's stats service.
pub struct StatsPublisher {
    publisher: Publisher<Srv, NodeStats, ()>,
    pub stats: NodeStats,
}

impl StatsPublisher {
    pub fn new(node: &Node<Srv>, ctx: &NodeContext, stage: Stage) -> Result<Self> {
        let publisher = ports::stats(node, &ctx.run_id)?
            .publisher_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("stats publisher: {e:?}"))?;
        Ok(StatsPublisher {
            publisher,
            stats: NodeStats {
                stage: stage as u32,
                pid: std::process::id(),
                ..NodeStats::default()
            },
        })
    }

    pub fn publish(&mut self, now_ns: u64) {
        self.stats.stamp_ns = now_ns;
        // Stats are best effort: a full or missing subscriber must not stop the stage.
        let _ = self.publisher.send_copy(self.stats);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_camera_faults_are_parsed_and_bad_ones_refused() {
        assert_eq!(
            DroppedCamera::parse("1:30", 4).unwrap(),
            DroppedCamera {
                camera: 1,
                after_frames: 30
            }
        );
        for bad in ["4:30", "1", "x:3", "1:-2", ""] {
            let e = DroppedCamera::parse(bad, 4).unwrap_err().to_string();
            assert!(e.contains("expected N:AFTER_FRAMES"), "{bad}: {e}");
        }
    }
}
