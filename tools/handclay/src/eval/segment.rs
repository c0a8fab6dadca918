//! `handclay eval segment`: silhouettes cut out of simulated camera images — random poses over
//! rigs of several sizes, each view's IoU against the exact silhouette for the adaptive model
//! and the classic one on the same images, the time per view and what each view reported.

use crate::inputs::{load_rig, HandArgs};
use crate::segment::{Classifier, ModelArg, SegmentFlags};
use crate::sim::SceneArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_capture::segment::iou;
use handclay_geometry::camera_image::camera_views;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};
use serde_json::json;
use std::time::Instant;

#[derive(Args)]
#[command(after_help = "\
Per rig, --poses random poses (kinds small, grasp, mixed, extreme in turn, the whole hand in \
every view) are rendered as colour images under --lighting (flat or real, and the scene flags), \
with --background-frames empty frames per camera, and cut out by the adaptive model and by the \
classic one. Times are per 640×480-or-so view on one core, median of --repeat runs (the model \
learning from the repeated frame as from a still scene). Example (the README's figures): \
handclay eval segment --lighting real --rigs thesis4,poly8,poly12 --poses 4 --seed 9001")]
pub struct EvalSegmentArgs {
    /// Rigs, comma-separated (shipped names or files).
    #[arg(long, default_value = "thesis4,poly8,poly12", value_delimiter = ',')]
    pub rigs: Vec<String>,
    /// Random poses per rig.
    #[arg(long, default_value_t = 4)]
    pub poses: usize,
    /// Seed of the poses and the images.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub hand: HandArgs,
    /// Empty frames per camera for the background model.
    #[arg(long, default_value_t = 3)]
    pub background_frames: usize,
    /// Runs per view for the time (median).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write per view DIR/<rig>-<pose>-<camera>.png: the camera image beside the adaptive
    /// silhouette's errors (green right, red added, blue missed).
    #[arg(long, value_name = "DIR")]
    pub png: Option<std::path::PathBuf>,
}

/// The image beside the errors of `got` against `truth` over a dimmed copy.
fn error_picture(img: &Rgb, got: &Mask, truth: &Mask) -> Rgb {
    let mut right = img.clone();
    for (k, px) in right.data.chunks_exact_mut(3).enumerate() {
        let (g, t) = (got.data[k] != 0, truth.data[k] != 0);
        let c = match (g, t) {
            (true, true) => [px[0] / 4, 100 + px[1] / 4, px[2] / 4],
            (true, false) => [255, 0, 0],
            (false, true) => [0, 90, 255],
            (false, false) => [px[0] / 2, px[1] / 2, px[2] / 2],
        };
        px.copy_from_slice(&c);
    }
    Rgb::tile(&[img.clone(), right], 2, 4, [255; 3])
}

struct Row {
    rig: String,
    pose: usize,
    camera: String,
    adaptive: f64,
    classic: f64,
    ms: f64,
    classic_ms: f64,
    confidence: f64,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(a: EvalSegmentArgs) -> Result<()> {
    if a.poses == 0 || a.background_frames == 0 || a.repeat == 0 {
        bail!("--poses, --background-frames and --repeat must be at least 1");
    }
    let scene = a.scene.scene()?;
    let model = a.hand.model()?;
    let sampler = PoseSampler::new(&model, Workspace::default());
    let mut rows = Vec::new();
    for (ri, rig_name) in a.rigs.iter().enumerate() {
        let (rig, cams) = load_rig(rig_name)?;
        let mut sim = SimRig::new(&model, cams, 2);
        let mut masks = Vec::new();
        for p in 0..a.poses {
            let mut rng = Rng::fork(a.seed ^ 0x5345_474d, (ri * 1000 + p) as u64);
            let kind = PoseKind::DEFAULT[p % PoseKind::DEFAULT.len()];
            let pose = (0..200)
                .find_map(|_| {
                    let d = sampler.draw(kind, &mut rng)?;
                    sim.render(&model, &d.pose, &mut masks);
                    fully_in_view(&masks, 2).then_some(d.pose)
                })
                .with_context(|| format!("rig {}: no pose in view in 200 draws", rig.name))?;
            let posed = sim.render(&model, &pose, &mut masks).clone();
            for (ci, cam) in sim.cameras.iter().enumerate() {
                let seed = Rng::fork(a.seed, (ri * 1000 + p * 50 + ci) as u64).next_u64();
                let (live, empty, truth) = camera_views(
                    cam,
                    &posed.surface,
                    sim.triangles(),
                    &scene,
                    seed,
                    a.background_frames,
                );
                let score = |model: ModelArg| -> Result<(f64, f64, f64)> {
                    let flags = SegmentFlags {
                        model,
                        ..crate::segment::default_flags()
                    };
                    let mut c = Classifier::from_frames(&flags, &empty, &cam.name)?;
                    let mut times = Vec::new();
                    let mut out = None;
                    for _ in 0..a.repeat {
                        let t0 = Instant::now();
                        out = Some(c.silhouette(&live)?);
                        times.push(t0.elapsed().as_secs_f64() * 1e3);
                    }
                    let (mask, report) = out.expect("repeat ≥ 1");
                    if let (Some(dir), ModelArg::Adaptive) = (&a.png, model) {
                        std::fs::create_dir_all(dir)?;
                        error_picture(&live, &mask, &truth)
                            .write_png(&dir.join(format!("{}-{p}-{}.png", rig.name, cam.name)))?;
                    }
                    Ok((iou(&mask, &truth)?, median(&mut times), report.confidence))
                };
                let (adaptive, ms, confidence) = score(ModelArg::Adaptive)?;
                let (classic, classic_ms, _) = score(ModelArg::Classic)?;
                rows.push(Row {
                    rig: rig.name.clone(),
                    pose: p,
                    camera: cam.name.clone(),
                    adaptive,
                    classic,
                    ms,
                    classic_ms,
                    confidence,
                });
            }
        }
    }
    let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (mut ad, mut cl) = (col(&|r| r.adaptive), col(&|r| r.classic));
    let (mut ms, mut cms) = (col(&|r| r.ms), col(&|r| r.classic_ms));
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let (ad_min, cl_min) = (min(&ad), min(&cl));
    let summary = json!({
        "views": rows.len(),
        "adaptive": {"min_iou": ad_min, "median_iou": median(&mut ad), "median_ms": median(&mut ms)},
        "classic": {"min_iou": cl_min, "median_iou": median(&mut cl), "median_ms": median(&mut cms)},
        "views_below_0_98": rows.iter().filter(|r| r.adaptive < 0.98).count(),
    });
    if a.json {
        let views: Vec<_> = rows
            .iter()
            .map(|r| {
                json!({"rig": r.rig, "pose": r.pose, "camera": r.camera, "iou": r.adaptive,
                    "classic_iou": r.classic, "ms": r.ms, "classic_ms": r.classic_ms,
                    "confidence": r.confidence})
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({"summary": summary, "views": views}))?
        );
    } else {
        println!("rig        pose camera  IoU adaptive  classic  confidence  ms (classic)");
        for r in &rows {
            println!(
                "{:10} {:4} {:7} {:12.4} {:8.4} {:11.3}  {:.2} ({:.2})",
                r.rig, r.pose, r.camera, r.adaptive, r.classic, r.confidence, r.ms, r.classic_ms
            );
        }
        println!(
            "{} views: adaptive IoU min {:.4} median {:.4}, {:.2} ms per view; classic min {:.4} median {:.4}, {:.2} ms; {} views below 0.98",
            rows.len(),
            summary["adaptive"]["min_iou"].as_f64().unwrap_or(f64::NAN),
            summary["adaptive"]["median_iou"].as_f64().unwrap_or(f64::NAN),
            summary["adaptive"]["median_ms"].as_f64().unwrap_or(f64::NAN),
            summary["classic"]["min_iou"].as_f64().unwrap_or(f64::NAN),
            summary["classic"]["median_iou"].as_f64().unwrap_or(f64::NAN),
            summary["classic"]["median_ms"].as_f64().unwrap_or(f64::NAN),
            summary["views_below_0_98"]
        );
    }
    Ok(())
}
