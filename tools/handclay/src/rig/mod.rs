//! `handclay rig [CONFIG]`: capture, carve, fit and clay as separate processes over iceoryx2,
//! supervised as one group (issue 5). With no CONFIG the embedded default runs: the simulated
//! 4-camera rig thesis4 playing the scripted manipulative motion, level 8, clay on.

pub mod group;
pub mod hand;
pub mod metrics;
pub mod processes;
pub mod summary;

use anyhow::{Context, Result};
use clap::Args;
use group::{GroupOptions, GroupReport};
use handclay_rig_node::config::RigConfig;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RigArgs {
    /// Rig config (TOML); default: the embedded config/rig/default.toml.
    pub config: Option<PathBuf>,
    /// Stop after this many seconds (default: run until Ctrl-C or --frames).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Stop after this many poses.
    #[arg(long)]
    pub frames: Option<u64>,
    /// Print the summary as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
    /// Check the config and print it resolved, without starting anything.
    #[arg(long)]
    pub check: bool,
    /// Per-run iceoryx2 prefix (default: unique per run); tests use it to find the run's files.
    #[arg(long, hide = true)]
    pub run_id: Option<String>,
    /// Export the clay here instead of the config's clay.export.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Keep the processes' logs (in $TMPDIR/handclay-RUN/) after a clean stop too; their
    /// detail follows RUST_LOG (e.g. `RUST_LOG=handclay_rig_node=trace`: every pose).
    #[arg(long)]
    pub keep_logs: bool,
    /// Report rate, latency and memory per window of this many seconds (from the first pose),
    /// and how far each strays from the first: for soaks (`--duration 600`).
    #[arg(long, default_value_t = 60.0)]
    pub window: f64,
    /// Record the run to this MCAP file (`handclay record` as a process of the group).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Serve the run to Foxglove live on 127.0.0.1 at this port (`handclay view`).
    #[arg(long, num_args = 0..=1, default_missing_value = "8765")]
    pub view: Option<u16>,
    /// The user's hand file, instead of the config's `[rig] hand` (`handclay hand
    /// calibrate` writes one).
    #[arg(long, value_name = "HAND.toml")]
    pub hand: Option<PathBuf>,
    /// The simulator's hand (another person in front of its cameras), instead of the
    /// config's `[capture] sim_hand`.
    #[arg(long, value_name = "HAND.toml")]
    pub sim_hand: Option<PathBuf>,
    /// Colour sources: learn the background from the first frame sets of the run (keep the
    /// hand out of view for a moment) rather than keep the folder's empty frames; later,
    /// `handclay relearn-background` does it again.
    #[arg(long)]
    pub relearn_background: bool,
}

/// Set by SIGINT/SIGTERM/SIGHUP: the supervisor then runs its stop ladder.
pub static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

pub fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe).
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// The consumers to start with the group: `--record`/`--view`, else the config's `[record]`
/// and `[view]`; checked here, before anything starts.
fn consumers(a: &RigArgs, cfg: &RigConfig, run_id: &str) -> Result<Vec<Vec<String>>> {
    let mut v = Vec::new();
    let out = a.record.clone().or_else(|| {
        cfg.record
            .out
            .as_ref()
            .map(|p| PathBuf::from(p.display().to_string().replace("{run}", run_id)))
    });
    if let Some(f) = out {
        anyhow::ensure!(
            !f.exists(),
            "record: {} exists (name another, or put {{run}} in [record] out; nothing is overwritten)",
            f.display()
        );
        handclay_recorder::topics::TopicSet::parse(&cfg.record.topics)
            .context("[record] topics")?;
        let f = std::path::absolute(&f).context("record: the file's path")?;
        v.push(vec![
            "record".into(),
            "--topics".into(),
            cfg.record.topics.clone(),
            "--out".into(),
            f.display().to_string(),
        ]);
    }
    let port = a.view.or(cfg.view.enabled.then_some(cfg.view.port));
    if let Some(p) = port {
        v.push(vec!["view".into(), "--port".into(), p.to_string()]);
    }
    Ok(v)
}

pub fn load_config(path: Option<&std::path::Path>) -> Result<RigConfig> {
    Ok(match path {
        Some(p) => RigConfig::load(p)?,
        None => RigConfig::embedded_default(),
    })
}

