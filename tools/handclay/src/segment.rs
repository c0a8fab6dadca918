//! `handclay segment`: silhouettes from colour camera images, by a background model of empty
//! frames or a chroma key (processes/capture's `segment`).

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_capture::segment::{
    clean, iou, BackgroundModel, BackgroundThresholds, ChromaKey, Cleanup,
};
use handclay_geometry::image::{Mask, Rgb};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
#[command(after_help = "\
Folders: --images holds <camera>.png per camera (any PNG colour type; read as 8-bit RGB); \
--background holds, per camera, <camera>.png and optionally more empty frames <camera>-<k>.png \
(k = 1, 2, …), all of the camera image's size. Every camera of --images needs a background \
(unless --chroma-key); --truth, when given, needs <camera>.png per camera too. Files not ending \
in .png are ignored.

Background model (Horprasert et al. 1999): per pixel the mean colour E and σ per channel of the \
empty frames (σ at least the frames' average spread; with one frame, --noise). A pixel I is \
foreground when its chromaticity distortion ‖(I − αE)/σ‖ exceeds --max-chroma, or its \
brightness ratio α is below --min-brightness (darker than a shadow), or it is brighter than E \
by more than 6 σ; a shadow (α < 1, same chromaticity) is background. \
Chroma key: background where the chromaticity (r,g,b)/(r+g+b) is within --key-tolerance of the \
key's, or the pixel is darker than grey level 20. \
Clean-up: opening then closing with a (2r+1)² square, components (8-connected) smaller than \
--min-area pixels or 5 % of the largest removed, holes up to 16 pixels filled. The forearm is \
not cut at the wrist.

Output: <camera>.png in --out, 0 outside and 255 inside (what `handclay carve` reads); per \
camera the pixel count and, with --truth, the IoU against the true silhouette.")]
pub struct SegmentArgs {
    /// Folder of empty frames: <camera>.png and <camera>-<k>.png.
    #[arg(long, required_unless_present = "chroma_key")]
    pub background: Option<PathBuf>,
    /// Folder of camera images: <camera>.png per camera.
    #[arg(long)]
    pub images: PathBuf,
    /// Output folder for the silhouettes.
    #[arg(long)]
    pub out: PathBuf,
    /// True silhouettes (<camera>.png): report the IoU per camera.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[command(flatten)]
    pub flags: SegmentFlags,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// How camera images become silhouettes: the flags `segment` and `fit --images` share (same
/// names, same defaults).
#[derive(Args, Clone, Debug)]
pub struct SegmentFlags {
    /// Key the backdrop's colour (R,G,B, e.g. 40,75,190 for `sim --backdrop blue`) instead of a
    /// background model.
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    pub chroma_key: Option<[u8; 3]>,
    /// Chroma key: chromaticity distance still counted as the key.
    #[arg(long, default_value_t = 0.1)]
    pub key_tolerance: f64,
    /// Background model: chromaticity distortion (σ) above which a pixel is foreground.
    #[arg(long, default_value_t = 5.0)]
    pub max_chroma: f64,
    /// Background model: brightness ratio below which a pixel is too dark for a shadow.
    #[arg(long, default_value_t = 0.4)]
    pub min_brightness: f64,
    /// Background model: sensor σ (grey levels) assumed when there is one empty frame.
    #[arg(long, default_value_t = 3.0)]
    pub noise: f64,
    /// Opening radius in pixels (0: none).
    #[arg(long, default_value_t = 1)]
    pub open: u32,
    /// Closing radius in pixels (0: none).
    #[arg(long, default_value_t = 1)]
    pub close: u32,
    /// Components smaller than this (pixels) are removed.
    #[arg(long, default_value_t = 50)]
    pub min_area: usize,
}

/// One camera's foreground test: the chroma key, or the background model of its empty frames.
pub enum Classifier {
    Key(ChromaKey),
    Model(BackgroundModel, BackgroundThresholds),
}

impl SegmentFlags {
    /// "chroma-key" or "background-model".
    pub fn method(&self) -> &'static str {
        if self.chroma_key.is_some() {
            "chroma-key"
        } else {
            "background-model"
        }
    }

    pub fn cleanup(&self) -> Cleanup {
        Cleanup {
            open: self.open,
            close: self.close,
            min_area: self.min_area,
            ..Cleanup::default()
        }
    }

    /// Camera `cam`'s classifier: the key, or the model of its empty frames in `background`
    /// (read here once, so a sequence reuses it).
    pub fn classifier(&self, background: Option<&Path>, cam: &str) -> Result<Classifier> {
        Ok(match (self.chroma_key, background) {
            (Some(key), _) => Classifier::Key(ChromaKey {
                tolerance: self.key_tolerance,
                ..ChromaKey::new(key)
            }),
            (None, Some(dir)) => {
                let frames = background_files(dir, cam)?
                    .iter()
                    .map(|p| Rgb::read_png(p))
                    .collect::<Result<Vec<_>, _>>()?;
                let model =
                    BackgroundModel::from_frames(&frames, self.noise).with_context(|| {
                        format!("camera '{cam}': the empty frames in {}", dir.display())
                    })?;
                let thresholds = BackgroundThresholds {
                    max_chroma: self.max_chroma,
                    min_brightness: self.min_brightness,
                    ..BackgroundThresholds::default()
                };
                Classifier::Model(model, thresholds)
            }
            (None, None) => bail!("--background or --chroma-key is needed"),
        })
    }
}

impl Classifier {
    /// Camera `cam`'s silhouette from its image: foreground, then the clean-up.
    pub fn silhouette(&self, img: &Rgb, cleanup: &Cleanup, cam: &str) -> Result<Mask> {
        let raw = match self {
            Classifier::Key(key) => key
                .foreground(img)
                .with_context(|| format!("camera '{cam}'"))?,
            Classifier::Model(model, thresholds) => model
                .foreground(img, thresholds)
                .with_context(|| format!("camera '{cam}': its image against its empty frames"))?,
        };
        clean(&raw, cleanup).with_context(|| format!("camera '{cam}'"))
    }
}

fn parse_rgb(s: &str) -> Result<[u8; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || format!("'{s}': expected R,G,B with each 0..=255, e.g. 40,75,190");
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0u8; 3];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.parse().map_err(|_| bad())?;
    }
    Ok(out)
}

