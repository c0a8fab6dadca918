//! `handclay sim` and `handclay rigs`.

use crate::inputs::{load_rig, HandArgs, PoseArgs};
use crate::preview::sim_preview;
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::camera_image::{camera_views, Backdrop, Scene};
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
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Seed of the images' backdrop texture and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Empty background frames per camera (each a different noise draw).
    #[arg(long, default_value_t = 3)]
    pub background_frames: usize,
    /// Add a forearm behind the hand (silhouettes and images), bent at the wrist by this many
    /// degrees: real cameras see one, and `handclay fit` cuts it off at the wrist.
    #[arg(long, value_name = "BEND_DEG", allow_negative_numbers = true)]
    pub forearm: Option<f64>,
}

/// How the camera images are lit and drawn (`sim --images`, `eval segment`).
#[derive(Args, Clone, Debug)]
pub struct SceneArgs {
    /// All at once: `flat` (the original scene: a light fixed to each camera, hard edges, the
    /// empty frames' exposure, noise 3) or `real` (a room's wall with skin-like hues, one
    /// lamp with the dark side at 25 %, highlights, anti-aliased edges, a deeper shadow,
    /// exposure and white balance within ±20 %, noise 5). The flags below override it.
    #[arg(long, value_enum, default_value_t = LightingArg::Flat)]
    pub lighting: LightingArg,
    /// Backdrop: a textured wall of cool colours, a blue board for chroma keying (key
    /// 40,75,190), or a room's wall of every hue with skin-like ones in places.
    #[arg(long, value_enum)]
    pub backdrop: Option<BackdropArg>,
    /// Sensor noise: σ in grey levels per channel.
    #[arg(long)]
    pub noise: Option<f64>,
    /// One lamp in the room (not one per camera), smooth skin; the brightness of the side
    /// facing away from it as a fraction of the lit side (e.g. 0.25).
    #[arg(long, value_name = "FRACTION")]
    pub dark_side: Option<f64>,
    /// Peak of the skin's highlight in grey levels (0: none).
    #[arg(long, value_name = "LEVELS")]
    pub specular: Option<f64>,
    /// Anti-aliased (4×4 sub-sampled) edges of the hand.
    #[arg(long)]
    pub antialias: bool,
    /// The live frame's exposure and white balance differ from the empty frames' by up to
    /// this fraction per channel (e.g. 0.2).
    #[arg(long, value_name = "FRACTION")]
    pub exposure: Option<f64>,
    /// Brightness under the hand's full cast shadow (0.6 flat, 0.5 real).
    #[arg(long, value_name = "FACTOR")]
    pub shadow: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LightingArg {
    Flat,
    Real,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BackdropArg {
    Checker,
    Blue,
    Room,
}

impl SceneArgs {
    /// The scene, checked.
    pub fn scene(&self) -> Result<Scene> {
        let mut s = match self.lighting {
            LightingArg::Flat => Scene::flat(Backdrop::Checker, 3.0),
            LightingArg::Real => Scene::real(),
        };
        if let Some(b) = self.backdrop {
            s.backdrop = match b {
                BackdropArg::Checker => Backdrop::Checker,
                BackdropArg::Blue => Backdrop::KeyBlue,
                BackdropArg::Room => Backdrop::Room,
            };
        }
        if let Some(n) = self.noise {
            if !(n.is_finite() && n >= 0.0) {
                bail!("--noise {n}: expected a σ ≥ 0 in grey levels");
            }
            s.noise = n;
        }
        if let Some(d) = self.dark_side {
            if !(d.is_finite() && (0.0..=1.0).contains(&d)) {
                bail!("--dark-side {d}: expected a fraction in 0..=1");
            }
            let real = handclay_geometry::camera_image::Lighting::real();
            s.lighting.light = real.light;
            s.lighting.smooth = true;
            s.lighting.ambient = d as f32;
        }
        if let Some(v) = self.specular {
            if !(v.is_finite() && (0.0..=255.0).contains(&v)) {
                bail!("--specular {v}: expected grey levels in 0..=255");
            }
            s.lighting.specular = v as f32;
            s.lighting.shininess = handclay_geometry::camera_image::Lighting::real().shininess;
        }
        if self.antialias {
            s.lighting.supersample = 4;
        }
        if let Some(e) = self.exposure {
            if !(e.is_finite() && (0.0..0.9).contains(&e)) {
                bail!("--exposure {e}: expected a fraction in 0..0.9");
            }
            s.exposure = e;
        }
        if let Some(f) = self.shadow {
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                bail!("--shadow {f}: expected a brightness factor in 0..=1");
            }
            s.shadow.factor = f as f32;
        }
        Ok(s)
    }
}

pub fn run(a: SimArgs) -> Result<()> {
    if a.level > MAX_LEVEL {
        bail!("--level {}: at most {MAX_LEVEL}", a.level);
    }
    let scene = a.scene.scene()?;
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
        write_camera_images(&a, &scene, &sim, &posed.surface, &triangles)?;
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
    scene: &Scene,
    sim: &SimRig,
    points: &[Point],
    triangles: &[[u32; 3]],
) -> Result<()> {
    let (img_dir, bg_dir) = (a.out.join("images"), a.out.join("background"));
    for d in [&img_dir, &bg_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    for (ci, cam) in sim.cameras.iter().enumerate() {
        let cam_seed = Rng::fork(a.seed, ci as u64).next_u64();
        let (live, empty, _) =
            camera_views(cam, points, triangles, scene, cam_seed, a.background_frames);
        live.write_png(&img_dir.join(format!("{}.png", cam.name)))?;
        for (k, img) in empty.iter().enumerate() {
            let name = match k {
                0 => format!("{}.png", cam.name),
                _ => format!("{}-{k}.png", cam.name),
            };
            img.write_png(&bg_dir.join(name))?;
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
