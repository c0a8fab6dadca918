//! `handclay-robot-bridge`: drives a robot hand or gripper from a running rig's poses.

use anyhow::{Context, Result};
use clap::Parser;
use handclay_ipc_types::running;
use handclay_robot_bridge::mapping::Mapping;
use handclay_robot_bridge::run::{run, BridgeOptions};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "handclay-robot-bridge",
    version,
    about = "Maps a running rig's hand poses to a robot hand or gripper (commands on handclay/RUN/robot/command and to a log)"
)]
struct Args {
    /// The mapping (TOML): see config/robots/gripper.toml and five-finger.toml.
    #[arg(long)]
    mapping: PathBuf,
    /// The rig (its run id); default: the only one running.
    #[arg(long)]
    rig_id: Option<String>,
    /// Write each command as a JSON line here.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Stop after this many seconds (default: until Ctrl-C or the rig stops).
    #[arg(long)]
    duration: Option<f64>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn main() {
    if let Err(e) = main_inner() {
        eprintln!("handclay-robot-bridge: error: {e:#}");
        std::process::exit(1);
    }
}

fn main_inner() -> Result<()> {
    let a = Args::parse();
    let mapping = Mapping::load(&a.mapping)?;
    let rig = running::find(a.rig_id.as_deref())?;
    if let Some(d) = a.duration {
        anyhow::ensure!(d.is_finite() && d > 0.0, "--duration must be positive");
    }
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe).
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
    eprintln!(
        "bridge: {} ({} joints, ≤ {} Hz) following rig {}",
        mapping.robot,
        mapping.joints.len(),
        mapping.rate_hz,
        rig.run_id
    );
    let report = run(
        BridgeOptions {
            run_id: rig.run_id.clone(),
            mapping,
            log: a.log,
            duration: a.duration.map(Duration::from_secs_f64),
            supervisor_pid: Some(rig.pid),
        },
        &STOP,
    )
    .context("the bridge")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "stopped ({}) after {:.1} s: {} poses, {} commands; held while lost {}, finger unseen {}, not finite {}; clamped {}, rate-limited {}",
            report.stopped_by, report.seconds, report.poses, report.commands, report.held_lost,
            report.held_unobserved, report.held_not_finite, report.clamped, report.rate_limited
        );
    }
    Ok(())
}
