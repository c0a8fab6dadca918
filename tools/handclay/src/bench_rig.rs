//! `handclay bench rig`: the rig's processes measured as a group — sustained throughput with
//! capture unthrottled, latency at set rates, per stage and end to end, drops, CPU per process,
//! group memory — against the same stages in one process without IPC (the baseline, in the
//! same run), and how the cost grows with cameras and levels.

use crate::rig::group::{self, GroupOptions, GroupReport};
use crate::rig::metrics::{quantiles, Quantiles};
use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use handclay_capture::{FrameSource, SimSource};
use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::{FitOptions, Method};
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_rig_node::config::RigConfig;
use handclay_rig_node::fit::fit_octree;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Seconds measured per scenario (after a warm-up of 0.5 s).
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    /// Only the main scenario (4 cameras, level 8, unthrottled) and its baseline.
    #[arg(long)]
    pub quick: bool,
}

#[derive(Serialize)]
struct Row {
    scenario: String,
    rig: String,
    cameras: usize,
    level: u8,
    rate_hz: f64,
    throughput_hz: f64,
    latency_ms: Quantiles,
    carve_ms: Quantiles,
    fit_ms: Quantiles,
    /// Every stage segment (fill, hand-overs, queueing, carve, fit, pose delivery).
    stages_ms: crate::rig::metrics::StageLatency,
    ipc_fraction: f64,
    drops: u64,
    poses: u64,
    cpu_percent: std::collections::BTreeMap<&'static str, f64>,
    rss_mb: f64,
    pss_mb: f64,
    truth_error_mm: f64,
    stale_files: usize,
}

#[derive(Serialize)]
struct Baseline {
    rig: String,
    level: u8,
    frames: usize,
    throughput_hz: f64,
    /// Render done → pose, one frame after another on one core.
    latency_ms: Quantiles,
    render_ms: Quantiles,
    carve_ms: Quantiles,
    fit_ms: Quantiles,
}

#[derive(Serialize)]
struct Doc {
    /// The main scenario (4 cameras 640×480, level 8, capture unthrottled).
    throughput_hz: f64,
    latency_ms: Quantiles,
    drops: u64,
    rss_mb: f64,
    pss_mb: f64,
    ipc_fraction: f64,
    baseline: Baseline,
    /// IPC group ÷ single process, same run.
    throughput_ratio: f64,
    latency_p50_ratio: f64,
    rows: Vec<Row>,
    seconds_per_scenario: f64,
    /// The forearm scenario ÷ the main one, same run (None with `--quick`).
    forearm_ratio: Option<ForearmRatio>,
}

#[derive(Serialize)]
struct ForearmRatio {
    throughput: f64,
    latency_p50: f64,
}

/// The forearm scenario's bend (the rig test's, `tests/rig_images.rs`).
const FOREARM_BEND_DEG: f64 = 12.0;

pub fn run(a: Args) -> Result<()> {
    let measure = Duration::from_secs_f64(a.seconds.max(0.5));
    // (name, rig, level, rate, the simulated forearm's bend).
    let mut scenarios: Vec<(String, &str, u8, f64, Option<f64>)> =
        vec![("unthrottled".into(), "thesis4", 8, 0.0, None)];
    if !a.quick {
        for hz in [20.0, 60.0, 120.0, 240.0] {
            scenarios.push((format!("{hz} Hz"), "thesis4", 8, hz, None));
        }
        for rig in ["poly8", "poly12", "poly20"] {
            scenarios.push(("cameras".into(), rig, 8, 0.0, None));
        }
        for level in [7, 9] {
            scenarios.push(("level".into(), "thesis4", level, 0.0, None));
        }
        // What every real camera sees: the forearm, cut at the wrist in carve.
        scenarios.push(("forearm".into(), "thesis4", 8, 0.0, Some(FOREARM_BEND_DEG)));
    }
    let mut rows = Vec::new();
    for (name, rig, level, rate, arm) in &scenarios {
        eprintln!("bench rig: {name}: {rig}, level {level} …");
        let mut cfg = scenario_config(rig, *level, *rate)?;
        cfg.capture.forearm_bend_deg = *arm;
        let r = run_scenario(&cfg, measure)?;
        rows.push(row(name, &cfg, &r)?);
    }
    eprintln!("bench rig: single-process baseline …");
    let baseline = run_baseline("thesis4", 8, measure + Duration::from_millis(500))?;
    let main = &rows[0];
    let forearm_ratio = rows
        .iter()
        .find(|r| r.scenario == "forearm")
        .map(|r| ForearmRatio {
            throughput: r.throughput_hz / main.throughput_hz.max(1e-9),
            latency_p50: r.latency_ms.p50 / main.latency_ms.p50.max(1e-9),
        });
    let doc = Doc {
        forearm_ratio,
        throughput_hz: main.throughput_hz,
        latency_ms: main.latency_ms,
        drops: main.drops,
        rss_mb: main.rss_mb,
        pss_mb: main.pss_mb,
        ipc_fraction: main.ipc_fraction,
        throughput_ratio: main.throughput_hz / baseline.throughput_hz.max(1e-9),
        latency_p50_ratio: main.latency_ms.p50 / baseline.latency_ms.p50.max(1e-9),
        baseline,
        rows,
        seconds_per_scenario: measure.as_secs_f64(),
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_table(&doc);
    }
    Ok(())
}