pub fn run(a: RigArgs) -> Result<()> {
    // Every config error is reported here, before anything starts.
    let mut cfg = load_config(a.config.as_deref())?;
    if let Some(e) = &a.export {
        let text = format!("[clay]\nexport = {:?}\n", e.display().to_string());
        let over = RigConfig::parse(&text, "--export", None)?;
        cfg.clay.export = over.clay.export;
    }
    for (flag, path, slot) in [
        ("--hand", &a.hand, &mut cfg.rig.hand),
        ("--sim-hand", &a.sim_hand, &mut cfg.capture.sim_hand),
    ] {
        if let Some(p) = path {
            let p = std::path::absolute(p).with_context(|| format!("{flag} {}", p.display()))?;
            handclay_config::hand::HandSpec::load(&p).with_context(|| flag.to_string())?;
            *slot = Some(p);
        }
    }
    if a.relearn_background {
        cfg.capture.segment.relearn_at_start = true;
    }
    if a.check {
        print!("{}", cfg.to_toml());
        return Ok(());
    }
    // A missing stage binary is reported before anything starts, too.
    processes::locate_binaries(&processes::stages(&cfg))?;
    install_signal_handlers();
    let run_id = a.run_id.clone().unwrap_or_else(group::new_run_id);
    let opts = GroupOptions {
        consumers: consumers(&a, &cfg, &run_id)?,
        run_id,
        duration: a.duration.map(Duration::from_secs_f64),
        frames: a.frames,
        warmup: Duration::from_millis(500),
        live: true,
        keep_logs: a.keep_logs,
        window: Duration::from_secs_f64(a.window.max(1.0)),
    };
    eprintln!(
        "rig {}: {} cameras ({}), level {}, capture {} at {}, clay {} (Ctrl-C stops)",
        opts.run_id,
        cfg.cameras()?.len(),
        cfg.rig.cameras,
        cfg.rig.level,
        match cfg.capture.source {
            handclay_rig_node::config::SourceKind::Sim => "sim",
            handclay_rig_node::config::SourceKind::Png => "png",
            handclay_rig_node::config::SourceKind::V4l => "v4l",
            handclay_rig_node::config::SourceKind::Images => "images",
        },
        if cfg.capture.rate_hz == 0.0 {
            "unthrottled".to_string()
        } else {
            format!("{} Hz", cfg.capture.rate_hz)
        },
        if !cfg.clay.enabled {
            "off".to_string()
        } else {
            format!("on ({})", cfg.clay.kind.name())
        }
    );
    let report = group::run_group(&cfg, &opts, &STOP)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).context("summary JSON")?
        );
    } else {
        print_summary(&report, &cfg);
    }
    if let Some(f) = &report.failure {
        anyhow::bail!(
            "the rig stopped on a failure: {f} (logs kept in {})",
            report.log_dir.display()
        );
    }
    group::check_no_stale(&report)?;
    Ok(())
}

