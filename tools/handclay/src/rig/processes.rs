//! The supervisor's process table: spawning the stage binaries (found next to `handclay`),
//! the restart policy, and the stop ladder (stop request → grace → SIGTERM → SIGKILL).

use anyhow::{bail, Context, Result};
use handclay_ipc_types::Stage;
use handclay_rig_node::config::{RestartPolicy, RestartWhen, RigConfig};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// One supervised stage process.
pub struct Supervised {
    pub stage: Stage,
    pub binary: PathBuf,
    pub policy: RestartPolicy,
    pub child: Option<Child>,
    pub started: Instant,
    pub restarts: u32,
    /// When a restart is due (after a failure and its backoff).
    pub restart_at: Option<Instant>,
    /// Exits seen, for the summary.
    pub exits: Vec<String>,
    pub log: PathBuf,
    /// Last heartbeat (a stats message) of the running child; None before its first.
    pub heartbeat: Option<Instant>,
    /// Failures since a process of this stage was last up (sent a heartbeat): the backoff
    /// doubles with each, so a crash loop slows down, and resets once a restart is up.
    pub failures_in_row: u32,
    /// The running child was killed by the hang deadline; how many were.
    pub hung: bool,
    pub hangs: u32,
    /// Since an unexpected exit, until the restarted process is back.
    pub down_at: Option<Instant>,
    /// CLOCK_MONOTONIC at the last start: a pose of a frame captured later shows the pipeline
    /// through this stage back.
    pub started_ns: u64,
    /// Exit seen → back (ms), per recovery: for capture, carve and fit the first pose of a frame
    /// captured after the restart, for the clay its first heartbeat (after its journal replay).
    pub recoveries_ms: Vec<f64>,
}

/// The stages a config runs.
pub fn stages(cfg: &RigConfig) -> Vec<Stage> {
    let mut v = vec![Stage::Capture, Stage::Carve, Stage::Fit];
    if cfg.clay.enabled {
        v.push(Stage::Clay);
    }
    v
}

pub fn policy(cfg: &RigConfig, stage: Stage) -> RestartPolicy {
    match stage {
        Stage::Capture => cfg.capture.restart,
        Stage::Carve => cfg.carve.restart,
        Stage::Fit => cfg.fit.restart,
        Stage::Clay => cfg.clay.restart,
    }
}

/// The stage binaries live next to the running `handclay` (target/<profile>/ in a build).
pub fn locate_binaries(stages: &[Stage]) -> Result<Vec<PathBuf>> {
    let exe = std::env::current_exe().context("locating the handclay executable")?;
    let dir = exe
        .parent()
        .context("the handclay executable has no folder")?;
    let mut out = Vec::new();
    for s in stages {
        let name = handclay_rig_node::binary_name(*s);
        let p = dir.join(name);
        if !p.is_file() {
            bail!(
                "the {} process binary '{name}' is missing from {} (next to handclay): \
                 build it with `cargo build --release --workspace` (or -p handclay-rig-node)",
                s.name(),
                dir.display()
            );
        }
        out.push(p);
    }
    Ok(out)
}

impl Supervised {
    pub fn new(stage: Stage, binary: PathBuf, policy: RestartPolicy, log: PathBuf) -> Self {
        Supervised {
            stage,
            binary,
            policy,
            child: None,
            started: Instant::now(),
            restarts: 0,
            restart_at: None,
            exits: Vec::new(),
            log,
            heartbeat: None,
            failures_in_row: 0,
            hung: false,
            hangs: 0,
            down_at: None,
            started_ns: 0,
            recoveries_ms: Vec::new(),
        }
    }

