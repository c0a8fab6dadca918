//! `handclay eval poses`.

use super::pipeline::Pipeline;
use super::FitArgs;
use crate::inputs::{load_rig, HandArgs};
use anyhow::{Context, Result};
use clap::Args;
use handclay_config::pose::PoseFile;
use handclay_fit::fitter::Fitter;
use handclay_geometry::hand::HandPose;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
#[command(
    after_help = "JSON (--json): {\"rig\", \"level\", \"method\", \"poses\": [{\"pose\", \"sum_error_mm\", \
\"mean_joint_error_mm\", \"max_joint_error_mm\", \"max_angle_error_deg\", \"iterations\", \"carve_ms\", \"field_ms\", \
\"fit_ms\", \"lost\"}], \"median_fit_ms\", \"median_carve_ms\"}"
)]
pub struct PosesArgs {
    /// Rig: a shipped rig name or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Pose file (TOML); default: the thesis's Pose-A…H.
    #[arg(long)]
    pub poses: Option<PathBuf>,
    #[command(flatten)]
    pub fit: FitArgs,
    #[command(flatten)]
    pub hand: HandArgs,
    /// Start the fit from the open hand (the experiment) or from the true pose (the error floor
    /// of the voxels and the model alone, for diagnosis).
    #[arg(long, default_value = "open", value_parser = ["open", "truth"])]
    pub start: String,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the table as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write per-pose pictures (silhouettes, voxels with the fitted and true skeletons) here.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Numeric columns of the table and the CSV: (JSON field, table heading).
const COLUMNS: [(&str, &str); 8] = [
    ("sum_error_mm", "sum mm"),
    ("mean_joint_error_mm", "mean mm"),
    ("max_joint_error_mm", "max mm"),
    ("max_angle_error_deg", "max deg"),
    ("iterations", "iter"),
    ("carve_ms", "carve ms"),
    ("field_ms", "field ms"),
    ("fit_ms", "fit ms"),
];

/// One numeric cell: integers as they are, other numbers with `digits` decimals.
fn cell(r: &serde_json::Value, key: &str, digits: usize) -> String {
    match &r[key] {
        v if v.is_u64() => v.to_string(),
        v => format!("{:.*}", digits, v.as_f64().unwrap_or(f64::NAN)),
    }
}

pub fn run(a: PosesArgs) -> Result<()> {
    let model = a.hand.model()?;
    let file = match &a.poses {
        Some(p) => PoseFile::load(p)?,
        None => PoseFile::thesis(),
    };
    let (rig, cams) = load_rig(&a.rig)?;
    let mut opts = a.fit.options()?;
    if a.start == "truth" {
        // The objective's floor: a local fit from the truth (no finger search, no coarse stage).
        opts.multistart = false;
        opts.coarse_iterations = 0;
    }
    let fitter = Fitter::new(&model, opts.clone())?;
    let mut pipe = Pipeline::new(&model, cams, a.fit.level, a.fit.unknown_outside)?;
    let start = model.flat_pose();
    if let Some(dir) = &a.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut rows = Vec::new();
    for entry in &file.pose {
        let truth = HandPose::from_entry(&model.spec, entry, model.coupled);
        truth
            .check(&model.ranges)
            .with_context(|| format!("pose '{}'", entry.name))?;
        let from = if a.start == "truth" { truth } else { start };
        let r = pipe.case(&model, &fitter, &truth, &from)?;
        if let Some(dir) = &a.png {
            let img = super::pictures::case_picture(&model, &pipe, &r.fit.pose, &truth);
            img.write_png(&dir.join(format!("{}.png", entry.name)))?;
        }
        rows.push(json!({
            "pose": entry.name,
            "sum_error_mm": r.errors.sum_mm,
            "mean_joint_error_mm": r.errors.mean_mm,
            "max_joint_error_mm": r.errors.max_mm,
            "max_angle_error_deg": r.errors.max_angle_deg,
            "iterations": r.fit.iterations,
            "cost": r.fit.cost,
            "cost_terms": r
                .fit
                .terms
                .iter()
                .map(|(n, v)| (n.to_string(), json!(v)))
                .collect::<serde_json::Map<_, _>>(),
            "render_ms": r.render_ms,
            "carve_ms": r.carve_ms,
            "field_ms": r.field_ms,
            "fit_ms": r.fit_ms,
            "outside_fraction": r.fit.outside_fraction,
            "keypoint_error_mm": handclay_geometry::hand::KEYPOINT_NAMES
                .iter()
                .zip(&r.errors.per_keypoint_mm)
                .map(|(n, e)| (n.to_string(), json!(e)))
                .collect::<serde_json::Map<_, _>>(),
            "fitted_dof": handclay_config::pose::DOF_NAMES
                .iter()
                .zip(r.fit.pose.dof)
                .map(|(n, v)| (n.to_string(), json!(v)))
                .collect::<serde_json::Map<_, _>>(),
            "lost": r.fit.lost.as_ref().map(|l| l.to_string()),
        }));
    }
    let med = |k: &str| {
        let mut v: Vec<f64> = rows
            .iter()
            .map(|r| r[k].as_f64().unwrap_or(f64::NAN))
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        crate::timing::median(&v)
    };
    let doc = json!({
        "rig": rig.name,
        "cameras": pipe.sim.cameras.len(),
        "level": a.fit.level,
        "method": opts.method.name(),
        "start": a.start,
        "poses": rows,
        "median_fit_ms": med("fit_ms"),
        "median_carve_ms": med("carve_ms"),
        "median_mean_joint_error_mm": med("mean_joint_error_mm"),
    });
    if let Some(p) = &a.csv {
        let mut s = format!("pose,{},lost\n", COLUMNS.map(|c| c.0).join(","));
        for r in doc["poses"].as_array().unwrap() {
            let vals: Vec<String> = COLUMNS.iter().map(|c| cell(r, c.0, 3)).collect();
            s += &format!(
                "{},{},{}\n",
                r["pose"].as_str().unwrap(),
                vals.join(","),
                r["lost"].as_str().unwrap_or("")
            );
        }
        std::fs::write(p, s).with_context(|| format!("writing {}", p.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "eval poses: rig {} ({} cameras), level {} ({} mm cells), method {}, from the {}",
        rig.name,
        pipe.sim.cameras.len(),
        a.fit.level,
        512.0 / (1u32 << a.fit.level) as f64,
        opts.method.name(),
        if a.start == "truth" {
            "true pose (error floor)"
        } else {
            "open hand"
        }
    );
    let head: Vec<String> = COLUMNS.iter().map(|c| format!("{:>9}", c.1)).collect();
    println!("{:8} {}  state", "pose", head.join(" "));
    for r in doc["poses"].as_array().unwrap() {
        let vals: Vec<String> = COLUMNS
            .iter()
            .map(|c| format!("{:>9}", cell(r, c.0, 2)))
            .collect();
        println!(
            "{:8} {}  {}",
            r["pose"].as_str().unwrap(),
            vals.join(" "),
            r["lost"].as_str().unwrap_or("ok")
        );
    }
    println!(
        "median: mean joint error {:.2} mm, carve {:.2} ms, fit {:.2} ms (one thread)",
        crate::eval::num(&doc["median_mean_joint_error_mm"]),
        crate::eval::num(&doc["median_carve_ms"]),
        crate::eval::num(&doc["median_fit_ms"])
    );
    Ok(())
}
