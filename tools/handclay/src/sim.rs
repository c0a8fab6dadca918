//! `handclay sim` and `handclay rigs`.

use crate::inputs::{load_rig, HandArgs, PoseArgs};
use crate::preview::sim_preview;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::hand::{KEYPOINT_NAMES, MAX_LEVEL};
use handclay_geometry::sim::SimRig;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
#[command(
    after_help = "Pixel convention: pixel (i, j) covers [i, i+1) x [j, j+1); it is inside the \
silhouette when its centre (i + 0.5, j + 0.5) lies in a projected triangle of the surface (edges included)."
)]
pub struct SimArgs {
    /// Rig: a shipped rig name (see `handclay rigs list`) or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    #[command(flatten)]
    pub hand: HandArgs,
    #[command(flatten)]
    pub pose: PoseArgs,
    /// Subdivision level of the rendered surface (2 = 1920 quads).
    #[arg(long, default_value_t = 2)]
    pub level: usize,
    /// Output folder: <camera>.png per camera, truth.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write preview.png: the silhouettes side by side and a shaded view of the hand.
    #[arg(long)]
    pub preview: bool,
    /// Azimuth and elevation (degrees) of the preview's shaded view.
    #[arg(long, num_args = 2, value_names = ["AZ", "EL"], default_values_t = [35.0, 40.0], allow_negative_numbers = true)]
    pub view: Vec<f64>,
}

pub fn run(a: SimArgs) -> Result<()> {
    if a.level > MAX_LEVEL {
        bail!("--level {}: at most {MAX_LEVEL}", a.level);
    }
    let model = a.hand.model()?;
    let (pose_name, pose) = a.pose.resolve(&model)?;
    let (rig, cams) = load_rig(&a.rig)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut sim = SimRig::new(&model, cams, a.level);
    let mut masks = Vec::new();
    let posed = sim.render(&model, &pose, &mut masks).clone();
    let mut files = Vec::new();
    for (cam, m) in sim.cameras.iter().zip(&masks) {
        let p = a.out.join(format!("{}.png", cam.name));
        m.write_png(&p)?;
        if m.count() == 0 {
            tracing::warn!(camera = %cam.name, "the hand is not visible in this camera");
        }
        files.push(p.display().to_string());
    }
    let dof: serde_json::Map<String, serde_json::Value> = DOF_NAMES
        .iter()
        .zip(pose.dof)
        .map(|(n, v)| (n.to_string(), json!(v)))
        .collect();
    let kp: serde_json::Map<String, serde_json::Value> = KEYPOINT_NAMES
        .iter()
        .zip(posed.skeleton.keypoints.iter())
        .map(|(n, p)| (n.to_string(), json!([p.x, p.y, p.z])))
        .collect();
    let truth = json!({
        "pose": pose_name,
        "rig": rig.name,
        "level": a.level,
        "units": {"angles": "degrees", "lengths": "mm"},
        "dof": dof,
        "keypoints": kp,
        "cameras": sim.cameras.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        // Each camera's 3×4 P (row-major) and image size, so other tools can use the scene.
        "projections": sim.cameras.iter().map(|c| (c.name.clone(), json!({
            "p": (0..3).map(|i| (0..4).map(|j| c.p[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
            "width": c.width,
            "height": c.height,
        }))).collect::<serde_json::Map<String, serde_json::Value>>(),
        "silhouettes": files,
        "pixel_convention": "pixel (i,j) covers [i,i+1)x[j,j+1); inside when its centre (i+0.5,j+0.5) is in a projected triangle",
    });
    std::fs::write(
        a.out.join("truth.json"),
        serde_json::to_string_pretty(&truth)?,
    )?;
    if a.preview {
        let img = sim_preview(&model, &posed, &masks, a.view[0], a.view[1]);
        img.write_png(&a.out.join("preview.png"))?;
    }
    println!(
        "pose {pose_name}, rig {} ({} cameras): silhouettes, truth.json{} in {}",
        rig.name,
        masks.len(),
        if a.preview { ", preview.png" } else { "" },
        a.out.display()
    );
    Ok(())
}

#[derive(Subcommand)]
pub enum RigsCmd {
    /// List the shipped rigs.
    List,
    /// Write the shipped rigs (generated) as TOML files into DIR.
    Generate { dir: PathBuf },
}

pub fn rigs(c: RigsCmd) -> Result<()> {
    match c {
        RigsCmd::List => {
            for r in handclay_geometry::rigs::shipped() {
                println!(
                    "{:10} {:2} cameras  {}",
                    r.name,
                    r.camera.len(),
                    r.description.unwrap_or_default()
                );
            }
        }
        RigsCmd::Generate { dir } => {
            std::fs::create_dir_all(&dir)?;
            for r in handclay_geometry::rigs::shipped() {
                let p = dir.join(format!("{}.toml", r.name));
                std::fs::write(&p, rig_text(&r))?;
                println!("{}", p.display());
            }
        }
    }
    Ok(())
}

pub fn rig_text(r: &handclay_config::rig::RigFile) -> String {
    format!(
        "# Generated by `handclay rigs generate` (geometry/src/rigs.rs documents the layout).\n{}",
        r.to_toml()
    )
}
