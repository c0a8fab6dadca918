//! `handclay calibrate`: DLT calibration. From a CSV of correspondences (one camera, the
//! thesis's p34 = 1 least squares), or from camera images of a marker target (every camera
//! of a rig at once: markers detected, normalised DLT refined on the reprojection error, a rig
//! file written); `handclay calibrate render` makes such images with a simulated rig.

use crate::sim_target::{self, RenderArgs};
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Subcommand};
use handclay_config::rig::RigFile;
use handclay_config::target::TargetFile;
use handclay_geometry::calibration::detect::detect_markers;
use handclay_geometry::calibration::target::Target;
use handclay_geometry::calibration::{fit_camera, CameraFit};
use handclay_geometry::camera::{calibrate_dlt, Camera, Correspondence};
use handclay_geometry::image::Rgb;
use nalgebra::{Matrix3x4, Vector3};
use rayon::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = "Modes:\n  --points CSV                          one camera from X,Y,Z,u,v rows (p34 = 1)\n  \
--images DIR --target T --out RIG.toml every <camera>.png in DIR, from the markers of target T\n  \
render --rig R --target T --out DIR    the target through a simulated rig (images + truth.json)"
)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub cmd: Option<CalibrateCmd>,
    /// CSV with columns X,Y,Z,u,v (mm, pixels); a header line is allowed. At least 6
    /// non-coplanar points.
    #[arg(long, required_unless_present = "images", conflicts_with_all = ["images", "target", "out", "cameras", "truth"])]
    pub points: Option<PathBuf>,
    /// Folder of camera images, <camera>.png each (RGB or grey, 8 bit), all showing the target.
    #[arg(long, requires_all = ["target", "out"])]
    pub images: Option<PathBuf>,
    /// With --images: the calibration target, a shipped name (`box`) or a target file (TOML).
    #[arg(long)]
    pub target: Option<String>,
    /// With --images: the rig file to write (the cameras by projection matrix).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With --images: the cameras to calibrate, comma-separated; each needs DIR/<name>.png.
    /// Default: every PNG in DIR.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// With --images: a truth.json of `calibrate render` (or `sim`); also report how far the
    /// target's corners land, projected by the recovered against the true P.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// With --points: write the camera into this rig file (created if missing; a camera of the
    /// same name is replaced).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// With --points: camera name in the rig file. With --images: the rig's name (default: the
    /// --out file's stem).
    #[arg(long)]
    pub name: Option<String>,
    /// With --points: image size of the camera (pixels).
    #[arg(long, num_args = 2, value_names = ["W", "H"], default_values_t = [640, 480])]
    pub size: Vec<u32>,
}

#[derive(Subcommand)]
pub enum CalibrateCmd {
    /// Render the calibration target through a rig's cameras: <camera>.png and truth.json.
    Render(RenderArgs),
}

pub fn read_correspondences(path: &Path) -> Result<Vec<Correspondence>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match nums {
            Ok(v) if v.len() == 5 => out.push(Correspondence {
                world: Vector3::new(v[0], v[1], v[2]),
                pixel: (v[3], v[4]),
            }),
            Ok(v) => bail!(
                "{}:{}: expected 5 columns X,Y,Z,u,v, found {}",
                path.display(),
                i + 1,
                v.len()
            ),
            Err(_) if out.is_empty() && i == 0 => continue, // header
            Err(e) => bail!("{}:{}: not a number ({e}): {line}", path.display(), i + 1),
        }
    }
    Ok(out)
}

fn rows3(m: &nalgebra::Matrix3<f64>) -> Vec<Vec<f64>> {
    (0..3)
        .map(|i| (0..3).map(|j| m[(i, j)]).collect())
        .collect()
}

