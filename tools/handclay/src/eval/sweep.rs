//! `handclay eval sweep`: the thesis's chapter 5 in one run — octree levels, camera counts on
//! the regular polyhedra, the fourth camera's position, coarse-to-fine against fine-only.

use super::pipeline::Pipeline;
use super::FitArgs;
use crate::inputs::{load_rig, HandArgs};
use crate::plot::{Plot, Series};
use crate::timing::median;
use anyhow::{Context, Result};
use clap::Args;
use handclay_config::pose::PoseFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::{FitOptions, Method};
use handclay_geometry::hand::{HandModel, HandPose};
use serde_json::{json, Value};
use std::path::PathBuf;

#[derive(Args)]
#[command(
    after_help = "JSON (--json): {\"levels\": [case], \"cameras\": [case], \"fourth\": [case], \"stages\": [case]} \
with case = {\"rig\", \"cameras\", \"level\", \"method\", \"mean_joint_error_mm\" (median over poses), \
\"max_joint_error_mm\" (worst pose), \"per_pose_mean_mm\": [..], \"fit_ms\", \"carve_ms\" (medians)}"
)]
pub struct SweepArgs {
    /// Pose file (default: the thesis's Pose-A…H).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Levels for the level sweep.
    #[arg(long, value_delimiter = ',', default_values_t = [6u8, 7, 8, 9])]
    pub levels: Vec<u8>,
    /// Which parts to run (comma-separated): levels, cameras, fourth, stages.
    #[arg(long, value_delimiter = ',', default_values_t = ["levels".to_string(), "cameras".into(), "fourth".into(), "stages".into()])]
    pub parts: Vec<String>,
    #[command(flatten)]
    pub fit: FitArgs,
    #[command(flatten)]
    pub hand: HandArgs,
    #[arg(long)]
    pub json: bool,
    /// Write CSV tables and PNG plots here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write, per case, a picture of its worst pose (silhouettes, voxels, fitted and true hand).
    #[arg(long)]
    pub png: Option<PathBuf>,
}

struct Runner<'a> {
    model: &'a HandModel,
    poses: Vec<(String, HandPose)>,
    /// Where to write each case's picture of its worst pose.
    png: Option<PathBuf>,
}

impl Runner<'_> {
    fn case(&self, rig: &str, level: u8, opts: &FitOptions, unknown: bool) -> Result<Value> {
        let (rf, cams) = load_rig(rig)?;
        let n = cams.len();
        let fitter = Fitter::new(self.model, opts.clone())?;
        let mut pipe = Pipeline::new(self.model, cams, level, unknown)?;
        let start = self.model.flat_pose();
        let (mut means, mut maxes, mut fit_ms, mut carve_ms) = (vec![], vec![], vec![], vec![]);
        let mut worst: Option<(f64, handclay_geometry::image::Rgb)> = None;
        for (name, truth) in &self.poses {
            let r = pipe
                .case(self.model, &fitter, truth, &start)
                .with_context(|| format!("{rig}, level {level}, {name}"))?;
            if self.png.is_some() && worst.as_ref().is_none_or(|(e, _)| r.errors.mean_mm > *e) {
                let img = super::pictures::case_picture(self.model, &pipe, &r.fit.pose, truth);
                worst = Some((r.errors.mean_mm, img));
            }
            means.push(r.errors.mean_mm);
            maxes.push(r.errors.max_mm);
            fit_ms.push(r.fit_ms);
            carve_ms.push(r.carve_ms);
        }
        let sorted = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(|a, b| a.total_cmp(b));
            s
        };
        if let (Some(dir), Some((_, img))) = (&self.png, worst) {
            std::fs::create_dir_all(dir)?;
            img.write_png(&dir.join(format!(
                "{}-L{level}-{}-worst.png",
                rf.name,
                opts.method.name()
            )))?;
        }
        let row = json!({
            "rig": rf.name,
            "cameras": n,
            "level": level,
            "method": opts.method.name(),
            "mean_joint_error_mm": median(&sorted(&means)),
            "worst_pose_mean_mm": means.iter().cloned().fold(0.0, f64::max),
            "max_joint_error_mm": maxes.iter().cloned().fold(0.0, f64::max),
            "per_pose_mean_mm": means,
            "fit_ms": median(&sorted(&fit_ms)),
            "carve_ms": median(&sorted(&carve_ms)),
        });
        eprintln!(
            "  {:9} {:2} cams  L{}  {:12}  mean {:5.2} mm (worst pose {:5.2})  fit {:6.1} ms  carve {:5.2} ms",
            rf.name,
            n,
            level,
            opts.method.name(),
            crate::eval::num(&row["mean_joint_error_mm"]),
            crate::eval::num(&row["worst_pose_mean_mm"]),
            crate::eval::num(&row["fit_ms"]),
            crate::eval::num(&row["carve_ms"])
        );
        Ok(row)
    }
}

