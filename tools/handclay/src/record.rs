//! `handclay record` and `handclay view`: attach to a running rig (the only one, or `--rig-id`)
//! and write its channels to an MCAP file, or serve them to Foxglove live, or both. A separate
//! process from the rig; it never slows it (a recorder that falls behind drops and counts).

use crate::rig::{install_signal_handlers, STOP};
use anyhow::{Context, Result};
use clap::Args;
use handclay_ipc_types::running as finder;
use handclay_recorder::record::{self, Compression, RecordOptions, RecordReport};
use handclay_recorder::topics::TopicSet;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The rig to record (its run id, printed when it starts); default: the only one running.
    #[arg(long)]
    pub rig_id: Option<String>,
    /// Topic groups, comma-separated: frames, silhouettes, octree, pose, clay, stats (native),
    /// images, voxels, hand, clay-scene (Foxglove), or all / native / foxglove; default:
    /// frames, pose, stats and the Foxglove groups (what replay needs and Foxglove shows).
    #[arg(long, default_value = "default")]
    pub topics: String,
    /// Stop after this many seconds (default: until Ctrl-C or the rig stops).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Chunk compression: lz4 (fast; silhouettes shrink ~50×), zstd (smaller, ~10 ms a frame
    /// set here) or none.
    #[arg(long, default_value = "lz4")]
    pub compression: String,
    /// Also serve the channels live to Foxglove on 127.0.0.1 at this port.
    #[arg(long)]
    pub view: Option<u16>,
    /// Samples queued between receiving and writing before new ones are dropped.
    #[arg(long, default_value_t = 64)]
    pub queue: usize,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Overwrite --out if it exists (default: refuse, so no recording is lost).
    #[arg(long)]
    pub force: bool,
    /// Disk bandwidth the file may take, MB/s (default: unbounded). What a slow disk does:
    /// the queue fills, samples are dropped and counted, the rig goes on.
    #[arg(long)]
    pub write_limit: Option<f64>,
}

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// The rig to show; default: the only one running.
    #[arg(long)]
    pub rig_id: Option<String>,
    /// Port on 127.0.0.1 (Foxglove: Open connection → Foxglove WebSocket → ws://localhost:PORT).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Topic groups (as for `record`).
    #[arg(long, default_value = "foxglove")]
    pub topics: String,
    /// Stop after this many seconds (default: until Ctrl-C or the rig stops).
    #[arg(long)]
    pub duration: Option<f64>,
}

fn options(
    rig_id: Option<&str>,
    topics: &str,
    duration: Option<f64>,
) -> Result<(RecordOptions, String)> {
    let rig = finder::find(rig_id)?;
    let topics = TopicSet::parse(topics)?;
    if let Some(d) = duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration must be a positive number of seconds"
        );
    }
    let config_text = rig
        .config_text()
        .with_context(|| format!("reading the rig's config in {}", rig.dir.display()))?;
    // The rig's hand file, kept beside its config: shapes the online calibration publishes
    // are relative to it.
    let hand_text =
        handclay_rig_node::config::RigConfig::parse(&config_text, "the rig's config", None)
            .ok()
            .and_then(|c| c.hand_spec().ok())
            .map(|h| h.to_toml("the rig's hand file"));
    Ok((
        RecordOptions {
            run_id: rig.run_id.clone(),
            out: None,
            view_port: None,
            topics,
            duration: duration.map(Duration::from_secs_f64),
            compression: Compression::Lz4,
            config_text: Some(config_text),
            hand_text,
            queue: 64,
            supervisor_pid: Some(rig.pid),
            write_limit_mb_s: None,
            // Set by a supervisor that starts this recorder with its rig (rig::processes).
            ready_file: std::env::var_os(READY_FILE_ENV).map(std::path::PathBuf::from),
        },
        rig.run_id,
    ))
}

/// The file a consumer started by the rig's supervisor writes once it is attached.
pub const READY_FILE_ENV: &str = "HANDCLAY_READY_FILE";