/// The cameras: the `<name>.png` files of `dir`, sorted.
fn cameras(dir: &Path) -> Result<Vec<String>> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("reading the folder {}", dir.display()))?;
    let mut names = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("reading the folder {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(stem) = name.strip_suffix(".png") {
            if !stem.is_empty() && e.path().is_file() {
                names.push(stem.to_string());
            }
        }
    }
    names.sort();
    if names.is_empty() {
        bail!(
            "{}: no camera images (<camera>.png) in this folder",
            dir.display()
        );
    }
    Ok(names)
}

/// `<camera>.png` and every `<camera>-<k>.png` (k a number) of the background folder.
fn background_files(dir: &Path, camera: &str) -> Result<Vec<PathBuf>> {
    let first = dir.join(format!("{camera}.png"));
    if !first.is_file() {
        bail!(
            "camera '{camera}': no empty frame {} (the background folder needs <camera>.png per camera)",
            first.display()
        );
    }
    let mut more: Vec<(u64, PathBuf)> = Vec::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("reading the folder {}", dir.display()))?;
    let prefix = format!("{camera}-");
    for e in entries {
        let e = e.with_context(|| format!("reading the folder {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let k = name
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".png"))
            .and_then(|k| k.parse::<u64>().ok());
        if let Some(k) = k {
            more.push((k, e.path()));
        }
    }
    more.sort();
    Ok(std::iter::once(first)
        .chain(more.into_iter().map(|(_, p)| p))
        .collect())
}

pub fn run(a: SegmentArgs) -> Result<()> {
    let names = cameras(&a.images)?;
    if let (None, Some(dir)) = (a.flags.chroma_key, &a.background) {
        if !dir.is_dir() {
            bail!("--background {}: no such folder", dir.display());
        }
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let cleanup = a.flags.cleanup();
    let mut rows = Vec::new();
    for cam in &names {
        let t0 = Instant::now();
        let img = Rgb::read_png(&a.images.join(format!("{cam}.png")))?;
        let mask = a
            .flags
            .classifier(a.background.as_deref(), cam)?
            .silhouette(&img, &cleanup, cam)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        mask.write_png(&a.out.join(format!("{cam}.png")))?;
        let score = match &a.truth {
            Some(dir) => {
                let truth =
                    Mask::read_png_sized(&dir.join(format!("{cam}.png")), mask.width, mask.height)?;
                Some(iou(&mask, &truth).with_context(|| format!("camera '{cam}'"))?)
            }
            None => None,
        };
        rows.push((cam.clone(), mask.count(), score, ms));
    }
    let ious: Vec<f64> = rows.iter().filter_map(|r| r.2).collect();
    let min_iou = ious.iter().cloned().fold(f64::INFINITY, f64::min);
    let mean_iou = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
    if a.json {
        let cams: Vec<_> = rows
            .iter()
            .map(|(c, n, s, ms)| json!({"camera": c, "pixels": n, "iou": s, "ms": ms}))
            .collect();
        let mut out = json!({
            "method": a.flags.method(),
            "cameras": cams,
            "out": a.out.display().to_string(),
        });
        if !ious.is_empty() {
            out["min_iou"] = json!(min_iou);
            out["mean_iou"] = json!(mean_iou);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for (c, n, s, ms) in &rows {
            match s {
                Some(s) => println!("{c:12} {n:7} px  IoU {s:.4}  {ms:.1} ms"),
                None => println!("{c:12} {n:7} px  {ms:.1} ms"),
            }
        }
        if !ious.is_empty() {
            println!("IoU min {min_iou:.4}, mean {mean_iou:.4}");
        }
        println!("{} silhouettes in {}", rows.len(), a.out.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_flags_are_consistent() {
        // clap checks its definitions only in debug builds, at parse time: check them here.
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            segment: super::SegmentArgs,
        }
        <Cli as clap::CommandFactory>::command().debug_assert();
    }
}
