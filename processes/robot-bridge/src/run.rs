//! The bridge's loop: wake on each pose, send a command when one is due, log it.

use crate::mapping::{Bridge, Hold, Mapping};
use crate::message::{service_name, RobotCommandMsg};
use anyhow::{Context, Result};
use handclay_ipc_types::{control, ports, running, service};
use iceoryx2::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub struct BridgeOptions {
    pub run_id: String,
    pub mapping: Mapping,
    /// JSON lines, one per command.
    pub log: Option<PathBuf>,
    pub duration: Option<Duration>,
    pub supervisor_pid: Option<u32>,
}

#[derive(Debug, Default, serde::Serialize)]
pub struct BridgeReport {
    pub seconds: f64,
    pub poses: u64,
    pub commands: u64,
    /// Commands in which a joint was held, by reason.
    pub held_lost: u64,
    pub held_unobserved: u64,
    pub held_not_finite: u64,
    pub clamped: u64,
    pub rate_limited: u64,
    pub stopped_by: String,
}

fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime fills the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

pub fn run(opts: BridgeOptions, stop: &AtomicBool) -> Result<BridgeReport> {
    let run = opts.run_id.as_str();
    let iox = ports::iox_config(run)?;
    let node = ports::node(
        &iox,
        &format!("{run}-robot-bridge-{}", std::process::id()),
        false,
    )?;
    let poses = ports::pose(&node, run)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?;
    let name = service_name(run);
    let commands = node
        .service_builder(&ServiceName::new(&name).map_err(|e| anyhow::anyhow!("{name}: {e:?}"))?)
        .publish_subscribe::<RobotCommandMsg>()
        .enable_safe_overflow(true)
        .max_subscribers(8)
        .subscriber_max_buffer_size(64)
        .history_size(1)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("service {name}: {e:?}"))?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("command publisher: {e:?}"))?;
    let listen = |n: String| -> Result<_> {
        ports::event(&node, &n)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("listener {n}: {e:?}"))
    };
    let pose_ready = listen(service::pose_ready(run))?;
    let control_listener = listen(service::control(run))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ports::Srv>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let g_pose = waitset
        .attach_notification(&pose_ready)
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let g_control = waitset
        .attach_notification(&control_listener)
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(50))
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let mut log = match &opts.log {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => None,
    };
    let names: Vec<String> = opts.mapping.joints.iter().map(|j| j.name.clone()).collect();
    let mut bridge = Bridge::new(opts.mapping);
    let mut report = BridgeReport::default();
    let started = Instant::now();
    let mut last_alive = Instant::now();
    let stopped_by = loop {
        let mut rig_stopped = false;
        waitset
            .wait_and_process_once(|id| {
                if id.has_event_from(&g_pose) {
                    let _ = pose_ready.try_wait(|_| {});
                }
                if id.has_event_from(&g_control) {
                    let _ = control_listener.try_wait(|e| {
                        rig_stopped |= e.id.as_value() == control::STOP;
                    });
                }
                CallbackProgression::Continue
            })
            .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
        let mut newest = None;
        while let Some(s) = poses
            .receive()
            .map_err(|e| anyhow::anyhow!("receive pose: {e:?}"))?
        {
            report.poses += 1;
            newest = Some(*s);
        }
        let now = mono_ns();
        if let Some(p) = newest.filter(|_| bridge.due(now)) {
            let c = bridge.step(&p, now);
            let msg = RobotCommandMsg::from_command(&c, p.capture_ns, mono_ns());
            // Best effort: a full or absent robot subscriber must not stop the bridge.
            let _ = commands.send_copy(msg);
            report.commands += 1;
            let any = |h: Hold| c.holds.contains(&h) as u64;
            report.held_lost += any(Hold::Lost);
            report.held_unobserved += any(Hold::Unobserved);
            report.held_not_finite += any(Hold::NotFinite);
            report.clamped += (c.clamped != 0) as u64;
            report.rate_limited += (c.rate_limited != 0) as u64;
            if let Some(w) = log.as_mut() {
                let joints: serde_json::Map<String, serde_json::Value> = names
                    .iter()
                    .zip(&c.values)
                    .map(|(n, v)| (n.clone(), serde_json::json!(v)))
                    .collect();
                let held: Vec<&str> = names
                    .iter()
                    .zip(&c.holds)
                    .filter(|(_, h)| **h != Hold::Live)
                    .map(|(n, _)| n.as_str())
                    .collect();
                let line = serde_json::json!({
                    "sequence": c.sequence, "sent_ns": msg.sent_ns, "capture_ns": p.capture_ns,
                    "joints": joints, "held": held,
                });
                writeln!(w, "{line}").context("writing the command log")?;
                w.flush().context("writing the command log")?;
            }
        }
        if stop.load(Ordering::Relaxed) {
            break "stop request";
        }
        if rig_stopped {
            break "the rig stopped";
        }
        if opts.duration.is_some_and(|d| started.elapsed() >= d) {
            break "duration";
        }
        if last_alive.elapsed() > Duration::from_millis(500) {
            last_alive = Instant::now();
            if opts.supervisor_pid.is_some_and(|p| !running::pid_alive(p)) {
                break "the rig's supervisor is gone";
            }
        }
    };
    report.stopped_by = stopped_by.to_string();
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}
