//! Frame-set sources for the rig's capture process. No IPC, no clock, no threads — the capture
//! node (processes/rig-node) stamps, paces and publishes what a source renders or reads.
//!
//! - [`SimSource`]: the simulated rig rendering the scripted manipulative motion
//!   (config/sequences/manipulation.toml), looping, with the true pose of every frame.
//! - [`PngFolderSource`]: a folder with one sub-folder per camera, named after the rig's cameras
//!   (as `handclay sim` names its files), each holding the same number of PNG silhouettes,
//!   played in file-name order and looping. No ground truth.
//! - [`camera`]: colour images — live V4L2 cameras grouped into frame sets by driver timestamp,
//!   or folders of camera images — segmented into silhouettes ([`segment`]). Device reads are
//!   the one blocking call in this crate, each bounded by a timeout.

pub mod camera;
pub mod segment;

use handclay_geometry::camera::Camera;
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::{ImageError, Mask};
use handclay_geometry::sim::SimRig;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("{path}: {msg}")]
    Folder { path: String, msg: String },
    #[error("camera '{camera}': {err}")]
    Image { camera: String, err: ImageError },
    #[error("the scripted motion has no frames")]
    EmptyMotion,
    #[error("{0}")]
    Camera(camera::rig::RigError),
    #[error("camera '{camera}': {err}")]
    Segment {
        camera: String,
        err: segment::SegmentError,
    },
    /// Live cameras: no complete frame set this time (frames missing; counted).
    #[error("no complete frame set from the cameras this time")]
    NoSet,
}

impl CaptureError {
    /// The next frame may well succeed: a camera stalled past its timeout, or a set was
    /// incomplete. The capture stage skips the tick instead of failing.
    pub fn is_transient(&self) -> bool {
        match self {
            CaptureError::NoSet => true,
            CaptureError::Camera(e) => e.is_timeout(),
            _ => false,
        }
    }
}

/// Cumulative segmentation cost of a colour source, and the last set's lowest view confidence.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SegmentTotals {
    pub ns: u64,
    pub views: u64,
    pub min_confidence: f64,
}

/// What a source produced for one frame set (the images are in the caller's masks).
#[derive(Clone, Copy, Debug)]
pub struct FrameInfo {
    /// Index within the source's sequence (it loops; the node numbers frames itself).
    pub index: usize,
    /// The true pose when the source knows it (simulation).
    pub truth: Option<HandPose>,
    /// Bit c set: camera c has no image in this set (gone, `on_unplug = "continue"`); its
    /// mask is all zero and means "unknown", not "nothing there". Only 32 cameras can be
    /// marked; the rig's config refuses more than a frame set holds (20).
    pub missing: u32,
}

impl FrameInfo {
    /// Frame `index` with every camera's image.
    pub fn complete(index: usize, truth: Option<HandPose>) -> Self {
        FrameInfo {
            index,
            truth,
            missing: 0,
        }
    }
}

/// `missing` with camera `c`'s bit set (a camera beyond bit 31 cannot be marked).
pub fn mark_missing(missing: u32, c: usize) -> u32 {
    u32::try_from(c)
        .ok()
        .and_then(|c| 1u32.checked_shl(c))
        .map_or(missing, |bit| missing | bit)
}

