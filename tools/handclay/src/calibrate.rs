//! `handclay calibrate`: DLT (p34 = 1, least squares) from a CSV of correspondences.

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_config::rig::RigFile;
use handclay_geometry::camera::{calibrate_dlt, Camera, Correspondence};
use nalgebra::Vector3;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CalibrateArgs {
    /// CSV with columns X,Y,Z,u,v (mm, pixels); a header line is allowed. At least 6
    /// non-coplanar points.
    #[arg(long)]
    pub points: PathBuf,
    /// Print one JSON object {"P", "K", "R", "t", "rms_px"} instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the camera into this rig file (created if missing; a camera of the same name is replaced).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Camera name in the rig file.
    #[arg(long, default_value = "camera")]
    pub name: String,
    /// Image size of the camera (pixels).
    #[arg(long, num_args = 2, value_names = ["W", "H"], default_values_t = [640, 480])]
    pub size: Vec<u32>,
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
    let pts = read_correspondences(&a.points)?;
    let (p, rms) =
        calibrate_dlt(&pts).with_context(|| format!("calibrating from {}", a.points.display()))?;
    let cam = Camera {
        name: a.name.clone(),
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
        rig.camera.retain(|c| c.name != a.name);
        rig.camera.push(cam.to_entry());
        std::fs::write(path, rig.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
        if !a.json {
            println!("camera '{}' written to {}", a.name, path.display());
        }
    }
    Ok(())
}
