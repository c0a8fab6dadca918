//! Running the rig as one supervised group: create the services, start the stage processes,
//! watch poses and stats, restart what crashes, stop in order, and check that nothing of the
//! run is left in shared memory.

use super::metrics::{self, PoseRecord, StageCounters, StageLatency, StageTotals};
use super::processes::{self, Supervised};
use super::summary::{Histogram, RunSummary};
use anyhow::{bail, Context, Result};
use handclay_ipc_types::{control, running, service};
use handclay_rig_node::config::RigConfig;
use handclay_rig_node::ports::{self, Srv};
use handclay_rig_node::runtime::monotonic_ns;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How long the rig waits for its consumers to attach before it starts the stages.
const CONSUMER_ATTACH: Duration = Duration::from_secs(10);

#[derive(Clone, Debug)]
pub struct GroupOptions {
    pub run_id: String,
    pub duration: Option<Duration>,
    /// Stop after this many poses.
    pub frames: Option<u64>,
    /// Poses in the first `warmup` after the first pose are left out of the statistics.
    pub warmup: Duration,
    /// Print the live status line (stderr).
    pub live: bool,
    /// Keep the processes' logs after a clean stop too.
    pub keep_logs: bool,
    /// Length of the report's windows (rate, latency and memory per window, for soaks).
    pub window: Duration,
    /// Consumers to run beside the stages: `handclay` subcommands (e.g. `record --out F`),
    /// given `--rig-id`; they stop on the rig's stop request and are not restarted.
    pub consumers: Vec<Vec<String>>,
}

/// One window of the run (from the first pose on): is the rig as fast, and as big, as at the
/// start?
#[derive(Clone, Debug, Default, Serialize)]
pub struct WindowReport {
    pub start_s: f64,
    pub end_s: f64,
    pub poses: u64,
    pub rate_hz: f64,
    pub end_to_end_ms: metrics::Quantiles,
    pub tracking_fraction: f64,
    /// Memory of the supervisor and every stage at the window's end.
    pub rss_mb: f64,
    pub pss_mb: f64,
    pub rss_mb_by_process: BTreeMap<&'static str, f64>,
    /// Shorter than the others (the run ended in it).
    pub partial: bool,
}

/// How far the full windows strayed from the first (percent; memory in MB).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Drift {
    pub windows: usize,
    /// Largest departure either way.
    pub rate_pct: f64,
    pub p99_pct: f64,
    /// Largest rise of the p99 (a worse window; falls are not counted here).
    pub p99_rise_pct: f64,
    pub rss_mb_first: f64,
    pub rss_mb_last: f64,
    pub rss_mb_max: f64,
}

