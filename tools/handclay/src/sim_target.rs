//! `handclay calibrate render`: the calibration target through a simulated rig, as the camera
//! images `handclay calibrate --images` reads, with the true projection matrices.

use crate::inputs::load_rig;
use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_config::target::TargetFile;
use handclay_geometry::calibration::render::{render_target, TargetRender};
use handclay_geometry::calibration::target::Target;
use handclay_geometry::camera::Camera;
use rayon::prelude::*;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
pub struct RenderArgs {
    /// Rig: a shipped rig name (see `handclay rigs list`) or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Calibration target: a shipped target name (`box`) or a target file (TOML).
    #[arg(long, default_value = "box")]
    pub target: String,
    /// Output folder: <camera>.png (RGB8) per camera and truth.json (each camera's true P).
    #[arg(long)]
    pub out: PathBuf,
    /// Sensor noise: σ in grey levels per channel.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Seed of the backdrop texture and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sub-samples per pixel side (anti-aliasing: 4 = 16 samples per pixel).
    #[arg(long, default_value_t = 4)]
    pub supersample: u32,
}

pub fn run(a: RenderArgs) -> Result<()> {
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        bail!("--noise {}: expected a σ ≥ 0 in grey levels", a.noise);
    }
    if !(1..=16).contains(&a.supersample) {
        bail!("--supersample {}: expected 1..=16", a.supersample);
    }
    let file = TargetFile::load_or_named(&a.target)?;
    let target = Target::from_file(&file);
    let (rig, cams) = load_rig(&a.rig)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let written: Vec<Result<String>> = cams
        .par_iter()
        .enumerate()
        .map(|(ci, cam)| {
            let opts = TargetRender {
                supersample: a.supersample,
                noise: a.noise,
                // Each camera its own backdrop and noise stream.
                seed: a.seed.wrapping_mul(1_000_003).wrapping_add(ci as u64),
            };
            let path = a.out.join(format!("{}.png", cam.name));
            render_target(cam, &target, &opts).write_png(&path)?;
            Ok(path.display().to_string())
        })
        .collect();
    let files = written.into_iter().collect::<Result<Vec<_>>>()?;
    let truth = json!({
        "rig": rig.name,
        "target": file.name,
        "noise": a.noise,
        "seed": a.seed,
        "cameras": cams.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        // Each camera's 3×4 P (row-major) and image size, as `handclay sim` writes them.
        "projections": projections(&cams),
        "images": files,
        "pixel_convention": "pixel (i,j) covers [i,i+1)x[j,j+1); its centre is (i+0.5,j+0.5)",
    });
    std::fs::write(
        a.out.join("truth.json"),
        serde_json::to_string_pretty(&truth)?,
    )?;
    println!(
        "target {}, rig {} ({} cameras, noise σ = {}): <camera>.png, truth.json in {}",
        file.name,
        rig.name,
        cams.len(),
        a.noise,
        a.out.display()
    );
    Ok(())
}

pub fn projections(cams: &[Camera]) -> serde_json::Map<String, serde_json::Value> {
    cams.iter()
        .map(|c| {
            let p: Vec<Vec<f64>> = (0..3)
                .map(|i| (0..4).map(|j| c.p[(i, j)]).collect())
                .collect();
            (
                c.name.clone(),
                json!({"p": p, "width": c.width, "height": c.height}),
            )
        })
        .collect()
}
