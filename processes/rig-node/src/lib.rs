//! The rig's stage processes over iceoryx2 (issue 5): capture, carve, fit and clay, each a thin
//! `main` (src/bin/) over a `run(config, context)` that a test can call in a thread.
//!
//! The algorithms come from the IPC-free libraries (handclay-capture, -carve, -fit, -clay);
//! everything that touches shared memory lives here, so `cargo test -p handclay-carve` and the
//! other library tests never build iceoryx2.

pub mod capture;
pub mod carve;
pub mod clay;
pub mod clay_publish;
pub mod config;
pub mod fit;
pub mod forearm;
pub mod pacing;
pub mod recovery;
pub mod runtime;
pub mod shape_worker;
pub mod views;

/// The rig's services (in ipc-types, so consumers outside the rig open them the same way).
pub use handclay_ipc_types::ports;

use anyhow::{Context, Result};
use config::RigConfig;
use handclay_ipc_types::Stage;
use runtime::NodeContext;
use std::path::PathBuf;

/// Binary name of each stage's process (found next to the `handclay` executable).
pub fn binary_name(stage: Stage) -> &'static str {
    match stage {
        Stage::Capture => "handclay-rig-capture",
        Stage::Carve => "handclay-rig-carve",
        Stage::Fit => "handclay-rig-fit",
        Stage::Clay => "handclay-rig-clay",
    }
}

/// Runs one stage with the given context (the bins' and tests' entry point).
pub fn run_stage(stage: Stage, cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    match stage {
        Stage::Capture => capture::run(cfg, ctx),
        Stage::Carve => carve::run(cfg, ctx),
        Stage::Fit => fit::run(cfg, ctx),
        Stage::Clay => clay::run(cfg, ctx),
    }
}

/// CPU a stage is pinned to, from its config section.
pub fn stage_cpu(stage: Stage, cfg: &RigConfig) -> Option<usize> {
    match stage {
        Stage::Capture => cfg.capture.cpu,
        Stage::Carve => cfg.carve.cpu,
        Stage::Fit => cfg.fit.cpu,
        Stage::Clay => cfg.clay.cpu,
    }
}

/// `main` of a stage binary: `--run-id ID --config FILE` (the supervisor's resolved config).
pub fn stage_main(stage: Stage) {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = stage_main_inner(stage) {
        eprintln!("{}: error: {e:#}", binary_name(stage));
        std::process::exit(1);
    }
}

fn stage_main_inner(stage: Stage) -> Result<()> {
    let mut run_id = None;
    let mut config = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--run-id" => run_id = args.next(),
            "--config" => config = args.next().map(PathBuf::from),
            "-h" | "--help" => {
                println!(
                    "{}: one stage of `handclay rig` (started by it)\n\
                     usage: {} --run-id ID [--config FILE]",
                    binary_name(stage),
                    binary_name(stage)
                );
                return Ok(());
            }
            other => anyhow::bail!("unknown argument '{other}' (expected --run-id, --config)"),
        }
    }
    let run_id = run_id.context("--run-id is required")?;
    let cfg = match &config {
        Some(p) => RigConfig::load(p)?,
        None => RigConfig::embedded_default(),
    };
    if let Some(cpu) = stage_cpu(stage, &cfg) {
        runtime::pin_to_cpu(cpu)?;
    }
    let mut ctx = NodeContext::new(&run_id)?;
    if runtime::fault(stage, "ignore-stop") {
        tracing::warn!("fault injection: ignoring the stop request and SIGTERM");
        // SAFETY: setting a signal's disposition to SIG_IGN has no preconditions.
        unsafe { libc::signal(libc::SIGTERM, libc::SIG_IGN) };
        ctx.ignore_stop = true;
    }
    tracing::info!("{} started (pid {})", stage.name(), std::process::id());
    run_stage(stage, &cfg, &ctx)
}
