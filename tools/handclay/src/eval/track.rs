//! `handclay eval track`: the scripted manipulative motion tracked frame to frame.

use super::pipeline::{errors, Pipeline};
use super::FitArgs;
use crate::inputs::{load_rig, HandArgs};
use crate::plot::{Plot, Series};
use anyhow::{Context, Result};
use clap::Args;
use handclay_config::pose::PoseFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::Observation;
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
#[command(
    after_help = "JSON (--json): {\"rig\", \"level\", \"method\", \"step_deg\", \"frames\", \"losses\", \
\"recoveries\", \"mean_joint_error_mm\" {\"median\", \"p90\", \"max\"}, \"fit_ms\" {\"median\", \"p90\", \"max\"}, \
\"per_frame\": [{\"frame\", \"key\", \"mean_joint_error_mm\", \"max_joint_error_mm\", \"lost\", \"fit_ms\", \"carve_ms\", \"field_ms\"}]}"
)]
pub struct TrackArgs {
    /// Largest change of any joint between frames (degrees); the wrist moves at most STEP/4 mm.
    #[arg(long, default_value_t = 15.0)]
    pub step: f64,
    /// Keyframes (a pose file played in order); default: the shipped grasp–pinch–press motion.
    #[arg(long, conflicts_with = "random")]
    pub sequence: Option<PathBuf>,
    /// Instead of a sequence: random keyframes drawn from this seed (kinds in turn, the wrist
    /// anywhere in the workspace), the motion between them collision-free and in view.
    #[arg(long)]
    pub random: Option<u64>,
    /// Random motion: number of keyframes.
    #[arg(long, default_value_t = 8)]
    pub keys: usize,
    /// Random motion: pose kinds of the keyframes (comma-separated, used in turn).
    #[arg(long, default_value = "small,grasp,mixed,extreme")]
    pub kinds: String,
    /// Random motion: workspace ± translation (mm) and ± rotation (degrees) per axis.
    #[arg(long, default_value_t = 60.0)]
    pub workspace_mm: f64,
    #[arg(long, default_value_t = 45.0)]
    pub workspace_deg: f64,
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    #[command(flatten)]
    pub fit: FitArgs,
    #[command(flatten)]
    pub hand: HandArgs,
    /// First frame: `known` (the user holds the open hand in the displayed model, thesis
    /// §4.5.1) or `voxels` (placed automatically from the voxels, §3.5.3).
    #[arg(long, default_value = "known", value_parser = ["known", "voxels"])]
    pub init: String,
    #[arg(long)]
    pub json: bool,
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a plot of the per-frame error and pictures of every 10th frame here.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

fn stats(mut v: Vec<f64>) -> serde_json::Value {
    v.sort_by(|a, b| a.total_cmp(b));
    json!({
        "median": crate::timing::median(&v),
        "p90": crate::timing::percentile(&v, 0.9),
        "max": v.last().copied().unwrap_or(f64::NAN),
    })
}

pub fn run(a: TrackArgs) -> Result<()> {
    let model = a.hand.model()?;
    if !(a.step > 0.0 && a.step.is_finite()) {
        anyhow::bail!("--step {}: expected a positive number of degrees", a.step);
    }
    let (rig, cams) = load_rig(&a.rig)?;
    let motion = match (&a.sequence, a.random) {
        (Some(p), _) => Motion::from_file(&model, &PoseFile::load(p)?),
        (None, Some(seed)) => {
            let kinds =
                PoseKind::parse_list(&a.kinds).map_err(|e| anyhow::anyhow!("--kinds: {e}"))?;
            let sampler = PoseSampler::new(
                &model,
                Workspace {
                    translation_mm: [a.workspace_mm; 3],
                    rotation_deg: [a.workspace_deg; 3],
                },
            );
            let mut probe =
                Pipeline::new(&model, cams.clone(), a.fit.level, a.fit.unknown_outside)?;
            super::random::random_motion(&sampler, &mut probe, &kinds, a.keys, seed, a.step)?.0
        }
        (None, None) => Motion::manipulation(&model),
    };
    for (k, n) in motion.keys.iter().zip(&motion.names) {
        k.check(&model.ranges)
            .with_context(|| format!("keyframe '{n}'"))?;
    }
    let frames = motion.frames(a.step, a.step / 4.0);
    let opts = a.fit.options()?;
    // Tracking: each frame starts from the last (a loss still triggers the searches: see
    // Tracker::step).
    let opts = handclay_fit::FitOptions {
        method: opts.method,
        fit_wrist: opts.fit_wrist,
        ..handclay_fit::FitOptions::tracking(opts.method)
    };
    let fitter = Fitter::new(&model, opts.clone())?;
    let mut tracker = Tracker::new(fitter);
    if a.init == "known" {
        tracker.seed(frames[0].0);
    }
    let mut pipe = Pipeline::new(&model, cams.clone(), a.fit.level, a.fit.unknown_outside)?;
    if let Some(d) = &a.png {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut rows = Vec::new();
    for (i, (truth, key)) in frames.iter().enumerate() {
        let (_, carve_ms, field_ms) = pipe.observe(&model, truth)?;
        let t = Instant::now();
        let field = CarvedField::new(&pipe.voxels);
        let sil = Silhouettes::new(&cams, &pipe.masks);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        let r = tracker.step(&obs)?;
        let fit_ms = t.elapsed().as_secs_f64() * 1e3;
        let e = errors(&model, &r.pose, truth);
        if let Some(d) = &a.png {
            if i % 10 == 0 {
                super::pictures::case_picture(&model, &pipe, &r.pose, truth)
                    .write_png(&d.join(format!("frame{i:04}.png")))?;
            }
        }
        rows.push(json!({
            "frame": i,
            "key": motion.names[*key],
            "mean_joint_error_mm": e.mean_mm,
            "max_joint_error_mm": e.max_mm,
            "max_angle_error_deg": e.max_angle_deg,
            "lost": r.lost.as_ref().map(|l| l.to_string()),
            "fit_ms": fit_ms,
            "carve_ms": carve_ms,
            "field_ms": field_ms,
            "iterations": r.iterations,
        }));
    }
    let col = |k: &str| {
        rows.iter()
            .map(|r| r[k].as_f64().unwrap_or(f64::NAN))
            .collect::<Vec<f64>>()
    };
    let trusted: Vec<f64> = rows
        .iter()
        .filter(|r| r["lost"].is_null())
        .map(|r| crate::eval::num(&r["mean_joint_error_mm"]))
        .collect();
    let doc = json!({
        "rig": rig.name,
        "level": a.fit.level,
        "method": opts.method.name(),
        "step_deg": a.step,
        "init": a.init,
        "frames": rows.len(),
        "lost_frames": rows.iter().filter(|r| !r["lost"].is_null()).count(),
        "losses": tracker.losses,
        "recoveries": tracker.recoveries,
        "mean_joint_error_mm": stats(col("mean_joint_error_mm")),
        "trusted_mean_joint_error_mm": stats(trusted),
        "max_angle_error_deg": stats(col("max_angle_error_deg")),
        "fit_ms": stats(col("fit_ms")),
        "carve_ms": stats(col("carve_ms")),
        "field_ms": stats(col("field_ms")),
        "per_frame": rows,
    });
    if let Some(p) = &a.csv {
        let mut s = String::from("frame,key,mean_joint_error_mm,max_joint_error_mm,max_angle_error_deg,lost,fit_ms,carve_ms,field_ms\n");
        for r in doc["per_frame"].as_array().unwrap() {
            s += &format!(
                "{},{},{:.3},{:.3},{:.2},{},{:.3},{:.3},{:.3}\n",
                r["frame"],
                r["key"].as_str().unwrap(),
                crate::eval::num(&r["mean_joint_error_mm"]),
                crate::eval::num(&r["max_joint_error_mm"]),
                crate::eval::num(&r["max_angle_error_deg"]),
                r["lost"].as_str().unwrap_or(""),
                crate::eval::num(&r["fit_ms"]),
                crate::eval::num(&r["carve_ms"]),
                crate::eval::num(&r["field_ms"])
            );
        }
        std::fs::write(p, s).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(d) = &a.png {
        let err = col("mean_joint_error_mm");
        let lost: Vec<f64> = rows
            .iter()
            .map(|r| {
                if r["lost"].is_null() {
                    f64::NAN
                } else {
                    crate::eval::num(&r["mean_joint_error_mm"])
                }
            })
            .collect();
        Plot::new()
            .series(Series::line(&err, [40, 90, 200]))
            .series(Series::points(&lost, [220, 40, 40]))
            .write_png(&d.join("track-error.png"))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let m = &doc["mean_joint_error_mm"];
    let f = &doc["fit_ms"];
    println!(
        "eval track: {} frames, at most {}° per frame, rig {} ({} cameras), level {}, method {}, first frame {}",
        doc["frames"], a.step, rig.name, cams.len(), a.fit.level, opts.method.name(), a.init
    );
    println!(
        "mean joint error: median {:.2} mm, p90 {:.2} mm, max {:.2} mm; lost frames {}, losses {}, recoveries {}",
        crate::eval::num(&m["median"]),
        crate::eval::num(&m["p90"]),
        crate::eval::num(&m["max"]),
        doc["lost_frames"],
        doc["losses"],
        doc["recoveries"]
    );
    println!(
        "fit per frame: median {:.2} ms, p90 {:.2} ms; carve median {:.2} ms, field median {:.2} ms (one thread)",
        crate::eval::num(&f["median"]),
        crate::eval::num(&f["p90"]),
        crate::eval::num(&doc["carve_ms"]["median"]),
        crate::eval::num(&doc["field_ms"]["median"])
    );
    Ok(())
}
