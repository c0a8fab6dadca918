//! The rig config's `[capture.v4l]` and `[capture.segment]` tables (read by processes/rig-node's
//! config, which names the file): their keys, defaults, checks — each error naming its key —
//! and the sources they build.

use super::images::ImageFolderSource;
use super::rig::{CameraRig, OnUnplug, RigCamera, RigSettings};
use super::source::{
    background_files, ModelKind, SegmentMethod, SegmentSettings, SegmentedSource, Segmenter,
};
use super::v4l_device::{probe, V4lCamera, V4lSettings};
use super::PixelFormat;
use crate::segment::adaptive::AdaptiveSettings;
use crate::segment::{BackgroundThresholds, Cleanup};
use crate::FrameSource;
use handclay_geometry::camera::Camera;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `format` of `[capture.v4l]`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FormatSetting {
    /// The first the device offers of YUYV, MJPEG, RGB24, GREY.
    Auto,
    Yuyv,
    Mjpeg,
    Grey,
    Rgb24,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum UnplugSetting {
    Stop,
    Continue,
}

/// `[capture.v4l]`: the cameras of `source = "v4l"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct V4lSection {
    /// One device per camera, in the rig file's camera order.
    pub devices: Vec<PathBuf>,
    pub format: FormatSetting,
    /// Frames per second asked of the driver (none: the driver's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// Fixed exposure (µs); none: the driver's automatic exposure.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exposure_us: Option<u32>,
    /// Frames of one set lie within this of each other (ms); none: half a frame period (of
    /// `fps`, or 30 fps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance_ms: Option<f64>,
    /// The longest a read waits for a frame (then the set is skipped and a timeout counted).
    pub timeout_ms: u64,
    pub on_unplug: UnplugSetting,
    /// Driver buffers per camera.
    pub buffers: u32,
}

impl Default for V4lSection {
    fn default() -> Self {
        V4lSection {
            devices: Vec::new(),
            format: FormatSetting::Auto,
            fps: None,
            exposure_us: None,
            tolerance_ms: None,
            timeout_ms: 1000,
            on_unplug: UnplugSetting::Stop,
            buffers: 4,
        }
    }
}

/// `[capture.segment]`: how `source = "v4l"` and `"images"` cut silhouettes out of colour
/// images. Defaults as `handclay segment`'s.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentSection {
    /// Empty frames per camera: `<camera>.png`, `<camera>-<k>.png` or `<camera>/*.png`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub background: Option<PathBuf>,
    /// The backdrop's colour, instead of a background model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chroma_key: Option<[u8; 3]>,
    pub key_tolerance: f64,
    /// `"adaptive"` (holds under real light; the default) or `"classic"` (the per-pixel test
    /// alone, as before).
    pub model: ModelSetting,
    pub max_chroma: f64,
    /// Classic model: brightness ratio below which a pixel is not a shadow.
    pub min_brightness: f64,
    /// Adaptive model: see crate::segment::adaptive::AdaptiveSettings.
    pub unchanged: f64,
    pub chroma_tolerance: f64,
    pub min_shadow: f64,
    pub margin: f64,
    pub shadow_ncc: f64,
    /// Blend rate per frame of unchanged pixels into the background (0: fixed).
    pub adapt_rate: f64,
    pub refine_edges: bool,
    /// Frame sets a re-learnt background is made of (`handclay relearn-background`, or at the
    /// start with `relearn_at_start`).
    pub relearn_frames: usize,
    /// Learn the background from the first frame sets of the run (the hand out of view)
    /// instead of keeping the folder's (`handclay rig --relearn-background`).
    pub relearn_at_start: bool,
    pub max_brighter: f64,
    pub noise: f64,
    pub open: u32,
    pub close: u32,
    pub min_area: usize,
    pub min_fraction: f64,
    pub max_hole: usize,
}