    pub fn spawn(&mut self, run_id: &str, config: &Path) -> Result<()> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
            .with_context(|| format!("opening {}", self.log.display()))?;
        let mut cmd = Command::new(&self.binary);
        cmd.args(["--run-id", run_id, "--config"])
            .arg(config)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            // Own process group: a terminal's Ctrl-C reaches the supervisor only, which then
            // stops the children in order (the clay is exported on a clean stop).
            .process_group(0);
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                // Children die with the supervisor, even when it is SIGKILLed.
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The supervisor may have died between fork and prctl.
                if libc::getppid() == 1 {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {}", self.binary.display()))?;
        tracing::debug!("{} started, pid {}", self.stage.name(), child.id());
        self.child = Some(child);
        self.started = Instant::now();
        self.started_ns = handclay_rig_node::runtime::monotonic_ns();
        self.heartbeat = None;
        self.hung = false;
        self.restart_at = None;
        Ok(())
    }

    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(|c| c.id())
    }

    /// Reaps the child if it exited.
    pub fn poll_exit(&mut self) -> Option<ExitStatus> {
        let c = self.child.as_mut()?;
        match c.try_wait() {
            Ok(Some(st)) => {
                self.child = None;
                self.exits.push(if self.hung {
                    format!("hung: killed ({})", describe(&st))
                } else {
                    describe(&st)
                });
                Some(st)
            }
            _ => None,
        }
    }

    /// After an exit the supervisor did not ask for: schedule a restart, or say why not.
    pub fn on_unexpected_exit(&mut self, st: &ExitStatus) -> Result<(), String> {
        let failed = !st.success();
        let want = match self.policy.when {
            RestartWhen::Always => true,
            RestartWhen::OnFailure => failed,
            RestartWhen::Never => false,
        };
        if !want {
            return Err(format!(
                "{} exited ({}) and its restart policy is {:?}",
                self.stage.name(),
                describe(st),
                self.policy.when
            ));
        }
        if self.restarts >= self.policy.max_restarts {
            return Err(format!(
                "{} exited ({}) after {} restarts (max_restarts = {})",
                self.stage.name(),
                describe(st),
                self.restarts,
                self.policy.max_restarts
            ));
        }
        let backoff = self
            .policy
            .backoff_ms
            .saturating_mul(1u64 << self.failures_in_row.min(3));
        self.failures_in_row += 1;
        self.restarts += 1;
        self.restart_at = Some(Instant::now() + Duration::from_millis(backoff));
        // A second failure before the first restart was back still counts from the first.
        self.down_at.get_or_insert_with(Instant::now);
        Ok(())
    }

    /// A stats message from `pid` arrived. True when this was the clay coming back.
    pub fn on_heartbeat(&mut self, pid: u32, now: Instant) -> bool {
        if self.pid() != Some(pid) {
            return false;
        }
        if self.heartbeat.is_none() {
            self.failures_in_row = 0;
        }
        self.heartbeat = Some(now);
        self.stage == Stage::Clay && self.recovered(now)
    }

    /// A pose of a frame captured at `capture_ns` arrived.
    pub fn on_pose(&mut self, capture_ns: u64, now: Instant) {
        if self.stage != Stage::Clay && self.child.is_some() && capture_ns > self.started_ns {
            self.recovered(now);
        }
    }

    fn recovered(&mut self, now: Instant) -> bool {
        let Some(d) = self.down_at.take() else {
            return false;
        };
        self.recoveries_ms
            .push(now.duration_since(d).as_secs_f64() * 1e3);
        true
    }

    /// The hang deadline: no heartbeat for `hang` (five times that before the first) — the
    /// process is killed and its exit restarts it. SIGKILL because a stopped process does not
    /// act on SIGTERM.
    pub fn check_hang(&mut self, hang: Duration, now: Instant) {
        if hang.is_zero() || self.hung || self.child.is_none() {
            return;
        }
        let (since, limit) = match self.heartbeat {
            Some(t) => (t, hang),
            None => (self.started, hang * 5),
        };
        let quiet = now.saturating_duration_since(since);
        if quiet > limit {
            tracing::warn!(
                "{} stopped answering (no heartbeat for {} ms): SIGKILL",
                self.stage.name(),
                quiet.as_millis()
            );
            self.hung = true;
            self.hangs += 1;
            self.signal(libc::SIGKILL);
        }
    }

    pub fn signal(&self, sig: i32) {
        if let Some(pid) = self.pid() {
            // SAFETY: kill on a pid we own (our unreaped child, so it cannot have been reused).
            unsafe { libc::kill(pid as i32, sig) };
        }
    }
}