fn print_summary(r: &GroupReport, cfg: &RigConfig) {
    let l = &r.latency_ms;
    println!(
        "rig {} stopped ({}) after {:.1} s: {} poses, {:.1} Hz sustained",
        r.run_id, r.stopped_by, r.elapsed_s, r.poses, r.throughput_hz
    );
    println!("latency ms        p50      p99      max");
    for (name, q) in [
        ("end to end", &l.end_to_end),
        ("fill frames", &l.fill),
        ("frames ipc", &l.frames_ipc),
        ("  hand-over", &l.frames_handover),
        ("carve", &l.carve),
        ("octree ipc", &l.octree_ipc),
        ("  hand-over", &l.octree_handover),
        ("fit", &l.fit),
        ("pose ipc", &l.pose_ipc),
    ] {
        println!("{name:<14} {:8.3} {:8.3} {:8.3}", q.p50, q.p99, q.max);
    }
    println!(
        "ipc share of end to end {:.2} %; tracking {:.0} % of poses; truth error (mean keypoint) p50 {:.1} mm p99 {:.1} mm",
        r.ipc_fraction * 100.0,
        r.tracking_fraction * 100.0,
        r.truth_error_mm.p50,
        r.truth_error_mm.p99
    );
    println!(
        "drops {}; clay step p50 {:.2} ms; memory: RSS {:.0} MB (shared pages counted per process), PSS {:.0} MB",
        r.drops, r.clay_step_ms.p50, r.rss_mb, r.pss_mb
    );
    for (name, p) in &r.processes {
        println!(
            "  {name:<8} cpu {:5.1} %  rss {:6.1} MB  restarts {}{}  exits {:?}",
            p.cpu_percent,
            p.rss_mb,
            p.restarts,
            if p.hangs > 0 {
                format!(" ({} hung)", p.hangs)
            } else {
                String::new()
            },
            p.exits
        );
    }
    if r.recovery.count > 0 {
        println!(
            "restarts: {} back (a pose of a new frame; the clay: its heartbeat) in mean {:.0} ms, max {:.0} ms after the exit",
            r.recovery.count, r.recovery.mean_ms, r.recovery.max_ms
        );
    }
    let ls = &r.losses;
    println!(
        "losses: {} episodes with the hand in sight, {} recovered, longest {} poses / {:.0} ms (p50 {:.0} ms); untrusted poses by reason {:?}",
        ls.episodes, ls.recovered, ls.longest_poses, ls.longest_ms, ls.recovery_ms.p50, ls.by_reason
    );
    if r.windows.len() > 1 {
        println!("window           poses    Hz   e2e p50   p99 ms  tracking  RSS MB");
        for w in &r.windows {
            println!(
                "{:6.0}-{:<6.0}s {:7} {:6.1} {:8.2} {:8.2} {:8.0} % {:7.1}{}",
                w.start_s,
                w.end_s,
                w.poses,
                w.rate_hz,
                w.end_to_end_ms.p50,
                w.end_to_end_ms.p99,
                w.tracking_fraction * 100.0,
                w.rss_mb,
                if w.partial { "  (partial)" } else { "" }
            );
        }
        let d = &r.drift;
        println!(
            "drift over {} full windows from the first: rate {:.1} %, p99 {:.1} % (rise at most {:.1} %), RSS {:.1} → {:.1} MB (max {:.1})",
            d.windows, d.rate_pct, d.p99_pct, d.p99_rise_pct, d.rss_mb_first, d.rss_mb_last, d.rss_mb_max
        );
    }
    if let Some(cap) = r.stages.get("capture") {
        if let (Some(ms), Some(views), Some(conf)) = (
            cap.segment_ms_per_view,
            cap.segment_views,
            cap.segment_min_confidence,
        ) {
            println!(
                "segmentation: {ms:.2} ms per view over {views} views; lowest view confidence in the last frame set {conf:.3}"
            );
        }
    }
    if let Some(h) = &r.hand {
        hand::print(h);
    }
    if let (true, Some(p)) = (cfg.clay.enabled, &cfg.clay.export) {
        println!("clay exported to {}", p.display());
    }
    if let Some(c) = &r.clay_check {
        println!(
            "clay as a solid: {} — closed {}, 2-manifold {}, {} of {} triangles self-intersecting, {} folded edges (largest turn {:.0}°), volume {:.1} cm³, thinnest wall {} (`handclay clay check`)",
            if c.is_solid() { "valid" } else { "NOT valid" },
            c.closed,
            c.non_manifold_vertices == 0,
            c.self_intersecting_triangles,
            c.triangles,
            c.folded_edges,
            c.max_fold_deg,
            c.volume / 1000.0,
            c.thinnest_wall.map_or("—".into(), |w| format!("{w:.2} mm"))
        );
    }
    for line in &r.clay_resumed {
        println!("{line} (the clay process was restarted)");
    }
    if !r.clay_resumed.is_empty() {
        match r.clay_steps_lost {
            0 => println!("clay: every published step was resumed, none lost"),
            n => println!("clay: {n} published steps were NOT resumed after a restart"),
        }
    }
    for line in &r.dead_runs_cleaned {
        println!("cleaned a dead run: {line}");
    }
    for (name, how) in &r.consumers {
        if how == "exit code 0" {
            println!("consumer {name}: {how}");
        } else {
            let log = r.log_dir.join(format!("{name}.log"));
            println!("consumer {name}: {how} (its log: {})", log.display());
        }
    }
    if !r.attached_at_stop.is_empty() {
        println!(
            "shared memory: still attached at the stop (consumers started by hand; their files go with them): {:?}",
            r.attached_at_stop
        );
    } else if r.stale_files.is_empty() {
        println!("shared memory: nothing of the run left in /dev/shm or /tmp/iceoryx2");
    } else {
        println!(
            "shared memory: {} files left: {:?}",
            r.stale_files.len(),
            r.stale_files
        );
    }
}