fn scenario_config(rig: &str, level: u8, rate: f64) -> Result<RigConfig> {
    let mut cfg = RigConfig::embedded_default();
    cfg.rig.cameras = rig.to_string();
    cfg.rig.level = level;
    cfg.capture.rate_hz = rate;
    cfg.clay.export = None;
    // Re-validated like a file would be (rig names, camera counts).
    Ok(RigConfig::parse(&cfg.to_toml(), "bench scenario", None)?)
}

fn run_scenario(cfg: &RigConfig, measure: Duration) -> Result<GroupReport> {
    let opts = GroupOptions {
        run_id: group::new_run_id(),
        duration: None,
        frames: None,
        warmup: Duration::from_millis(500),
        live: false,
        keep_logs: false,
        window: Duration::from_secs(60),
        consumers: Vec::new(),
    };
    // Time starts at the first pose: startup (model set-up in every process) is not measured.
    let stop = AtomicBool::new(false);
    let r = std::thread::scope(|s| {
        let h = s.spawn(|| group::run_group(cfg, &opts, &stop));
        let t = Instant::now();
        // Process start-up (hand model, fitter) is a few hundred ms; measure after it.
        std::thread::sleep(Duration::from_millis(1200) + measure);
        let _ = t;
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        h.join().expect("group thread")
    })?;
    if let Some(f) = &r.failure {
        anyhow::bail!("scenario failed: {f}");
    }
    Ok(r)
}

fn row(name: &str, cfg: &RigConfig, r: &GroupReport) -> Result<Row> {
    Ok(Row {
        scenario: name.to_string(),
        rig: cfg.rig.cameras.clone(),
        cameras: cfg.cameras()?.len(),
        level: cfg.rig.level,
        rate_hz: cfg.capture.rate_hz,
        throughput_hz: r.throughput_hz,
        latency_ms: r.latency_ms.end_to_end,
        carve_ms: r.latency_ms.carve,
        fit_ms: r.latency_ms.fit,
        stages_ms: r.latency_ms.clone(),
        ipc_fraction: r.ipc_fraction,
        drops: r.drops,
        poses: r.poses_measured,
        cpu_percent: r
            .processes
            .iter()
            .map(|(n, p)| (*n, p.cpu_percent))
            .collect(),
        rss_mb: r.rss_mb,
        pss_mb: r.pss_mb,
        truth_error_mm: r.truth_error_mm.p50,
        stale_files: r.stale_files.len(),
    })
}