static RUN_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh run id: short (iceoryx2 file names), unique per process and call.
pub fn new_run_id() -> String {
    let n = RUN_COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("hcrig{}x{n}", std::process::id())
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ProcessReport {
    pub pid: Option<u32>,
    pub restarts: u32,
    /// Killed by the hang deadline (no heartbeat for `supervisor.hang_ms`).
    pub hangs: u32,
    /// Exit seen → the restarted process back (ms): for capture, carve and fit the first pose
    /// of a frame captured after the restart, for the clay its first heartbeat.
    pub recoveries_ms: Vec<f64>,
    pub exits: Vec<String>,
    /// CPU use of the live process over its lifetime (100 = one core).
    pub cpu_percent: f64,
    pub rss_mb: f64,
    pub pss_mb: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct GroupReport {
    pub run_id: String,
    pub elapsed_s: f64,
    /// Poses received (all) and counted in the statistics (after warm-up).
    pub poses: u64,
    pub poses_measured: u64,
    pub throughput_hz: f64,
    pub latency_ms: StageLatency,
    pub ipc_fraction: f64,
    pub tracking_fraction: f64,
    pub truth_error_mm: metrics::Quantiles,
    pub trusted_by_error: metrics::TrustedByError,
    pub max_pose_gap_ms: f64,
    pub losses: metrics::Losses,
    pub windows: Vec<WindowReport>,
    pub drift: Drift,
    pub drops: u64,
    pub stages: BTreeMap<&'static str, StageTotals>,
    pub clay_step_ms: metrics::Quantiles,
    pub processes: BTreeMap<&'static str, ProcessReport>,
    pub rss_mb: f64,
    pub pss_mb: f64,
    pub stopped_by: String,
    /// Files of this run left in /dev/shm or /tmp/iceoryx2 after the stop (should be none).
    pub stale_files: Vec<String>,
    /// Nodes of other processes (consumers started by hand) still attached 3 s after the stop
    /// request: their files are theirs and not counted as stale.
    pub attached_at_stop: Vec<String>,
    /// Each time a restarted clay process resumed from the run's journal (none: never).
    pub clay_resumed: Vec<String>,
    /// Clay steps a dead clay process had published that its restart did not resume (0: none
    /// lost).
    pub clay_steps_lost: u64,
    /// Every stage's recoveries together.
    pub recovery: Recovery,
    /// Dead runs (their supervisor killed) whose files this start found and removed.
    pub dead_runs_cleaned: Vec<String>,
    /// How each consumer (recorder, viewer) ended.
    pub consumers: BTreeMap<String, String>,
    /// The hand's shape as fit's online calibration left it (None: none published).
    pub hand: Option<super::hand::HandReport>,
    /// The exported clay checked as a solid (`handclay clay check`; None: no clay exported).
    pub clay_check: Option<handclay_geometry::solid::SolidCheck>,
    pub failure: Option<String>,
    #[serde(skip)]
    pub log_dir: PathBuf,
}

/// The clay the clay stage exported at its stop, checked as a solid (None: clay off, no
/// export, a file older than the run, or one that could not be read — said in the log).
fn exported_clay_check(
    cfg: &RigConfig,
    started: std::time::SystemTime,
) -> Option<handclay_geometry::solid::SolidCheck> {
    let path = cfg.clay.export.as_ref().filter(|_| cfg.clay.enabled)?;
    let written = std::fs::metadata(path).and_then(|m| m.modified()).ok()?;
    if written < started {
        tracing::warn!("{}: not written by this run; not checked", path.display());
        return None;
    }
    match handclay_clay::import::read(path) {
        Ok(m) => Some(handclay_geometry::solid::check(&m)),
        Err(e) => {
            tracing::warn!("the exported clay could not be checked: {e}");
            None
        }
    }
}

/// Runs the group until `duration`, `frames`, `stop` (Ctrl-C) or a failure beyond the restart
/// policy. The config must have been validated (RigConfig::load/parse).
pub fn run_group(cfg: &RigConfig, opts: &GroupOptions, stop: &AtomicBool) -> Result<GroupReport> {
    let stages = processes::stages(cfg);
    let binaries = processes::locate_binaries(&stages)?;
    let run_dir = std::env::temp_dir().join(format!("handclay-{}", opts.run_id));
    if let Some(r) = running::running_rigs()
        .into_iter()
        .find(|r| r.run_id == opts.run_id)
    {
        anyhow::bail!(
            "a rig with run id '{}' is already running (supervisor pid {}): stop it or choose another --run-id",
            r.run_id,
            r.pid
        );
    }
    let dead_runs = clean_dead_runs();
    for d in &dead_runs {
        tracing::warn!("{d}");
    }
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let config_path = run_dir.join("rig.toml");
    std::fs::write(&config_path, cfg.to_toml())
        .with_context(|| format!("writing {}", config_path.display()))?;
    // How recorders and viewers find the running rig (finder::running_rigs).
    let pid_path = run_dir.join(handclay_ipc_types::running::PID_FILE);
    std::fs::write(&pid_path, std::process::id().to_string())
        .with_context(|| format!("writing {}", pid_path.display()))?;

    let iox = ports::iox_config(&opts.run_id)?;
    let node = ports::node(&iox, &format!("{}-supervisor", opts.run_id), false)?;
    // The supervisor creates every service first, so the limits are the generous ones.
    let services = ports::create_all(&node, &opts.run_id)?;
    let poses_sub = services
        .pose
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?;
    let stats_sub = services
        .stats
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("stats subscriber: {e:?}"))?;
    let surface_sub = services
        .clay_surface
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("clay subscriber: {e:?}"))?;
    let shape_sub = services
        .hand_shape
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("hand shape subscriber: {e:?}"))?;
    let mut last_shape: Option<handclay_ipc_types::HandShapeMsg> = None;
    let pose_ready = ports::event(&node, &service::pose_ready(&opts.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose listener: {e:?}"))?;
    let control_notifier = ports::event(&node, &service::control(&opts.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("control notifier: {e:?}"))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Srv>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _pose_guard = waitset
        .attach_notification(&pose_ready)
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(50))
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;

    let mut procs: Vec<Supervised> = stages
        .iter()
        .zip(binaries)
        .map(|(s, b)| {
            let log = run_dir.join(format!("{}.log", s.name()));
            Supervised::new(*s, b, processes::policy(cfg, *s), log)
        })
        .collect();
    // Consumers (recorder, viewer) attach before the stages start: nothing goes unrecorded.
    let mut consumers = processes::spawn_consumers(&opts.consumers, &opts.run_id, &run_dir)?;
    for name in processes::wait_for_consumers(&mut consumers, &run_dir, CONSUMER_ATTACH) {
        tracing::warn!(
            "{name} not attached after {} s: the rig starts without waiting",
            CONSUMER_ATTACH.as_secs()
        );
    }
    for (i, name) in cfg.supervisor.start_order.iter().enumerate() {
        let Some(p) = procs.iter_mut().find(|p| p.stage.name() == name) else {
            continue; // a disabled clay
        };
        if i > 0 && cfg.supervisor.start_stagger_ms > 0 {
            std::thread::sleep(Duration::from_millis(cfg.supervisor.start_stagger_ms));
        }
        p.spawn(&opts.run_id, &config_path)?;
    }
    let hang = Duration::from_millis(cfg.supervisor.hang_ms);
    let resumed_log = run_dir.join("clay").join("resumed.log");
    // The clay's step count in its last published surface, and steps a restart did not resume.
    let mut clay_step_seen = 0u64;
    let mut clay_steps_lost = 0u64;

    let t0 = Instant::now();
    let started = std::time::SystemTime::now();
    let mut first_pose: Option<Instant> = None;
    // Bounded memory however long the run: the measured poses go into a summary, the current
    // window's and status period's into buffers cleared as they end.
    let mut summary = RunSummary::default();
    let mut pose_count = 0u64;
    let mut last_received_ns: Option<u64> = None;
    let mut max_pose_gap_ms = 0.0f64;
    let mut window_poses: Vec<PoseRecord> = Vec::new();
    let mut status_poses: Vec<PoseRecord> = Vec::new();
    let mut counters = StageCounters::default();
    let mut clay_steps: Vec<f64> = Vec::new();
    let mut clay_summary = Histogram::default();
    let mut pose_gaps = 0u64;
    let mut last_seq: Option<u64> = None;
    let mut last_status = Instant::now();
    let mut failure: Option<String> = None;
    let stopped_by;
    let status_period = Duration::from_millis(cfg.supervisor.status_ms.max(100));
    let mut windows: Vec<WindowReport> = Vec::new();
    loop {
        let _ = waitset.wait_and_process_once(|_| {
            let _ = pose_ready.try_wait(|_| {});
            CallbackProgression::Continue
        });
        let now_ns = monotonic_ns();
        let now = Instant::now();
        while let Ok(Some(s)) = poses_sub.receive() {
            for p in procs.iter_mut() {
                p.on_pose(s.capture_ns, now);
            }
            let r = PoseRecord::from_msg(&s, now_ns);
            if let Some(l) = last_seq {
                if r.sequence > l {
                    pose_gaps += r.sequence - l - 1;
                }
            }
            last_seq = Some(r.sequence);
            if first_pose.is_none() {
                first_pose = Some(Instant::now());
            }
            if let Some(l) = last_received_ns {
                max_pose_gap_ms = max_pose_gap_ms.max(r.received_ns.saturating_sub(l) as f64 / 1e6);
            }
            last_received_ns = Some(r.received_ns);
            pose_count += 1;
            if first_pose.is_some_and(|f| f.elapsed() >= opts.warmup) {
                summary.add(&r);
            }
            window_poses.push(r);
            if opts.live {
                status_poses.push(r);
            }
        }
        while let Ok(Some(s)) = shape_sub.receive() {
            last_shape = Some(*s);
        }
        while let Ok(Some(s)) = stats_sub.receive() {
            counters.update(*s);
            for p in procs.iter_mut() {
                if p.on_heartbeat(s.pid, now) {
                    // The restarted clay is up: it must have resumed at least the steps the
                    // dead one published.
                    let at = last_resume_step(&resumed_log);
                    clay_steps_lost += clay_step_seen.saturating_sub(at);
                    clay_step_seen = clay_step_seen.min(at);
                }
            }
        }
        while let Ok(Some(s)) = surface_sub.receive() {
            clay_step_seen = clay_step_seen.max(s.user_header().step as u64);
            let ms = s.user_header().step_ns as f64 / 1e6;
            clay_summary.add(ms);
            // The status line shows the latest step.
            clay_steps.clear();
            clay_steps.push(ms);
        }
        // Crashes: clean the dead node's resources, then restart after the backoff.
        for p in procs.iter_mut() {
            p.check_hang(hang, now);
            if let Some(st) = p.poll_exit() {
                tracing::warn!("{} exited: {}", p.stage.name(), processes::describe(&st));
                let cleaned = node.try_cleanup_dead_nodes();
                tracing::debug!("cleaned dead nodes: {cleaned:?}");
                if let Err(why) = p.on_unexpected_exit(&st) {
                    failure = Some(format!("{why}; its log: {}", p.log.display()));
                }
            }
            if p.restart_at.is_some_and(|t| Instant::now() >= t) && failure.is_none() {
                tracing::warn!(
                    "restarting {} (restart {} of at most {})",
                    p.stage.name(),
                    p.restarts,
                    p.policy.max_restarts
                );
                p.spawn(&opts.run_id, &config_path)?;
            }
        }
        if let Some(f) = first_pose {
            let end = f + opts.window * (windows.len() as u32 + 1);
            if Instant::now() >= end {
                windows.push(window_report(
                    &window_poses,
                    f,
                    windows.len(),
                    opts.window,
                    &procs,
                    false,
                ));
                window_poses.clear();
            }
        }
        if opts.live && last_status.elapsed() >= status_period {
            print_status(
                t0,
                &status_poses,
                &counters,
                &clay_steps,
                pose_gaps,
                last_status.elapsed(),
                &procs,
            );
            status_poses.clear();
            last_status = Instant::now();
        }
        if failure.is_some() {
            stopped_by = "failure".to_string();
            break;
        }
        if stop.load(Ordering::Relaxed) {
            stopped_by = "signal".to_string();
            break;
        }
        if opts.duration.is_some_and(|d| t0.elapsed() >= d) {
            stopped_by = "duration".to_string();
            break;
        }
        if opts.frames.is_some_and(|n| pose_count >= n) {
            stopped_by = "frames".to_string();
            break;
        }
    }
    let elapsed = t0.elapsed();
    if let Some(f) = first_pose {
        if !window_poses.is_empty() {
            windows.push(window_report(
                &window_poses,
                f,
                windows.len(),
                opts.window,
                &procs,
                true,
            ));
        }
    }
    let drift = drift(&windows);
    // Per-process figures while they are still alive.
    let mut proc_reports = BTreeMap::new();
    let (mut rss, mut pss) = processes::memory_mb(std::process::id());
    for p in &procs {
        let mut r = ProcessReport {
            pid: p.pid(),
            restarts: p.restarts,
            hangs: p.hangs,
            recoveries_ms: p.recoveries_ms.clone(),
            ..Default::default()
        };
        if let Some(pid) = p.pid() {
            let life = p.started.elapsed().as_secs_f64().max(1e-3);
            r.cpu_percent = processes::cpu_seconds(pid).unwrap_or(0.0) / life * 100.0;
            (r.rss_mb, r.pss_mb) = processes::memory_mb(pid);
            rss += r.rss_mb;
            pss += r.pss_mb;
        }
        proc_reports.insert(p.stage.name(), r);
    }

    // Stop ladder: the stop request first (clean exits export the clay), then signals.
    let _ = control_notifier.notify_with_custom_event_id(EventId::new(control::STOP));
    processes::stop_ladder(
        &mut procs,
        Duration::from_millis(cfg.supervisor.grace_ms),
        Duration::from_millis(cfg.supervisor.term_ms),
    );
    // After the stages: a recorder drains the last frames they published before it finishes.
    let consumer_exits = processes::stop_consumers(&mut consumers, Duration::from_secs(8));
    for p in &procs {
        if let Some(r) = proc_reports.get_mut(p.stage.name()) {
            r.exits = p.exits.clone();
        }
    }
    while let Ok(Some(s)) = stats_sub.receive() {
        counters.update(*s);
    }
    while let Ok(Some(s)) = shape_sub.receive() {
        last_shape = Some(*s);
    }
    let _ = node.try_cleanup_dead_nodes();
    // Consumers attached from outside the group (a recorder or bridge started by hand) were
    // sent the stop request too: a moment to detach; one still attached is named, and its
    // files are its own, not stale (they go when it detaches).
    let supervisor_name = format!("{}-supervisor", opts.run_id);
    let attached_at_stop = wait_for_detach(&iox, &supervisor_name, Duration::from_secs(3));
    drop(_tick);
    drop(_pose_guard);
    drop(waitset);
    drop((
        poses_sub,
        stats_sub,
        surface_sub,
        shape_sub,
        pose_ready,
        control_notifier,
    ));
    drop(services);
    drop(node);
    let stale_files = if attached_at_stop.is_empty() {
        remove_run_files(&opts.run_id)
    } else {
        Vec::new()
    };

    let stage_totals = counters.all();
    // Frames captured that never became a pose (each stage's own skips are in `stages`).
    let drops = pose_gaps;
    let report = GroupReport {
        run_id: opts.run_id.clone(),
        elapsed_s: elapsed.as_secs_f64(),
        poses: pose_count,
        poses_measured: summary.poses,
        throughput_hz: summary.throughput_hz(),
        latency_ms: summary.stage_latency(),
        ipc_fraction: summary.ipc_fraction(),
        tracking_fraction: summary.tracking_fraction(),
        truth_error_mm: summary.truth_error(),
        trusted_by_error: summary.trusted_by_error,
        max_pose_gap_ms,
        losses: summary.losses(),
        windows,
        drift,
        drops,
        stages: stage_totals,
        clay_step_ms: clay_summary.quantiles(),
        processes: proc_reports,
        rss_mb: rss,
        pss_mb: pss,
        stopped_by,
        stale_files: stale_files.clone(),
        attached_at_stop,
        consumers: consumer_exits,
        hand: match (last_shape, cfg.hand_spec()) {
            (Some(m), Ok(base)) => Some(super::hand::HandReport::of(&m, &base)),
            _ => None,
        },
        dead_runs_cleaned: dead_runs,
        clay_check: exported_clay_check(cfg, started),
        clay_steps_lost,
        recovery: Recovery::of(procs.iter().flat_map(|p| p.recoveries_ms.iter().copied())),
        clay_resumed: std::fs::read_to_string(&resumed_log)
            .map(|s| s.lines().map(str::to_string).collect())
            .unwrap_or_default(),
        failure,
        log_dir: run_dir.clone(),
    };
    // Logs are kept when something went wrong, removed after a clean run.
    let failed = report.failure.is_some()
        || procs
            .iter()
            .any(|p| p.exits.iter().any(|e| e != "exit code 0") || p.restarts > 0);
    // A consumer still attached keeps the folder (its pid file): the next start then removes
    // what the consumer leaves (iceoryx2's management segment) as a dead run's.
    if !failed && !opts.keep_logs && report.attached_at_stop.is_empty() {
        let _ = std::fs::remove_dir_all(&run_dir);
    }
    Ok(report)
}

/// Names of the run's live nodes other than `own`, once none is left or after `limit`.
fn wait_for_detach(iox: &iceoryx2::config::Config, own: &str, limit: Duration) -> Vec<String> {
    use iceoryx2::node::{NodeState, NodeView};
    let t = Instant::now();
    loop {
        let mut others = Vec::new();
        let _ = Node::<Srv>::list(iox, |state| {
            if let NodeState::Alive(v) = state {
                let name = v
                    .details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_else(|| "unnamed".into());
                if name != own {
                    others.push(name);
                }
            }
            CallbackProgression::Continue
        });
        if others.is_empty() || t.elapsed() >= limit {
            return others;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Restarts and how long they took to be back (ms).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Recovery {
    pub count: usize,
    pub mean_ms: f64,
    pub max_ms: f64,
}

impl Recovery {
    fn of(ms: impl Iterator<Item = f64>) -> Self {
        let v: Vec<f64> = ms.collect();
        Recovery {
            count: v.len(),
            mean_ms: if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            },
            max_ms: v.iter().copied().fold(0.0, f64::max),
        }
    }
}

/// The step the last restarted clay resumed at (its `resumed.log` line "clay resumed at step
/// N: …"); 0 when it found nothing to resume.
fn last_resume_step(log: &std::path::Path) -> u64 {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|s| {
            s.lines()
                .last()
                .and_then(|l| l.strip_prefix("clay resumed at step "))
                .and_then(|l| l.split(':').next())
                .and_then(|n| n.trim().parse().ok())
        })
        .unwrap_or(0)
}

fn window_report(
    poses: &[PoseRecord],
    first_pose: Instant,
    index: usize,
    window: Duration,
    procs: &[Supervised],
    partial: bool,
) -> WindowReport {
    let start = (window * index as u32).as_secs_f64();
    let end = if partial {
        first_pose.elapsed().as_secs_f64()
    } else {
        start + window.as_secs_f64()
    };
    let (mut rss, mut pss) = processes::memory_mb(std::process::id());
    let mut by_process = BTreeMap::new();
    by_process.insert("supervisor", rss);
    for p in procs {
        if let Some(pid) = p.pid() {
            let (r, s) = processes::memory_mb(pid);
            rss += r;
            pss += s;
            by_process.insert(p.stage.name(), r);
        }
    }
    WindowReport {
        start_s: start,
        end_s: end,
        poses: poses.len() as u64,
        rate_hz: poses.len() as f64 / (end - start).max(1e-3),
        end_to_end_ms: metrics::quantiles(poses.iter().map(|p| p.e2e_ms)),
        tracking_fraction: poses.iter().filter(|p| p.tracking).count() as f64
            / poses.len().max(1) as f64,
        rss_mb: rss,
        pss_mb: pss,
        rss_mb_by_process: by_process,
        partial,
    }
}

/// Drift of the full windows from the first one.
fn drift(windows: &[WindowReport]) -> Drift {
    let full: Vec<&WindowReport> = windows.iter().filter(|w| !w.partial).collect();
    let Some(first) = full.first() else {
        return Drift::default();
    };
    let pct = |a: f64, b: f64| {
        if b > 0.0 {
            (a - b).abs() / b * 100.0
        } else {
            0.0
        }
    };
    Drift {
        windows: full.len(),
        rate_pct: full
            .iter()
            .map(|w| pct(w.rate_hz, first.rate_hz))
            .fold(0.0, f64::max),
        p99_pct: full
            .iter()
            .map(|w| pct(w.end_to_end_ms.p99, first.end_to_end_ms.p99))
            .fold(0.0, f64::max),
        p99_rise_pct: if first.end_to_end_ms.p99 > 0.0 {
            full.iter()
                .map(|w| (w.end_to_end_ms.p99 / first.end_to_end_ms.p99 - 1.0) * 100.0)
                .fold(0.0, f64::max)
        } else {
            0.0
        },
        rss_mb_first: first.rss_mb,
        rss_mb_last: full.last().map_or(0.0, |w| w.rss_mb),
        rss_mb_max: full.iter().map(|w| w.rss_mb).fold(0.0, f64::max),
    }
}

/// Files of the run in /dev/shm and /tmp/iceoryx2 (by the run's iceoryx2 file prefix). Only the
/// global management segment is expected (iceoryx2 keeps it for the next node of the prefix);
/// it is removed here because the prefix is never used again. Returns the other leftovers.
pub fn remove_run_files(run_id: &str) -> Vec<String> {
    let prefix = format!("{run_id}_");
    let mut left = Vec::new();
    for f in run_files(&prefix) {
        if f.ends_with(".global_mgmt") {
            let _ = std::fs::remove_file(&f);
        } else {
            left.push(f);
        }
    }
    left
}

/// Runs whose supervisor died without cleaning up (SIGKILL, a crash): their shared-memory files
/// are removed, and what was done is returned for the user. A run is dead when its folder's
/// `supervisor.pid` names no live process, or — for files without a folder — when the pid in
/// a default run id (`hcrigPIDxN`) is gone. Live runs are never touched.
pub fn clean_dead_runs() -> Vec<String> {
    let mut done = Vec::new();
    let mut dead: Vec<(String, Option<u32>, Option<PathBuf>)> = Vec::new();
    if let Ok(rd) = std::fs::read_dir(std::env::temp_dir()) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            let Some(id) = name.strip_prefix("handclay-") else {
                continue;
            };
            let pid = std::fs::read_to_string(e.path().join(running::PID_FILE))
                .ok()
                .and_then(|s| s.trim().parse::<u32>().ok());
            if let Some(pid) = pid.filter(|p| !running::pid_alive(*p)) {
                dead.push((id.to_string(), Some(pid), Some(e.path())));
            }
        }
    }
    // Default run ids carry the supervisor's pid: files of such runs whose folder is gone.
    for f in run_files("hcrig") {
        let base = f.rsplit('/').next().unwrap_or("").to_string();
        let Some((id, _)) = base.split_once('_') else {
            continue;
        };
        let pid = id
            .strip_prefix("hcrig")
            .and_then(|s| s.split_once('x'))
            .and_then(|(p, _)| p.parse::<u32>().ok());
        if let Some(pid) = pid.filter(|p| !running::pid_alive(*p)) {
            if !dead.iter().any(|(d, _, _)| d == id) {
                dead.push((id.to_string(), Some(pid), None));
            }
        }
    }
    for (id, pid, dir) in dead {
        let files = run_files(&format!("{id}_"));
        for f in &files {
            let _ = std::fs::remove_file(f);
        }
        if let Some(d) = &dir {
            let _ = std::fs::remove_file(d.join(running::PID_FILE));
        }
        if files.is_empty() && dir.is_none() {
            continue;
        }
        done.push(format!(
            "run {id}: its supervisor (pid {}) is gone; removed {} of its files from /dev/shm and /tmp/iceoryx2{}",
            pid.map(|p| p.to_string()).unwrap_or("?".into()),
            files.len(),
            dir.map(|d| format!("; its logs stay in {}", d.display()))
                .unwrap_or_default()
        ));
    }
    done
}