fn csv(rows: &[Value]) -> String {
    let mut s = String::from("rig,cameras,level,method,mean_joint_error_mm,worst_pose_mean_mm,max_joint_error_mm,fit_ms,carve_ms\n");
    for r in rows {
        s += &format!(
            "{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
            r["rig"].as_str().unwrap(),
            r["cameras"],
            r["level"],
            r["method"].as_str().unwrap(),
            crate::eval::num(&r["mean_joint_error_mm"]),
            crate::eval::num(&r["worst_pose_mean_mm"]),
            crate::eval::num(&r["max_joint_error_mm"]),
            crate::eval::num(&r["fit_ms"]),
            crate::eval::num(&r["carve_ms"])
        );
    }
    s
}

pub fn run(a: SweepArgs) -> Result<()> {
    let model = a.hand.model()?;
    let file = match &a.poses {
        Some(p) => PoseFile::load(p)?,
        None => PoseFile::thesis(),
    };
    let poses = file
        .pose
        .iter()
        .map(|e| {
            (
                e.name.clone(),
                HandPose::from_entry(&model.spec, e, model.coupled),
            )
        })
        .collect();
    let runner = Runner {
        model: &model,
        poses,
        png: a.png.clone(),
    };
    let opts = a.fit.options()?;
    let level = a.fit.level;
    let unknown = a.fit.unknown_outside;
    let want = |p: &str| a.parts.iter().any(|x| x == p);
    let mut doc = json!({"method": opts.method.name(), "level": level});
    if want("levels") {
        eprintln!("octree levels (thesis4):");
        let rows: Vec<Value> = a
            .levels
            .iter()
            .map(|&l| runner.case("thesis4", l, &opts, unknown))
            .collect::<Result<_>>()?;
        doc["levels"] = json!(rows);
    }
    if want("cameras") {
        eprintln!("camera count (level {level}):");
        let rows: Vec<Value> = [
            "ortho3", "thesis4", "poly4", "poly6", "poly8", "poly12", "poly20",
        ]
        .iter()
        .map(|r| runner.case(r, level, &opts, unknown))
        .collect::<Result<_>>()?;
        doc["cameras"] = json!(rows);
    }
    if want("fourth") {
        eprintln!("fourth camera position (front + side + top + one, level {level}):");
        let rows: Vec<Value> = (1..=12)
            .map(|i| runner.case(&format!("fourth{i:02}"), level, &opts, unknown))
            .collect::<Result<_>>()?;
        doc["fourth"] = json!(rows);
    }
    if want("stages") {
        eprintln!("methods: ours; the voxel fit and the thesis's, coarse-to-fine and fine only (thesis4, level {level}):");
        let rows: Vec<Value> = [
            Method::Lm,
            Method::LmVoxels,
            Method::LmVoxelsFine,
            Method::Thesis,
            Method::ThesisFine,
        ]
        .iter()
        .map(|m| {
            runner.case(
                "thesis4",
                level,
                &FitOptions {
                    method: *m,
                    ..opts.clone()
                },
                unknown,
            )
        })
        .collect::<Result<_>>()?;
        doc["stages"] = json!(rows);
    }
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        for part in ["levels", "cameras", "fourth", "stages"] {
            if let Some(rows) = doc[part].as_array() {
                std::fs::write(out.join(format!("sweep-{part}.csv")), csv(rows))?;
                let x: Vec<f64> = rows
                    .iter()
                    .enumerate()
                    .map(|(i, r)| match part {
                        "levels" => crate::eval::num(&r["level"]),
                        "cameras" => crate::eval::num(&r["cameras"]),
                        _ => (i + 1) as f64,
                    })
                    .collect();
                let y: Vec<f64> = rows
                    .iter()
                    .map(|r| crate::eval::num(&r["mean_joint_error_mm"]))
                    .collect();
                let w: Vec<f64> = rows
                    .iter()
                    .map(|r| crate::eval::num(&r["worst_pose_mean_mm"]))
                    .collect();
                Plot::new()
                    .series(Series::xy(&x, &y, [40, 90, 200]))
                    .series(Series::xy(&x, &w, [220, 120, 40]))
                    .write_png(&out.join(format!("sweep-{part}.png")))?;
            }
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("eval sweep ({} poses, method {}, from the open hand): median over poses of the mean joint error", runner.poses.len(), opts.method.name());
    for part in ["levels", "cameras", "fourth", "stages"] {
        let Some(rows) = doc[part].as_array() else {
            continue;
        };
        println!("\n{part}:");
        println!(
            "{:10} {:>4} {:>5} {:>12} {:>10} {:>12} {:>9} {:>9}",
            "rig", "cams", "level", "method", "mean mm", "worst pose", "fit ms", "carve ms"
        );
        for r in rows {
            println!(
                "{:10} {:>4} {:>5} {:>12} {:>10.2} {:>12.2} {:>9.1} {:>9.2}",
                r["rig"].as_str().unwrap(),
                r["cameras"],
                r["level"],
                r["method"].as_str().unwrap(),
                crate::eval::num(&r["mean_joint_error_mm"]),
                crate::eval::num(&r["worst_pose_mean_mm"]),
                crate::eval::num(&r["fit_ms"]),
                crate::eval::num(&r["carve_ms"])
            );
        }
    }
    Ok(())
}