/// The same stages in one process, no IPC: render → carve → voxel model + field → track.
fn run_baseline(rig: &str, level: u8, time: Duration) -> Result<Baseline> {
    let cfg = scenario_config(rig, level, 0.0)?;
    let cams = cfg.cameras()?;
    let model = HandModel::default_adult();
    let mut source = SimSource::new(
        HandModel::default_adult(),
        cams.clone(),
        cfg.capture.motion_step_deg,
        cfg.capture.motion_step_mm,
    )?;
    let mut carver = Carver::new(
        &cams,
        CarveConfig {
            level,
            ..CarveConfig::default()
        },
    )?;
    let fitter = Fitter::new(&model, FitOptions::tracking(Method::Lm))?;
    let mut tracker = Tracker::new(fitter);
    let mut voxels = VoxelModel::default();
    let mut masks: Vec<Mask> = Vec::new();
    let (mut render, mut carve, mut fit, mut e2e) = (vec![], vec![], vec![], vec![]);
    let t_start = Instant::now();
    let mut measured_from = None;
    while t_start.elapsed() < time {
        let t0 = Instant::now();
        // Played in time like the capture process does: the hand moves at playback_fps.
        source.seek((t_start.elapsed().as_secs_f64() * cfg.capture.playback_fps) as usize);
        source.next_frame(&mut masks)?;
        let t1 = Instant::now();
        carver.set_silhouettes(&masks)?;
        let mut octree = std::mem::take(&mut voxels.octree);
        carver.carve_into(&mut octree)?;
        let t2 = Instant::now();
        let sil = cfg.fit.silhouettes.then(|| Silhouettes::new(&cams, &masks));
        fit_octree(&mut tracker, &mut voxels, octree, sil.as_ref(), false)
            .context("baseline fit")?;
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        // The same warm-up as the group's: the first 0.5 s are left out.
        if t_start.elapsed() < Duration::from_millis(500) {
            continue;
        }
        measured_from.get_or_insert(t0);
        render.push(ms(t0, t1));
        carve.push(ms(t1, t2));
        fit.push(ms(t2, t3));
        e2e.push(ms(t1, t3));
    }
    let span = measured_from
        .map(|t| t.elapsed().as_secs_f64())
        .unwrap_or(1.0);
    Ok(Baseline {
        rig: rig.to_string(),
        level,
        frames: e2e.len(),
        throughput_hz: e2e.len() as f64 / span,
        latency_ms: quantiles(e2e),
        render_ms: quantiles(render),
        carve_ms: quantiles(carve),
        fit_ms: quantiles(fit),
    })
}

fn print_table(d: &Doc) {
    println!(
        "handclay bench rig ({} s per scenario; p50 = median over the poses of a run; ms; queue = octree waiting for fit, handovr = the two IPC wake-ups)",
        d.seconds_per_scenario
    );
    println!(
        "{:<12} {:<8} {:>4} {:>3} {:>6} {:>8} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6} {:>7} {:>6} {:>6} {:>26} {:>6} {:>6}",
        "scenario", "rig", "cams", "lvl", "rate", "poses/s", "e2e p50", "p99", "max", "carve", "queue", "fit", "handovr", "ipc %", "drops", "cpu % cap/carve/fit/clay", "RSS MB", "PSS MB"
    );
    for r in &d.rows {
        let cpu = |n: &str| r.cpu_percent.get(n).copied().unwrap_or(0.0);
        println!(
            "{:<12} {:<8} {:>4} {:>3} {:>6} {:>8.1} {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>6.2} {:>6.2} {:>7.3} {:>6.2} {:>6} {:>26} {:>6.0} {:>6.0}",
            r.scenario,
            r.rig,
            r.cameras,
            r.level,
            if r.rate_hz == 0.0 { "max".to_string() } else { format!("{}", r.rate_hz) },
            r.throughput_hz,
            r.latency_ms.p50,
            r.latency_ms.p99,
            r.latency_ms.max,
            r.carve_ms.p50,
            r.stages_ms.octree_ipc.p50,
            r.fit_ms.p50,
            r.stages_ms.frames_handover.p50 + r.stages_ms.octree_handover.p50,
            r.ipc_fraction * 100.0,
            r.drops,
            format!("{:.0}/{:.0}/{:.0}/{:.0}", cpu("capture"), cpu("carve"), cpu("fit"), cpu("clay")),
            r.rss_mb,
            r.pss_mb,
        );
    }
    let b = &d.baseline;
    println!(
        "single process, no IPC ({} L{}): {:.1} frames/s, latency p50 {:.2} p99 {:.2} max {:.2} ms (render {:.2}, carve {:.2}, field+fit {:.2} ms p50)",
        b.rig, b.level, b.throughput_hz, b.latency_ms.p50, b.latency_ms.p99, b.latency_ms.max, b.render_ms.p50, b.carve_ms.p50, b.fit_ms.p50
    );
    println!(
        "IPC group ÷ single process: throughput {:.2}×, latency p50 {:.2}×; IPC share of end to end {:.2} %",
        d.throughput_ratio,
        d.latency_p50_ratio,
        d.ipc_fraction * 100.0
    );
    if let Some(f) = &d.forearm_ratio {
        println!(
            "forearm in view ÷ without (the main scenario): throughput {:.2}×, latency p50 {:.2}×",
            f.throughput, f.latency_p50
        );
    }
}
