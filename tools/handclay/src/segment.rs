//! `handclay segment`: silhouettes from colour camera images, by a background model of empty
//! frames or a chroma key (processes/capture's `segment`).

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_capture::camera::source::{ModelKind, SegmentMethod, SegmentSettings, ViewSegmenter};
use handclay_capture::segment::adaptive::{AdaptiveSettings, ViewReport};
use handclay_capture::segment::{iou, BackgroundThresholds, Cleanup};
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

Background model (--model adaptive, the default; processes/capture/src/segment/adaptive.rs): per \
pixel the mean colour E and σ of the empty frames (σ at least the frames' average spread; with \
one frame, --noise). Per frame: the exposure / white balance g per channel (robust ratio of \
frame to background); pixels within noise of gE are background; brighter than gE, darker than \
a quarter of it, or off its colour line by more than --max-chroma σ are surely hand; the rest \
(the background's colour, darker: shadow or the hand's dark side) go to whichever colour line \
explains them — the background's or the hand's, learnt from the sure pixels — or, when both do, \
to texture (a shadow keeps the background's 5×5 texture) or, on a plain background, to the \
hand, counted `ambiguous`. Edges are placed where a pixel is half hand. `blind`: background \
pixels next to the hand of the hand's own colour (a hand there is invisible); confidence = \
1 − (ambiguous + blind) / pixels. --model classic: the per-pixel test alone (Horprasert et al. \
1999): foreground when the chromaticity distortion ‖(I − αE)/σ‖ exceeds --max-chroma, or the \
brightness ratio α is below --min-brightness, or it is brighter than E by more than 6 σ. \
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
    /// Segment each image this many times and report the median time (the first run pays
    /// for fresh memory; a rig's steady state is the median). The model learns on each run, as
    /// it would from still frames.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,
}

/// How camera images become silhouettes: the flags `segment` and `fit --images` share (same
/// names, same defaults).
#[derive(Args, Clone, Debug)]
pub struct SegmentFlags {
    /// Key the backdrop's colour (R,G,B, e.g. 40,75,190 for `sim --backdrop blue`) instead of a
    /// background model.
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    pub chroma_key: Option<[u8; 3]>,
    /// Background model: `adaptive` (holds under real light) or `classic` (the per-pixel
    /// test alone, as before).
    #[arg(long, value_enum, default_value_t = ModelArg::Adaptive)]
    pub model: ModelArg,
    /// Chroma key: chromaticity distance still counted as the key.
    #[arg(long, default_value_t = 0.1)]
    pub key_tolerance: f64,
    /// Background model: chromaticity distortion (σ) above which a pixel is foreground.
    #[arg(long, default_value_t = 5.0)]
    pub max_chroma: f64,
    /// Classic model: brightness ratio below which a pixel is too dark for a shadow.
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

/// The flags at their defaults (as `handclay segment` with none given).
pub fn default_flags() -> SegmentFlags {
    #[derive(clap::Parser)]
    struct Only {
        #[command(flatten)]
        flags: SegmentFlags,
    }
    <Only as clap::Parser>::parse_from(["segment"]).flags
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    Adaptive,
    Classic,
}

impl SegmentFlags {
    /// "chroma-key", "adaptive" or "classic".
    pub fn method(&self) -> &'static str {
        match (self.chroma_key, self.model) {
            (Some(_), _) => "chroma-key",
            (None, ModelArg::Adaptive) => "adaptive",
            (None, ModelArg::Classic) => "classic",
        }
    }

    /// The capture stage's settings for these flags (one segmentation for the rig and the
    /// offline tools).
    pub fn settings(&self, background: Option<&Path>) -> Result<SegmentSettings> {
        let method = match (self.chroma_key, background) {
            (Some(key), _) => SegmentMethod::ChromaKey {
                key,
                tolerance: self.key_tolerance,
            },
            (None, Some(dir)) => SegmentMethod::Background(dir.to_path_buf()),
            (None, None) => bail!("--background or --chroma-key is needed"),
        };
        Ok(SegmentSettings {
            model: match self.model {
                ModelArg::Adaptive => ModelKind::Adaptive,
                ModelArg::Classic => ModelKind::Classic,
            },
            thresholds: BackgroundThresholds {
                max_chroma: self.max_chroma,
                min_brightness: self.min_brightness,
                ..BackgroundThresholds::default()
            },
            adaptive: AdaptiveSettings {
                max_chroma: self.max_chroma,
                ..AdaptiveSettings::default()
            },
            noise: self.noise,
            cleanup: Cleanup {
                open: self.open,
                close: self.close,
                min_area: self.min_area,
                ..Cleanup::default()
            },
            ..SegmentSettings::new(method)
        })
    }
}

