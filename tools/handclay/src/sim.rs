//! `handclay sim` and `handclay rigs`.

use crate::inputs::{load_rig, HandArgs, PoseArgs};
use crate::preview::sim_preview;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::camera_image::{
    backdrop, compose, render_hand, shadow_map, Backdrop, Shadow,
};
use handclay_geometry::forearm::Forearm;
use handclay_geometry::hand::{KEYPOINT_NAMES, MAX_LEVEL};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::SimRig;
use handclay_geometry::Point;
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
    /// Output folder: <camera>.png per camera, truth.json (and images/, background/ with --images).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write preview.png: the silhouettes side by side and a shaded view of the hand.
    #[arg(long)]
    pub preview: bool,
    /// Azimuth and elevation (degrees) of the preview's shaded view.
    #[arg(long, num_args = 2, value_names = ["AZ", "EL"], default_values_t = [35.0, 40.0], allow_negative_numbers = true)]
    pub view: Vec<f64>,
    /// Also write colour camera images (RGB8): images/<camera>.png, the shaded hand over a
    /// textured backdrop with its soft shadow and sensor noise, and the empty backdrop
    /// background/<camera>.png, background/<camera>-1.png, … (for `handclay segment`).
    #[arg(long)]
    pub images: bool,
    /// Sensor noise of the camera images: σ in grey levels per channel.
    #[arg(long, default_value_t = 3.0)]
    pub noise: f64,
    /// Seed of the images' backdrop texture and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Backdrop of the camera images: a textured wall, or a blue board for chroma keying
    /// (key 40,75,190).
    #[arg(long, value_enum, default_value_t = BackdropArg::Checker)]
    pub backdrop: BackdropArg,
    /// Empty background frames per camera (each a different noise draw).
    #[arg(long, default_value_t = 3)]
    pub background_frames: usize,
    /// Add a forearm behind the hand (silhouettes and images), bent at the wrist by this many
    /// degrees: real cameras see one, and `handclay fit` cuts it off at the wrist.
    #[arg(long, value_name = "BEND_DEG", allow_negative_numbers = true)]
    pub forearm: Option<f64>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BackdropArg {
    Checker,
    Blue,
}

pub fn run(a: SimArgs) -> Result<()> {
    if a.level > MAX_LEVEL {
        bail!("--level {}: at most {MAX_LEVEL}", a.level);
    }
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        bail!("--noise {}: expected a σ ≥ 0 in grey levels", a.noise);
    }
    if a.images && a.background_frames == 0 {
        bail!("--background-frames 0: --images writes at least one empty frame per camera");
    }
    let model = a.hand.model()?;
    let (pose_name, pose) = a.pose.resolve(&model)?;
    let (rig, cams) = load_rig(&a.rig)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut sim = SimRig::new(&model, cams, a.level);
    let mut masks = Vec::new();
    let mut posed = sim.render(&model, &pose, &mut masks).clone();
    let mut triangles = sim.triangles().to_vec();
    if let Some(bend) = a.forearm {
        if !(bend.is_finite() && bend.abs() <= 60.0) {
            bail!("--forearm {bend}: expected a bend within ±60°");
        }
        let arm = Forearm::adult(&model, bend);
        arm.render_into(&model, &pose, &sim.cameras, &mut masks);
        // The camera images draw hand and arm as one surface.
        let (points, tris) = arm.surface(&model, &pose);
        let base = posed.surface.len() as u32;
        triangles.extend(tris.iter().map(|t| t.map(|i| i + base)));
        posed.surface.extend(points);
    }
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
        "forearm_bend_deg": a.forearm,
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
    if a.images {
        write_camera_images(&a, &sim, &posed.surface, &triangles)?;
    }
    if a.preview {
        let img = sim_preview(&model, &posed, &masks, a.view[0], a.view[1]);
        img.write_png(&a.out.join("preview.png"))?;
    }
    println!(
        "pose {pose_name}, rig {} ({} cameras): silhouettes, truth.json{}{} in {}",
        rig.name,
        masks.len(),
        if a.images {
            ", images/, background/"
        } else {
            ""
        },
        if a.preview { ", preview.png" } else { "" },
        a.out.display()
    );
    Ok(())
}

/// images/<camera>.png and background/<camera>[-k].png: deterministic per --seed, each
/// camera and frame with its own noise stream.
fn write_camera_images(
    a: &SimArgs,
    sim: &SimRig,
    points: &[Point],
    triangles: &[[u32; 3]],
) -> Result<()> {
    let (img_dir, bg_dir) = (a.out.join("images"), a.out.join("background"));
    for d in [&img_dir, &bg_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let kind = match a.backdrop {
        BackdropArg::Checker => Backdrop::Checker,
        BackdropArg::Blue => Backdrop::KeyBlue,
    };
    for (ci, cam) in sim.cameras.iter().enumerate() {
        let cam_seed = Rng::fork(a.seed, ci as u64).next_u64();
        let wall = backdrop(cam.width, cam.height, kind, cam_seed);
        let hand = render_hand(cam, points, triangles, cam_seed);
        let shadow = shadow_map(&hand.mask, &Shadow::default());
        let mut rng = Rng::fork(cam_seed, 0);
        let (w, h) = (cam.width, cam.height);
        compose(w, h, &wall, Some(&hand), Some(&shadow), a.noise, &mut rng)
            .write_png(&img_dir.join(format!("{}.png", cam.name)))?;
        for k in 0..a.background_frames {
            let name = match k {
                0 => format!("{}.png", cam.name),
                _ => format!("{}-{k}.png", cam.name),
            };
            let mut rng = Rng::fork(cam_seed, 1 + k as u64);
            compose(w, h, &wall, None, None, a.noise, &mut rng).write_png(&bg_dir.join(name))?;
        }
    }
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