pub fn run(a: CalibrateArgs) -> Result<()> {
    if let Some(CalibrateCmd::Render(r)) = a.cmd {
        return sim_target::run(r);
    }
    if a.images.is_some() {
        return run_images(&a);
    }
    let Some(points) = &a.points else {
        bail!("expected --points CSV, or --images DIR --target T --out RIG.toml");
    };
    let name = a.name.clone().unwrap_or_else(|| "camera".into());
    let pts = read_correspondences(points)?;
    let (p, rms) =
        calibrate_dlt(&pts).with_context(|| format!("calibrating from {}", points.display()))?;
    let cam = Camera {
        name: name.clone(),
        width: a.size[0],
        height: a.size[1],
        p,
    };
    let d = cam.decompose()?;
    if a.json {
        let pj: Vec<Vec<f64>> = (0..3)
            .map(|i| (0..4).map(|j| p[(i, j)]).collect())
            .collect();
        let out = json!({
            "P": pj,
            "K": rows3(&d.k),
            "R": rows3(&d.r),
            "t": [d.t.x, d.t.y, d.t.z],
            "centre": [d.centre.x, d.centre.y, d.centre.z],
            "rms_px": rms,
            "points": pts.len(),
        });
        println!("{}", serde_json::to_string(&out)?);
    } else {
        println!("DLT from {} correspondences (p34 = 1)", pts.len());
        println!("P =");
        for i in 0..3 {
            println!(
                "  [{:>14.6} {:>14.6} {:>14.6} {:>14.6}]",
                p[(i, 0)],
                p[(i, 1)],
                p[(i, 2)],
                p[(i, 3)]
            );
        }
        println!("K =");
        for i in 0..3 {
            println!(
                "  [{:>12.4} {:>12.4} {:>12.4}]",
                d.k[(i, 0)],
                d.k[(i, 1)],
                d.k[(i, 2)]
            );
        }
        println!("R =");
        for i in 0..3 {
            println!(
                "  [{:>10.6} {:>10.6} {:>10.6}]",
                d.r[(i, 0)],
                d.r[(i, 1)],
                d.r[(i, 2)]
            );
        }
        println!("t = [{:.4} {:.4} {:.4}] mm", d.t.x, d.t.y, d.t.z);
        println!(
            "camera centre = [{:.3} {:.3} {:.3}] mm",
            d.centre.x, d.centre.y, d.centre.z
        );
        println!("RMS reprojection error = {rms:.4} px");
    }
    if let Some(path) = &a.rig {
        let mut rig = if path.exists() {
            RigFile::load(path)?
        } else {
            RigFile {
                name: path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or("rig".into()),
                description: Some("calibrated with handclay calibrate".into()),
                camera: Vec::new(),
            }
        };
        rig.camera.retain(|c| c.name != name);
        rig.camera.push(cam.to_entry());
        std::fs::write(path, rig.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
        if !a.json {
            println!("camera '{name}' written to {}", path.display());
        }
    }
    Ok(())
}

/// One camera of `--images`: its image, what was found in it, and the fit (or why not).
struct CameraResult {
    name: String,
    width: u32,
    height: u32,
    found: Vec<u32>,
    fit: Result<CameraFit, String>,
}

/// The camera images of DIR to calibrate: the named ones (each must exist) or every PNG.
fn image_files(dir: &Path, names: &[String]) -> Result<Vec<(String, PathBuf)>> {
    if !dir.is_dir() {
        bail!("--images {}: no such folder", dir.display());
    }
    if !names.is_empty() {
        let mut out = Vec::new();
        for n in names {
            let p = dir.join(format!("{n}.png"));
            if !p.is_file() {
                bail!(
                    "camera '{n}': no image {} (each camera of --cameras needs DIR/<name>.png)",
                    p.display()
                );
            }
            out.push((n.clone(), p));
        }
        return Ok(out);
    }
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.to_string(), p.clone())))
        .collect();
    out.sort();
    if out.is_empty() {
        bail!("--images {}: no PNG images in the folder", dir.display());
    }
    Ok(out)
}

/// The true P per camera from a truth.json's `projections`.
fn read_truth(path: &Path) -> Result<Vec<(String, Matrix3x4<f64>)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let map = v
        .get("projections")
        .and_then(|p| p.as_object())
        .ok_or_else(|| anyhow!("{}: no \"projections\" object", path.display()))?;
    let mut out = Vec::new();
    for (name, cam) in map {
        let rows = cam.get("p").and_then(|p| p.as_array());
        let num = |i: usize, j: usize| {
            rows.and_then(|r| r.get(i))
                .and_then(|r| r.as_array())
                .and_then(|r| r.get(j))
                .and_then(|x| x.as_f64())
        };
        let mut p = Matrix3x4::zeros();
        for i in 0..3 {
            for j in 0..4 {
                p[(i, j)] = num(i, j).ok_or_else(|| {
                    anyhow!(
                        "{}: projections.{name}.p is not a 3×4 matrix",
                        path.display()
                    )
                })?;
            }
        }
        out.push((name.clone(), p));
    }
    Ok(out)
}

/// RMS distance (px) between the target's corners projected by `got` and by `truth`.
fn truth_rms(got: &Matrix3x4<f64>, truth: &Matrix3x4<f64>, target: &Target) -> f64 {
    let project = |p: &Matrix3x4<f64>, x: &Vector3<f64>| {
        let h = p * x.push(1.0);
        (h.x / h.z, h.y / h.z)
    };
    let mut sq = 0.0;
    let mut n = 0;
    for (_, _, x) in target.corners() {
        let (a, b) = (project(got, &x), project(truth, &x));
        sq += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
        n += 1;
    }
    (sq / n.max(1) as f64).sqrt()
}