/// A recorder shares the machine with the rig: it runs under SCHED_IDLE, on what the rig's
/// stages leave (a waking stage preempts it at once), so it never delays a pose; if that is
/// not enough to keep up it drops and counts. Its threads (started later) inherit the policy.
/// …and off the core fit is pinned to (the one stage that needs a whole core), when the rig's
/// config pins it and another core is left.
fn keep_off_fit(config_text: Option<&str>) {
    let fit_cpu = config_text
        .and_then(|t| handclay_rig_node::config::RigConfig::parse(t, "rig", None).ok())
        .and_then(|c| c.fit.cpu);
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    if let Some(f) = fit_cpu.filter(|_| n > 1) {
        // SAFETY: cpu_set_t is plain data; CPU_SET stays within it (cpu < n ≤ CPU_SETSIZE).
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for c in (0..n.min(libc::CPU_SETSIZE as usize)).filter(|&c| c != f) {
                libc::CPU_SET(c, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        }
    }
}

fn lower_priority() {
    let p = libc::sched_param { sched_priority: 0 };
    // SAFETY: changes this process's own scheduling policy only.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &p) } != 0 {
        // Not allowed here: a high nice value is the next best.
        // SAFETY: setpriority on this process only.
        unsafe {
            libc::setpriority(libc::PRIO_PROCESS, 0, 19);
        }
    }
}

pub fn run(a: RecordArgs) -> Result<()> {
    if a.out.exists() {
        anyhow::ensure!(
            a.force,
            "{} exists: name another file, or pass --force to overwrite it",
            a.out.display()
        );
        std::fs::remove_file(&a.out).with_context(|| format!("removing {}", a.out.display()))?;
    }
    let (mut opts, run_id) = options(a.rig_id.as_deref(), &a.topics, a.duration)?;
    opts.out = Some(a.out.clone());
    opts.view_port = a.view;
    opts.queue = a.queue.max(1);
    if let Some(l) = a.write_limit {
        anyhow::ensure!(
            l.is_finite() && l > 0.0,
            "--write-limit must be a positive number of MB/s"
        );
    }
    opts.write_limit_mb_s = a.write_limit;
    opts.compression = Compression::parse(&a.compression).with_context(|| {
        format!(
            "--compression '{}': expected lz4, zstd or none",
            a.compression
        )
    })?;
    install_signal_handlers();
    lower_priority();
    keep_off_fit(opts.config_text.as_deref());
    let report = record::run(&opts, &STOP, |port| {
        eprintln!(
            "recording rig {run_id} to {} ({}){} — Ctrl-C stops",
            a.out.display(),
            opts.topics,
            port.map(|p| format!(", live on ws://127.0.0.1:{p}"))
                .unwrap_or_default()
        );
    })?;
    print_report(&report, a.json, Some(&a.out))
}

pub fn view(a: ViewArgs) -> Result<()> {
    let (mut opts, run_id) = options(a.rig_id.as_deref(), &a.topics, a.duration)?;
    opts.view_port = Some(a.port);
    install_signal_handlers();
    lower_priority();
    keep_off_fit(opts.config_text.as_deref());
    let report = record::run(&opts, &STOP, |port| {
        eprintln!(
            "serving rig {run_id} to Foxglove on ws://127.0.0.1:{} — Ctrl-C stops",
            port.unwrap_or(a.port)
        );
    })?;
    print_report(&report, false, None)
}

fn print_report(r: &RecordReport, json: bool, out: Option<&PathBuf>) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(r)?);
        return Ok(());
    }
    let frames = r
        .received
        .get(handclay_recorder::topics::FRAMES)
        .copied()
        .unwrap_or(0);
    println!(
        "stopped ({}) after {:.1} s; cpu {:.2} s ({:.2} ms per frame set)",
        r.stopped_by,
        r.seconds,
        r.cpu_s,
        if frames > 0 {
            r.cpu_s * 1e3 / frames as f64
        } else {
            0.0
        }
    );
    if let Some(p) = out {
        println!(
            "{}: {:.1} MB ({:.1} MB per minute)",
            p.display(),
            r.bytes as f64 / 1e6,
            r.bytes as f64 / 1e6 / r.seconds.max(1e-3) * 60.0
        );
    }
    println!("service                    received   dropped");
    for (t, n) in &r.received {
        println!("{t:<26} {n:8} {:9}", r.dropped.get(t).copied().unwrap_or(0));
    }
    if r.frames_missed > 0 {
        println!(
            "frame sets never seen (overwritten before they were taken): {}",
            r.frames_missed
        );
    }
    println!("topic                      written");
    for (t, n) in &r.logged {
        println!("{t:<26} {n:8}");
    }
    Ok(())
}