pub trait FrameSource {
    /// Fills `masks` (one per camera, resized as needed) with the next frame set.
    fn next_frame(&mut self, masks: &mut Vec<Mask>) -> Result<FrameInfo, CaptureError>;
    /// Frames before the sequence repeats.
    fn len(&self) -> usize;
    /// The next `next_frame` gives frame `index` (modulo the length): sources are played in
    /// time, so a capture faster than the recording repeats frames and a slower one skips.
    fn seek(&mut self, index: usize);
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Live cameras: `len` and `seek` mean nothing, frames come when they come.
    fn is_live(&self) -> bool {
        false
    }
    /// Live cameras: their names and what happened to their frames (drops, duplicates, …).
    fn camera_counts(&self) -> Option<(Vec<String>, camera::grouping::GroupCounts)> {
        None
    }
    /// Things to report once (a camera unplugged, its first bad frame).
    /// Colour sources: what segmenting them has cost and shown so far.
    fn segmentation(&self) -> Option<SegmentTotals> {
        None
    }
    /// Colour sources: learn the background again from the next `frames` frame sets (the
    /// hand out of view). Others ignore it.
    fn relearn_background(&mut self, _frames: usize) {}
    fn take_events(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// The simulated rig playing the scripted motion.
pub struct SimSource {
    model: HandModel,
    sim: SimRig,
    frames: Vec<HandPose>,
    next: usize,
    /// Losses: every `period` frames of motion time, the hand is out of sight for `length`.
    dropouts: Option<(usize, usize)>,
    /// A forearm attached at the wrist, bent by this angle (degrees): the arm a real camera
    /// sees, leaving the images.
    forearm: Option<handclay_geometry::forearm::Forearm>,
}

impl SimSource {
    /// `max_step_deg` / `max_step_mm`: the largest change of a joint angle / wrist position
    /// between consecutive frames (the motion's speed).
    pub fn new(
        model: HandModel,
        cameras: Vec<Camera>,
        max_step_deg: f64,
        max_step_mm: f64,
    ) -> Result<Self, CaptureError> {
        let frames: Vec<HandPose> = Motion::manipulation(&model)
            .frames(max_step_deg, max_step_mm)
            .into_iter()
            .map(|(p, _)| p)
            .collect();
        if frames.is_empty() {
            return Err(CaptureError::EmptyMotion);
        }
        // Subdivision level 2: the renderer's default, exact to well under a pixel.
        let sim = SimRig::new(&model, cameras, 2);
        Ok(SimSource {
            model,
            sim,
            frames,
            next: 0,
            dropouts: None,
            forearm: None,
        })
    }

    /// Every `period` frames of motion time the hand vanishes from every view for `length`
    /// frames (empty silhouettes, no truth) and comes back where the motion has gone on: the
    /// tracker loses it and must find it again. `period` 0 turns this off.
    pub fn with_dropouts(mut self, period: usize, length: usize) -> Self {
        self.dropouts = (period > 0 && length > 0).then_some((period, length.min(period)));
        self
    }

    /// Renders a forearm bent `bend_deg` at the wrist with the hand (None: the hand alone).
    pub fn with_forearm(mut self, bend_deg: Option<f64>) -> Self {
        self.forearm = bend_deg.map(|b| handclay_geometry::forearm::Forearm::adult(&self.model, b));
        self
    }

    pub fn model(&self) -> &HandModel {
        &self.model
    }
}

impl FrameSource for SimSource {
    fn next_frame(&mut self, masks: &mut Vec<Mask>) -> Result<FrameInfo, CaptureError> {
        // `next` counts frames of motion time without wrapping, so dropouts keep their
        // period across the motion's loops.
        let time = self.next;
        let index = time % self.frames.len();
        let pose = self.frames[index];
        self.next = time + 1;
        if let Some((period, length)) = self.dropouts {
            if time % period >= period - length {
                masks.resize_with(self.sim.cameras.len(), || Mask::new(0, 0));
                for (m, c) in masks.iter_mut().zip(&self.sim.cameras) {
                    *m = Mask::new(c.width, c.height);
                }
                return Ok(FrameInfo::complete(index, None));
            }
        }
        self.sim.render(&self.model, &pose, masks);
        if let Some(arm) = &self.forearm {
            arm.render_into(&self.model, &pose, &self.sim.cameras, masks);
        }
        Ok(FrameInfo::complete(index, Some(pose)))
    }

    fn len(&self) -> usize {
        self.frames.len()
    }

    fn seek(&mut self, index: usize) {
        self.next = index;
    }
}

/// A folder of PNG silhouettes, one sub-folder per camera.
pub struct PngFolderSource {
    /// Per camera, its files in order.
    files: Vec<Vec<PathBuf>>,
    /// Per camera, its name and image size.
    cameras: Vec<(String, u32, u32)>,
    next: usize,
}

impl PngFolderSource {
    /// Lists the folder; checks that there is one sub-folder per camera, named after it, that
    /// every camera has the same number of frames, and that every file is a PNG of its camera's
    /// size (from its header: an empty file, another format or a wrong size is refused here,
    /// before anything runs). The pixels are decoded frame by frame (`next_frame`).
    pub fn open(dir: &Path, cameras: &[Camera]) -> Result<Self, CaptureError> {
        let files = camera_files(dir, cameras)?;
        for (c, list) in cameras.iter().zip(&files) {
            for f in list {
                let image = |err| CaptureError::Image {
                    camera: c.name.clone(),
                    err,
                };
                let (w, h) = handclay_geometry::image::png_size(f).map_err(image)?;
                if (w, h) != (c.width, c.height) {
                    return Err(image(ImageError::Size {
                        path: f.display().to_string(),
                        got_w: w,
                        got_h: h,
                        want_w: c.width,
                        want_h: c.height,
                    }));
                }
            }
        }
        Ok(PngFolderSource {
            files,
            cameras: cameras
                .iter()
                .map(|c| (c.name.clone(), c.width, c.height))
                .collect(),
            next: 0,
        })
    }
}

/// Per camera (in the rig's order) the PNG files of its sub-folder of `dir`, sorted: one
/// sub-folder per camera, named after it, the same number of files each.
pub fn camera_files(dir: &Path, cameras: &[Camera]) -> Result<Vec<Vec<PathBuf>>, CaptureError> {
    let names: Vec<&str> = cameras.iter().map(|c| c.name.as_str()).collect();
    let found = camera_folders(dir)?;
    let folder_err = |msg: String| CaptureError::Folder {
        path: dir.display().to_string(),
        msg,
    };
    if names.is_empty() {
        return Err(folder_err("the rig has no cameras".into()));
    }
    if found.len() != names.len() {
        return Err(folder_err(format!(
            "{} camera folders, but the rig has {} cameras (expected one sub-folder per camera: {})",
            found.len(),
            names.len(),
            names.join(", ")
        )));
    }
    // Matched by name: a sorted listing would pair images with the wrong cameras.
    let mut views = Vec::new();
    for name in &names {
        let v = dir.join(name);
        if !v.is_dir() {
            return Err(folder_err(format!(
                "no sub-folder '{name}' for camera '{name}' (expected one per camera: {})",
                names.join(", ")
            )));
        }
        views.push(v);
    }
    let mut files = Vec::new();
    for v in &views {
        let mut list: Vec<PathBuf> = read_dir(v)?
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")))
            .collect();
        list.sort();
        files.push(list);
    }
    let n = files[0].len();
    if n == 0 {
        return Err(folder_err(format!(
            "{} has no PNG files",
            views[0].display()
        )));
    }
    if let Some((i, f)) = files.iter().enumerate().find(|(_, f)| f.len() != n) {
        return Err(folder_err(format!(
            "{} has {} PNG files, {} has {n}: every camera needs the same number of frames",
            views[i].display(),
            f.len(),
            views[0].display()
        )));
    }
    Ok(files)
}

/// The sub-folders of `dir`, sorted by name.
pub fn camera_folders(dir: &Path) -> Result<Vec<PathBuf>, CaptureError> {
    let mut v: Vec<PathBuf> = read_dir(dir)?.into_iter().filter(|p| p.is_dir()).collect();
    v.sort();
    Ok(v)
}

pub(crate) fn read_dir(dir: &Path) -> Result<Vec<PathBuf>, CaptureError> {
    let err = |e: std::io::Error| CaptureError::Folder {
        path: dir.display().to_string(),
        msg: format!("cannot list: {e}"),
    };
    std::fs::read_dir(dir)
        .map_err(err)?
        .map(|e| e.map(|e| e.path()).map_err(err))
        .collect()
}

impl FrameSource for PngFolderSource {
    fn next_frame(&mut self, masks: &mut Vec<Mask>) -> Result<FrameInfo, CaptureError> {
        let index = self.next;
        self.next = (self.next + 1) % self.len();
        masks.resize_with(self.files.len(), || Mask::new(0, 0));
        for ((files, (name, w, h)), mask) in
            self.files.iter().zip(&self.cameras).zip(masks.iter_mut())
        {
            // Checked at `open`, read again: the file may have changed since (or be truncated).
            *mask =
                Mask::read_png_sized(&files[index], *w, *h).map_err(|err| CaptureError::Image {
                    camera: name.clone(),
                    err,
                })?;
        }
        Ok(FrameInfo::complete(index, None))
    }

    fn len(&self) -> usize {
        self.files[0].len()
    }

    fn seek(&mut self, index: usize) {
        self.next = index % self.len();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handclay_config::rig::RigFile;
    use handclay_geometry::camera::rig_cameras;

    fn cameras() -> Vec<Camera> {
        rig_cameras(&RigFile::load_or_named("thesis4").unwrap()).unwrap()
    }

    #[test]
    fn sim_source_loops_with_truth() {
        let mut s = SimSource::new(HandModel::default_adult(), cameras(), 8.0, 10.0).unwrap();
        let n = s.len();
        assert!(n > 10, "{n} frames");
        let mut masks = Vec::new();
        let first = s.next_frame(&mut masks).unwrap();
        assert_eq!(masks.len(), 4);
        assert!(
            masks.iter().all(|m| m.count() > 500),
            "the hand is in every view"
        );
        for _ in 1..n {
            s.next_frame(&mut masks).unwrap();
        }
        let again = s.next_frame(&mut masks).unwrap();
        assert_eq!(again.index, 0);
        assert_eq!(again.truth.unwrap().dof, first.truth.unwrap().dof);
        s.seek(n + 3);
        assert_eq!(s.next_frame(&mut masks).unwrap().index, 3);
    }

    #[test]
    fn dropouts_hide_the_hand_without_truth() {
        let mut s = SimSource::new(HandModel::default_adult(), cameras(), 3.0, 4.0)
            .unwrap()
            .with_dropouts(20, 5);
        eprintln!("motion of {} frames at 3°/4 mm", s.len());
        let mut masks = Vec::new();
        let n = s.len();
        for i in 0..2 * n {
            let f = s.next_frame(&mut masks).unwrap();
            assert_eq!(f.index, i % n);
            let hidden = i % 20 >= 15;
            assert_eq!(f.truth.is_none(), hidden, "frame {i}");
            assert_eq!(masks.iter().all(|m| m.count() == 0), hidden, "frame {i}");
            assert_eq!(masks.len(), 4);
        }
    }

    /// Cameras of these names and image size (their projection is not used here).
    fn sized(names: &[&str], width: u32, height: u32) -> Vec<Camera> {
        let p = cameras()[0].p;
        names
            .iter()
            .map(|n| Camera {
                name: n.to_string(),
                width,
                height,
                p,
            })
            .collect()
    }

    #[test]
    fn png_folder_refuses_files_that_are_not_its_cameras_images() {
        let dir = std::env::temp_dir().join(format!("hc-capture-bad-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut m = Mask::new(8, 6);
        m.data[10] = 255;
        for cam in ["a", "b"] {
            std::fs::create_dir_all(dir.join(cam)).unwrap();
            for f in 0..3 {
                m.write_png(&dir.join(cam).join(format!("{f:04}.png")))
                    .unwrap();
            }
        }
        let cams = sized(&["a", "b"], 8, 6);
        let open = || {
            PngFolderSource::open(&dir, &cams)
                .err()
                .unwrap()
                .to_string()
        };
        let bad = dir.join("b").join("0001.png");
        let good = std::fs::read(&bad).unwrap();
        Mask::new(6, 8).write_png(&bad).unwrap();
        let e = open();
        assert!(
            e.starts_with("camera 'b': ")
                && e.ends_with("b/0001.png: the image is 6x8 pixels, expected 8x6"),
            "{e}"
        );
        std::fs::write(&bad, b"").unwrap();
        assert!(open().ends_with("0001.png: empty file (0 bytes), not a PNG"));
        std::fs::write(&bad, b"\xff\xd8\xff\xe0\x00\x10JFIF\x00").unwrap();
        assert!(open().ends_with("0001.png: not a PNG but a JPEG file"));
        // Truncated in its pixels, its header whole: opened, and the frame is an error.
        std::fs::write(&bad, &good[..good.len() - 16]).unwrap();
        let mut s = PngFolderSource::open(&dir, &cams).unwrap();
        let mut masks = Vec::new();
        s.next_frame(&mut masks).unwrap();
        let e = s.next_frame(&mut masks).err().unwrap().to_string();
        assert!(
            e.starts_with("camera 'b': ") && e.contains("0001.png: not a readable PNG: truncated"),
            "{e}"
        );
        // A file made wrong after the check is refused when it is read.
        std::fs::write(&bad, &good).unwrap();
        let mut s = PngFolderSource::open(&dir, &cams).unwrap();
        Mask::new(6, 8).write_png(&bad).unwrap();
        s.seek(1);
        let e = s.next_frame(&mut masks).err().unwrap().to_string();
        assert!(e.ends_with("the image is 6x8 pixels, expected 8x6"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn png_folder_reads_and_checks_counts() {
        let dir = std::env::temp_dir().join(format!("hc-capture-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut m = Mask::new(8, 6);
        m.data[10] = 255;
        for cam in ["a", "b"] {
            if cam == "b" {
                m.data[11] = 255;
            }
            std::fs::create_dir_all(dir.join(cam)).unwrap();
            for f in 0..3 {
                m.write_png(&dir.join(cam).join(format!("{f:04}.png")))
                    .unwrap();
            }
        }
        let mut s = PngFolderSource::open(&dir, &sized(&["b", "a"], 8, 6)).unwrap();
        assert_eq!(s.len(), 3);
        let mut masks = Vec::new();
        let info = s.next_frame(&mut masks).unwrap();
        assert!(info.truth.is_none());
        // Camera order, not folder order: "b" first.
        assert_eq!(masks[0].count(), 2);
        assert_eq!(masks[1].count(), 1);
        let e = PngFolderSource::open(&dir, &sized(&["a", "b", "c", "d"], 8, 6))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("2 camera folders") && e.contains("4 cameras"),
            "{e}"
        );
        let e = PngFolderSource::open(&dir, &sized(&["a", "x"], 8, 6))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("no sub-folder 'x'"), "{e}");
        std::fs::remove_file(dir.join("b").join("0002.png")).unwrap();
        let e = PngFolderSource::open(&dir, &sized(&["a", "b"], 8, 6))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("same number of frames"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