fn run_images(a: &CalibrateArgs) -> Result<()> {
    let (Some(dir), Some(target_arg), Some(out)) = (&a.images, &a.target, &a.out) else {
        bail!("--images needs --target and --out");
    };
    let file = TargetFile::load_or_named(target_arg)?;
    let target = Target::from_file(&file);
    let images = image_files(dir, &a.cameras)?;
    let truth = a.truth.as_deref().map(read_truth).transpose()?;
    let results: Vec<Result<CameraResult>> = images
        .par_iter()
        .map(|(name, path)| {
            let img = Rgb::read_png(path).with_context(|| format!("camera '{name}'"))?;
            let found = detect_markers(&img);
            let fit = fit_camera(&target, &found).map_err(|e| e.to_string());
            Ok(CameraResult {
                name: name.clone(),
                width: img.width,
                height: img.height,
                found: found.iter().map(|d| d.id).collect(),
                fit,
            })
        })
        .collect();
    let results = results.into_iter().collect::<Result<Vec<_>>>()?;
    let truth_of = |name: &str, p: &Matrix3x4<f64>| {
        truth.as_ref().and_then(|t| {
            t.iter()
                .find(|(n, _)| n == name)
                .map(|(_, tp)| truth_rms(p, tp, &target))
        })
    };
    if a.json {
        let cams: Vec<serde_json::Value> = results
            .iter()
            .map(|r| match &r.fit {
                Ok(f) => json!({
                    "name": r.name, "width": r.width, "height": r.height,
                    "markers_found": r.found, "markers": f.markers, "rejected": f.rejected,
                    "faces": f.faces, "corners": f.corners, "rms_px": f.rms_px,
                    "max_px": f.max_px, "truth_rms_px": truth_of(&r.name, &f.p),
                    "p": (0..3).map(|i| (0..4).map(|j| f.p[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                }),
                Err(e) => json!({"name": r.name, "markers_found": r.found, "error": e}),
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string(&json!({"target": file.name, "cameras": cams}))?
        );
    } else {
        println!(
            "target {} ({} markers), {} camera images in {}",
            file.name,
            target.markers.len(),
            results.len(),
            dir.display()
        );
        println!(
            "{:<12} {:>9} {:>7} {:>7} {:>8} {:>8} {:>9}  faces",
            "camera", "size", "markers", "corners", "rms px", "max px", "truth px"
        );
        for r in &results {
            let size = format!("{}x{}", r.width, r.height);
            match &r.fit {
                Ok(f) => println!(
                    "{:<12} {:>9} {:>7} {:>7} {:>8.3} {:>8.3} {:>9}  {}{}",
                    r.name,
                    size,
                    f.markers.len(),
                    f.corners,
                    f.rms_px,
                    f.max_px,
                    truth_of(&r.name, &f.p).map_or("-".into(), |t| format!("{t:.3}")),
                    f.faces.join(" "),
                    if f.rejected.is_empty() {
                        String::new()
                    } else {
                        format!("  (outliers dropped: {:?})", f.rejected)
                    }
                ),
                Err(e) => println!(
                    "{:<12} {:>9} {:>7}  FAILED: {e}",
                    r.name,
                    size,
                    r.found.len()
                ),
            }
        }
    }
    let failed: Vec<String> = results
        .iter()
        .filter_map(|r| {
            r.fit
                .as_ref()
                .err()
                .map(|e| format!("camera '{}': {e}", r.name))
        })
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} cameras could not be calibrated, no rig written:\n  {}",
            failed.len(),
            results.len(),
            failed.join("\n  ")
        );
    }
    let rig = RigFile {
        name: a.name.clone().unwrap_or_else(|| {
            out.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or("rig".into())
        }),
        description: Some(format!(
            "calibrated by handclay calibrate from {} with target {}",
            dir.display(),
            file.name
        )),
        camera: results
            .iter()
            .filter_map(|r| {
                let f = r.fit.as_ref().ok()?;
                Some(
                    Camera {
                        name: r.name.clone(),
                        width: r.width,
                        height: r.height,
                        p: f.p,
                    }
                    .to_entry(),
                )
            })
            .collect(),
    };
    let text = format!(
        "# Written by `handclay calibrate --images` (target {}); P per camera, depth-scaled.\n{}",
        file.name,
        rig.to_toml()
    );
    // Never write a rig that its own loader refuses.
    RigFile::parse(&text, &out.display().to_string())
        .context("the calibrated rig does not validate")?;
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    if !a.json {
        println!(
            "rig '{}' ({} cameras) written to {}",
            rig.name,
            rig.camera.len(),
            out.display()
        );
    }
    Ok(())
}