impl Default for SegmentSection {
    fn default() -> Self {
        let (t, c) = (BackgroundThresholds::default(), Cleanup::default());
        let a = AdaptiveSettings::default();
        SegmentSection {
            background: None,
            chroma_key: None,
            key_tolerance: 0.1,
            model: ModelSetting::Adaptive,
            max_chroma: t.max_chroma,
            min_brightness: t.min_brightness,
            unchanged: a.unchanged,
            chroma_tolerance: a.chroma_tolerance,
            min_shadow: a.min_shadow,
            margin: a.margin,
            shadow_ncc: a.shadow_ncc,
            adapt_rate: a.adapt_rate,
            refine_edges: a.refine_edges,
            relearn_frames: 5,
            relearn_at_start: false,
            max_brighter: t.max_brighter,
            noise: 3.0,
            open: c.open,
            close: c.close,
            min_area: c.min_area,
            min_fraction: c.min_fraction,
            max_hole: c.max_hole,
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ModelSetting {
    Adaptive,
    Classic,
}

/// A config error: the key (below `capture.`) and what is wrong.
#[derive(Debug, PartialEq)]
pub struct KeyError {
    pub key: String,
    pub msg: String,
}

fn bad<T>(key: &str, msg: String) -> Result<T, KeyError> {
    Err(KeyError {
        key: key.to_string(),
        msg,
    })
}

impl SegmentSection {
    /// `source` names the source in messages ("v4l", "images").
    pub fn validate(&self, source: &str, cams: &[Camera]) -> Result<(), KeyError> {
        match (&self.background, self.chroma_key) {
            (None, None) => {
                return bad(
                    "capture.segment",
                    format!("missing: source = \"{source}\" needs background = \"DIR\" (empty frames per camera) or chroma_key = [r, g, b]"),
                )
            }
            (Some(_), Some(_)) => {
                return bad(
                    "capture.segment",
                    "background and chroma_key both given: choose one".into(),
                )
            }
            (Some(dir), None) => {
                if !dir.is_dir() {
                    return bad(
                        "capture.segment.background",
                        format!("{}: no such folder", dir.display()),
                    );
                }
                for c in cams {
                    background_files(dir, &c.name)
                        .map_err(|e| KeyError {
                            key: "capture.segment.background".into(),
                            msg: e.to_string(),
                        })?;
                }
            }
            (None, Some(key)) => {
                if key == [0, 0, 0] {
                    return bad(
                        "capture.segment.chroma_key",
                        "[0, 0, 0]: black has no chromaticity: choose a coloured key".into(),
                    );
                }
            }
        }
        for (key, v) in [
            ("capture.segment.key_tolerance", self.key_tolerance),
            ("capture.segment.max_chroma", self.max_chroma),
            ("capture.segment.max_brighter", self.max_brighter),
            ("capture.segment.noise", self.noise),
            ("capture.segment.unchanged", self.unchanged),
            ("capture.segment.margin", self.margin),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, format!("{v}: expected a positive number"));
            }
        }
        for (key, v) in [
            ("capture.segment.min_brightness", self.min_brightness),
            ("capture.segment.min_fraction", self.min_fraction),
            ("capture.segment.chroma_tolerance", self.chroma_tolerance),
            ("capture.segment.min_shadow", self.min_shadow),
            ("capture.segment.shadow_ncc", self.shadow_ncc),
            ("capture.segment.adapt_rate", self.adapt_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("{v}: expected 0..=1"));
            }
        }
        if !(1..=100).contains(&self.relearn_frames) {
            return bad(
                "capture.segment.relearn_frames",
                format!("{}: expected 1..=100 frame sets", self.relearn_frames),
            );
        }
        for (key, r) in [
            ("capture.segment.open", self.open),
            ("capture.segment.close", self.close),
        ] {
            if r > 32 {
                return bad(key, format!("{r}: expected a radius of at most 32 pixels"));
            }
        }
        Ok(())
    }

    pub fn settings(&self) -> SegmentSettings {
        SegmentSettings {
            method: match (&self.background, self.chroma_key) {
                (_, Some(key)) => SegmentMethod::ChromaKey {
                    key,
                    tolerance: self.key_tolerance,
                },
                (Some(dir), None) => SegmentMethod::Background(dir.clone()),
                // validate() refuses this; an empty folder name fails when it is read.
                (None, None) => SegmentMethod::Background(PathBuf::new()),
            },
            model: match self.model {
                ModelSetting::Adaptive => ModelKind::Adaptive,
                ModelSetting::Classic => ModelKind::Classic,
            },
            thresholds: BackgroundThresholds {
                max_chroma: self.max_chroma,
                min_brightness: self.min_brightness,
                max_brighter: self.max_brighter,
            },
            adaptive: AdaptiveSettings {
                unchanged: self.unchanged,
                max_chroma: self.max_chroma,
                chroma_tolerance: self.chroma_tolerance,
                min_shadow: self.min_shadow,
                margin: self.margin,
                shadow_ncc: self.shadow_ncc,
                adapt_rate: self.adapt_rate,
                refine_edges: self.refine_edges,
            },
            noise: self.noise,
            cleanup: Cleanup {
                open: self.open,
                close: self.close,
                min_area: self.min_area,
                min_fraction: self.min_fraction,
                max_hole: self.max_hole,
            },
        }
    }
}