/// Every file under /dev/shm and /tmp/iceoryx2 whose name starts with `prefix`.
pub fn run_files(prefix: &str) -> Vec<String> {
    fn walk(dir: &std::path::Path, prefix: &str, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, prefix, out);
            } else if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(p.display().to_string());
            }
        }
    }
    let mut out = Vec::new();
    walk(std::path::Path::new("/dev/shm"), prefix, &mut out);
    walk(std::path::Path::new("/tmp/iceoryx2"), prefix, &mut out);
    out
}

fn print_status(
    t0: Instant,
    window: &[PoseRecord],
    counters: &StageCounters,
    clay_steps: &[f64],
    pose_gaps: u64,
    period: Duration,
    procs: &[Supervised],
) {
    let lat = metrics::quantiles(window.iter().map(|p| p.e2e_ms));
    let err = metrics::quantiles(window.iter().filter_map(|p| p.truth_mean_mm));
    let rate = window.len() as f64 / period.as_secs_f64();
    let totals = counters.all();
    let drops = pose_gaps;
    let per_stage: Vec<String> = totals
        .iter()
        .filter(|(n, _)| procs.iter().any(|p| p.stage.name() == **n))
        .map(|(n, t)| format!("{n} {:.1}ms", t.last_step_ms))
        .collect();
    let restarts: u32 = procs.iter().map(|p| p.restarts).sum();
    let tracking = window.iter().filter(|p| p.tracking).count();
    eprintln!(
        "[{:6.1}s] pose {rate:5.1} Hz | e2e p50 {:5.1} p99 {:5.1} ms | err {:4.1} mm | tracking {}/{} | {} | clay {:.2} ms | drops {drops} | restarts {restarts}",
        t0.elapsed().as_secs_f64(),
        lat.p50,
        lat.p99,
        err.mean,
        tracking,
        window.len(),
        per_stage.join(" "),
        clay_steps.last().copied().unwrap_or(0.0),
    );
}

/// Fails when files of the run were left behind.
pub fn check_no_stale(report: &GroupReport) -> Result<()> {
    if !report.stale_files.is_empty() {
        bail!(
            "{} files of run {} left behind: {:?}",
            report.stale_files.len(),
            report.run_id,
            report.stale_files
        );
    }
    Ok(())
}