/// One camera's segmentation with the settings it runs under.
pub struct Classifier {
    settings: SegmentSettings,
    view: ViewSegmenter,
}

impl Classifier {
    /// Camera `cam`'s segmenter (its empty frames read here once, so a sequence reuses the
    /// model and it learns from frame to frame as in the rig).
    pub fn new(flags: &SegmentFlags, background: Option<&Path>, cam: &str) -> Result<Self> {
        let settings = flags.settings(background)?;
        let view = ViewSegmenter::new(&settings, cam, None)
            .with_context(|| format!("camera '{cam}': its empty frames"))?;
        Ok(Classifier { settings, view })
    }

    /// Camera `cam`'s background model of the empty `frames` in memory.
    pub fn from_frames(flags: &SegmentFlags, frames: &[Rgb], cam: &str) -> Result<Self> {
        let settings = flags.settings(Some(Path::new("")))?;
        let view = ViewSegmenter::from_frames(&settings, cam, frames)?;
        Ok(Classifier { settings, view })
    }

    /// The camera's silhouette in `img`, and the view's report.
    pub fn silhouette(&mut self, img: &Rgb) -> Result<(Mask, ViewReport)> {
        Ok(self.view.mask(&self.settings, img)?)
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

pub fn run(a: SegmentArgs) -> Result<()> {
    let names = cameras(&a.images)?;
    if let (None, Some(dir)) = (a.flags.chroma_key, &a.background) {
        if !dir.is_dir() {
            bail!("--background {}: no such folder", dir.display());
        }
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut rows = Vec::new();
    for cam in &names {
        let img = Rgb::read_png(&a.images.join(format!("{cam}.png")))?;
        let mut classifier = Classifier::new(&a.flags, a.background.as_deref(), cam)?;
        // The segmentation alone: the empty frames are read and modelled once per camera.
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..a.repeat {
            let t0 = Instant::now();
            last = Some(classifier.silhouette(&img)?);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let (mask, report) = last.expect("repeat ≥ 1");
        times.sort_by(f64::total_cmp);
        let ms = times[times.len() / 2];
        mask.write_png(&a.out.join(format!("{cam}.png")))?;
        let score = match &a.truth {
            Some(dir) => {
                let truth =
                    Mask::read_png_sized(&dir.join(format!("{cam}.png")), mask.width, mask.height)?;
                Some(iou(&mask, &truth).with_context(|| format!("camera '{cam}'"))?)
            }
            None => None,
        };
        rows.push((cam.clone(), report, score, ms));
    }
    let ious: Vec<f64> = rows.iter().filter_map(|r| r.2).collect();
    let min_iou = ious.iter().cloned().fold(f64::INFINITY, f64::min);
    let mean_iou = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
    if a.json {
        let cams: Vec<_> = rows
            .iter()
            .map(|(c, r, s, ms)| {
                json!({"camera": c, "pixels": r.foreground, "iou": s, "ms": ms,
                    "confidence": r.confidence, "ambiguous": r.ambiguous, "blind": r.blind,
                    "gain": r.gain, "examined": r.examined})
            })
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
        for (c, r, s, ms) in &rows {
            let iou = s.map(|s| format!("  IoU {s:.4}")).unwrap_or_default();
            println!(
                "{c:12} {:7} px{iou}  confidence {:.3} (ambiguous {}, blind {})  gain {:.3},{:.3},{:.3}  {ms:.1} ms",
                r.foreground, r.confidence, r.ambiguous, r.blind, r.gain[0], r.gain[1], r.gain[2]
            );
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