impl V4lSection {
    /// Checks the keys, then that there is one device per camera and that each is a streaming
    /// V4L2 camera (errors name the camera and the device). `hang_ms`: the supervisor's
    /// deadline for a silent stage, which a read must stay well under.
    pub fn validate(&self, cams: &[Camera], hang_ms: u64) -> Result<(), KeyError> {
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
                return bad("capture.v4l.fps", format!("{fps}: expected 0 < fps ≤ 1000"));
            }
        }
        if let Some(t) = self.tolerance_ms {
            if !(t.is_finite() && t > 0.0 && t <= 1000.0) {
                return bad(
                    "capture.v4l.tolerance_ms",
                    format!("{t}: expected a positive number of ms, at most 1000"),
                );
            }
        }
        if self.exposure_us == Some(0) {
            return bad(
                "capture.v4l.exposure_us",
                "0: expected a positive time (µs)".into(),
            );
        }
        if self.timeout_ms == 0 || self.timeout_ms > hang_ms / 2 {
            return bad(
                "capture.v4l.timeout_ms",
                format!(
                    "{}: expected 1..={} (half of supervisor.hang_ms, so that a stalled camera is reported, not taken for a hung stage)",
                    self.timeout_ms,
                    hang_ms / 2
                ),
            );
        }
        if !(2..=32).contains(&self.buffers) {
            return bad(
                "capture.v4l.buffers",
                format!("{}: expected 2..=32", self.buffers),
            );
        }
        let names: Vec<&str> = cams.iter().map(|c| c.name.as_str()).collect();
        if self.devices.len() != cams.len() {
            return bad(
                "capture.v4l.devices",
                format!(
                    "{} devices for {} cameras ({}): one device per camera, in the rig's camera order",
                    self.devices.len(),
                    cams.len(),
                    names.join(", ")
                ),
            );
        }
        for (i, (c, d)) in cams.iter().zip(&self.devices).enumerate() {
            if let Some(j) = self.devices[..i].iter().position(|e| e == d) {
                return bad(
                    "capture.v4l.devices",
                    format!(
                        "camera '{}': {} is camera '{}''s device too",
                        c.name,
                        d.display(),
                        names[j]
                    ),
                );
            }
            probe(d).map_err(|e| KeyError {
                key: "capture.v4l.devices".into(),
                msg: format!("camera '{}': {}: {e}", c.name, d.display()),
            })?;
        }
        Ok(())
    }

    fn tolerance_ns(&self) -> u64 {
        let ms = self
            .tolerance_ms
            .unwrap_or(500.0 / self.fps.unwrap_or(30.0));
        (ms * 1e6) as u64
    }

    /// Opens every camera (warnings: what the drivers would not do, each naming its device).
    pub fn open(
        &self,
        cams: &[Camera],
    ) -> Result<(CameraRig<V4lCamera>, Vec<String>), crate::CaptureError> {
        let (w, h) = (cams[0].width, cams[0].height);
        let s = V4lSettings {
            width: w,
            height: h,
            format: match self.format {
                FormatSetting::Auto => None,
                FormatSetting::Yuyv => Some(PixelFormat::Yuyv),
                FormatSetting::Mjpeg => Some(PixelFormat::Mjpeg),
                FormatSetting::Grey => Some(PixelFormat::Grey),
                FormatSetting::Rgb24 => Some(PixelFormat::Rgb24),
            },
            fps: self.fps,
            exposure_us: self.exposure_us,
            buffers: self.buffers,
        };
        let mut cameras = Vec::new();
        let mut warnings = Vec::new();
        for (c, d) in cams.iter().zip(&self.devices) {
            let device = d.display().to_string();
            let (dev, warn) = V4lCamera::open(d, &s).map_err(|err| {
                crate::CaptureError::Camera(super::rig::RigError::Device {
                    camera: c.name.clone(),
                    device: device.clone(),
                    err,
                })
            })?;
            warnings.extend(
                warn.into_iter()
                    .map(|w| format!("camera '{}': {w}", c.name)),
            );
            warnings.push(format!(
                "camera '{}': {device} streams {} {}x{}",
                c.name,
                dev.format.name(),
                dev.width,
                dev.height
            ));
            cameras.push(RigCamera {
                name: c.name.clone(),
                device,
                dev,
            });
        }
        let rig = CameraRig::new(
            cameras,
            RigSettings {
                width: w,
                height: h,
                tolerance_ns: self.tolerance_ns(),
                timeout: Duration::from_millis(self.timeout_ms),
                on_unplug: match self.on_unplug {
                    UnplugSetting::Stop => OnUnplug::Stop,
                    UnplugSetting::Continue => OnUnplug::Continue,
                },
            },
        );
        Ok((rig, warnings))
    }
}

/// `source = "v4l"`: the cameras, segmented. Also returns lines to log (formats, warnings).
pub fn v4l_source(
    v4l: &V4lSection,
    segment: &SegmentSection,
    cams: &[Camera],
) -> Result<(Box<dyn FrameSource>, Vec<String>), crate::CaptureError> {
    let segmenter = Segmenter::new(&segment.settings(), cams)?;
    let (rig, notes) = v4l.open(cams)?;
    Ok((Box::new(SegmentedSource::new(rig, segmenter, cams)), notes))
}

/// `source = "images"`: a folder of colour camera images, segmented.
pub fn images_source(
    folder: &Path,
    segment: &SegmentSection,
    cams: &[Camera],
) -> Result<Box<dyn FrameSource>, crate::CaptureError> {
    let segmenter = Segmenter::new(&segment.settings(), cams)?;
    let frames = ImageFolderSource::open(folder, cams)?;
    Ok(Box::new(SegmentedSource::new(frames, segmenter, cams)))
}