pub fn describe(st: &ExitStatus) -> String {
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

/// The stop ladder for every running child: the caller has already sent the stop request.
pub fn stop_ladder(procs: &mut [Supervised], grace: Duration, term: Duration) {
    let wait_all = |procs: &mut [Supervised], limit: Duration| {
        let t = Instant::now();
        loop {
            for p in procs.iter_mut() {
                p.poll_exit();
            }
            if procs.iter().all(|p| p.child.is_none()) || t.elapsed() >= limit {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    wait_all(procs, grace);
    if procs.iter().any(|p| p.child.is_some()) {
        for p in procs.iter().filter(|p| p.child.is_some()) {
            tracing::warn!(
                "{} did not stop within the grace period: SIGTERM",
                p.stage.name()
            );
            p.signal(libc::SIGTERM);
        }
        wait_all(procs, term);
    }
    for p in procs.iter_mut().filter(|p| p.child.is_some()) {
        tracing::warn!("{} ignored SIGTERM: SIGKILL", p.stage.name());
        p.signal(libc::SIGKILL);
        if let Some(c) = p.child.as_mut() {
            if let Ok(st) = c.wait() {
                p.exits.push(describe(&st));
            }
        }
        p.child = None;
    }
}

/// CPU seconds (user + system) of a live process, from /proc/<pid>/stat.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may contain spaces) start after the last ')'.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let tck = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((utime + stime) / tck)
}

/// Resident memory (MB): VmRSS (shared pages counted in every process) and Pss (shared pages
/// split between the processes that map them, so a group's Pss adds up honestly).
pub fn memory_mb(pid: u32) -> (f64, f64) {
    let kb = |file: &str, key: &str| -> f64 {
        std::fs::read_to_string(format!("/proc/{pid}/{file}"))
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with(key))
                    .and_then(|l| l.split_whitespace().nth(1))
                    .and_then(|v| v.parse::<f64>().ok())
            })
            .unwrap_or(0.0)
    };
    (
        kb("status", "VmRSS:") / 1024.0,
        kb("smaps_rollup", "Pss:") / 1024.0,
    )
}

/// Starts each consumer (`handclay ARGS… --rig-id RUN`), its output in the run's folder.
pub fn spawn_consumers(
    consumers: &[Vec<String>],
    run_id: &str,
    run_dir: &Path,
) -> Result<Vec<(String, Child)>> {
    let exe = std::env::current_exe().context("locating the handclay executable")?;
    let mut v = Vec::new();
    for (i, args) in consumers.iter().enumerate() {
        let name = format!(
            "{}{i}",
            args.first().map(String::as_str).unwrap_or("consumer")
        );
        let log_path = run_dir.join(format!("{name}.log"));
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let child = Command::new(&exe)
            .args(args)
            .args(["--rig-id", run_id])
            .env(crate::record::READY_FILE_ENV, ready_file(run_dir, &name))
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .with_context(|| format!("starting handclay {}", args.join(" ")))?;
        v.push((name, child));
    }
    Ok(v)
}

fn ready_file(run_dir: &Path, name: &str) -> PathBuf {
    run_dir.join(format!("{name}.ready"))
}

/// Waits until every consumer has attached (written its ready file), has exited, or `limit`
/// has passed: the stages start after, so a recording holds the run from its first frame.
/// Returns those not ready in time (a warning, not an error: they attach late).
pub fn wait_for_consumers(
    consumers: &mut [(String, Child)],
    run_dir: &Path,
    limit: Duration,
) -> Vec<String> {
    let t = Instant::now();
    loop {
        let waiting: Vec<String> = consumers
            .iter_mut()
            .filter_map(|(name, c)| {
                let waiting =
                    !ready_file(run_dir, name).is_file() && matches!(c.try_wait(), Ok(None));
                waiting.then(|| name.clone())
            })
            .collect();
        if waiting.is_empty() || t.elapsed() >= limit {
            return waiting;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Consumers stop on the rig's stop request (a recorder first drains what the stages, stopped
/// before it, published last); one still running after `grace` is killed.
pub fn stop_consumers(
    consumers: &mut [(String, Child)],
    grace: Duration,
) -> std::collections::BTreeMap<String, String> {
    let t = Instant::now();
    let mut out = std::collections::BTreeMap::new();
    for (name, c) in consumers.iter_mut() {
        let st = loop {
            match c.try_wait() {
                Ok(Some(st)) => break Some(st),
                Ok(None) if t.elapsed() < grace => std::thread::sleep(Duration::from_millis(20)),
                _ => break None,
            }
        };
        let how = match st {
            Some(st) => describe(&st),
            None => {
                let _ = c.kill();
                let _ = c.wait();
                format!("killed after {} s", grace.as_secs())
            }
        };
        out.insert(name.clone(), how);
    }
    out
}
