//! Colour frame sets → the silhouettes the capture stage publishes: per camera a background
//! model of empty frames or a chroma key (crate::segment), then the morphological clean-up.
//! [`SegmentedSource`] is a [`FrameSource`] over any [`ColourFrames`]: live cameras
//! ([`CameraRig`]) or folders of camera images ([`super::images::ImageFolderSource`]).

use super::grouping::GroupCounts;
use super::rig::{CameraRig, RigError};
use super::CameraDevice;
use crate::segment::adaptive::{AdaptiveBackground, AdaptiveSettings, ViewReport};
use crate::segment::{clean, BackgroundModel, BackgroundThresholds, ChromaKey, Cleanup};
use crate::{CaptureError, FrameInfo, FrameSource, SegmentTotals};
use handclay_geometry::camera::Camera;
use handclay_geometry::image::{Mask, Rgb};
use std::path::{Path, PathBuf};

/// One set of colour images in camera order (None: a camera that is gone).
pub struct ColourSet {
    pub index: usize,
    pub images: Vec<Option<Rgb>>,
}

pub trait ColourFrames {
    /// The next set. Ok(None): none this time (frames missing; counted), try again later.
    fn next_images(&mut self) -> Result<Option<ColourSet>, CaptureError>;
    /// Frames before a recording repeats; None for live cameras.
    fn frame_count(&self) -> Option<usize>;
    /// Recordings are played in time (see [`FrameSource::seek`]); live cameras ignore it.
    fn seek(&mut self, index: usize);
    /// The index the next set will have, when known before reading it (recordings).
    fn peek_index(&self) -> Option<usize> {
        None
    }
    fn counts(&self) -> Option<(Vec<String>, GroupCounts)> {
        None
    }
    fn take_events(&mut self) -> Vec<String> {
        Vec::new()
    }
}

impl<D: CameraDevice> ColourFrames for CameraRig<D> {
    fn next_images(&mut self) -> Result<Option<ColourSet>, CaptureError> {
        let index = self.counts().sets as usize;
        match self.next_set() {
            Ok(Some(set)) => Ok(Some(ColourSet {
                index,
                images: set.images,
            })),
            Ok(None) => Ok(None),
            Err(e) => Err(CaptureError::Camera(e)),
        }
    }

    fn frame_count(&self) -> Option<usize> {
        None
    }

    fn seek(&mut self, _index: usize) {}

    fn counts(&self) -> Option<(Vec<String>, GroupCounts)> {
        Some((self.names(), CameraRig::counts(self).clone()))
    }

    fn take_events(&mut self) -> Vec<String> {
        CameraRig::take_events(self)
    }
}

/// How the silhouettes are cut out of the colour images.
#[derive(Clone, Debug, PartialEq)]
pub enum SegmentMethod {
    /// Empty frames per camera in this folder: `<camera>.png` and `<camera>-<k>.png` (as
    /// `handclay sim --images` writes them to background/), or `<camera>/*.png`.
    Background(PathBuf),
    /// The backdrop's colour.
    ChromaKey { key: [u8; 3], tolerance: f64 },
}

/// Which background model a [`SegmentMethod::Background`] builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    /// Holds under real light (crate::segment::adaptive): exposure corrected, shadows told
    /// from the hand by its learnt colour and by texture, edges at half coverage, follows slow
    /// change. The default.
    Adaptive,
    /// The per-pixel brightness/chromaticity test alone (Horprasert et al. 1999), as before.
    Classic,
}

#[derive(Clone, Debug)]
pub struct SegmentSettings {
    pub method: SegmentMethod,
    pub model: ModelKind,
    pub thresholds: BackgroundThresholds,
    pub adaptive: AdaptiveSettings,
    /// Background model: the sensor's σ (grey levels) when there is one empty frame.
    pub noise: f64,
    pub cleanup: Cleanup,
}

impl SegmentSettings {
    /// Defaults for `method` (the adaptive model, the default thresholds and clean-up).
    pub fn new(method: SegmentMethod) -> Self {
        SegmentSettings {
            method,
            model: ModelKind::Adaptive,
            thresholds: BackgroundThresholds::default(),
            adaptive: AdaptiveSettings::default(),
            noise: 3.0,
            cleanup: Cleanup::default(),
        }
    }
}

enum Keyer {
    Classic(BackgroundModel),
    Adaptive(Box<AdaptiveBackground>),
    Chroma(ChromaKey),
}

/// One camera's segmentation: its background model or key, and what it reports.
pub struct ViewSegmenter {
    name: String,
    size: Option<(u32, u32)>,
    keyer: Keyer,
}

/// Reads the empty frames `files` of camera `name`, each checked against `size` if known.
fn read_frames(
    files: &[PathBuf],
    name: &str,
    size: Option<(u32, u32)>,
) -> Result<Vec<Rgb>, CaptureError> {
    let mut frames = Vec::new();
    for f in files {
        let img = Rgb::read_png(f).map_err(|err| CaptureError::Image {
            camera: name.to_string(),
            err,
        })?;
        if let Some((w, h)) = size {
            if (img.width, img.height) != (w, h) {
                return Err(CaptureError::Image {
                    camera: name.to_string(),
                    err: handclay_geometry::image::ImageError::Size {
                        path: f.display().to_string(),
                        got_w: img.width,
                        got_h: img.height,
                        want_w: w,
                        want_h: h,
                    },
                });
            }
        }
        frames.push(img);
    }
    Ok(frames)
}

impl ViewSegmenter {
    /// Camera `name`'s key, or the background model of its empty frames (checked against
    /// `size` when given).
    pub fn new(
        s: &SegmentSettings,
        name: &str,
        size: Option<(u32, u32)>,
    ) -> Result<Self, CaptureError> {
        let keyer = match &s.method {
            SegmentMethod::ChromaKey { key, tolerance } => Keyer::Chroma(ChromaKey {
                tolerance: *tolerance,
                ..ChromaKey::new(*key)
            }),
            SegmentMethod::Background(dir) => {
                let frames = read_frames(&background_files(dir, name)?, name, size)?;
                Self::model(s, name, &frames)?
            }
        };
        Ok(ViewSegmenter {
            name: name.to_string(),
            size,
            keyer,
        })
    }

    /// Camera `name`'s background model of the empty `frames` in memory (`s.method` must be
    /// a background; its folder is not read).
    pub fn from_frames(
        s: &SegmentSettings,
        name: &str,
        frames: &[Rgb],
    ) -> Result<Self, CaptureError> {
        Ok(ViewSegmenter {
            name: name.to_string(),
            size: frames.first().map(|f| (f.width, f.height)),
            keyer: Self::model(s, name, frames)?,
        })
    }

    fn model(s: &SegmentSettings, name: &str, frames: &[Rgb]) -> Result<Keyer, CaptureError> {
        let seg = |err| CaptureError::Segment {
            camera: name.to_string(),
            err,
        };
        Ok(match s.model {
            ModelKind::Classic => {
                Keyer::Classic(BackgroundModel::from_frames(frames, s.noise).map_err(seg)?)
            }
            ModelKind::Adaptive => Keyer::Adaptive(Box::new(
                AdaptiveBackground::from_frames(frames, s.noise).map_err(seg)?,
            )),
        })
    }

    /// Learns the background again from `frames` (empty of the hand). A chroma key has none.
    pub fn relearn(&mut self, s: &SegmentSettings, frames: &[Rgb]) -> Result<(), CaptureError> {
        if let Some((w, h)) = self.size {
            if let Some(f) = frames.iter().find(|f| (f.width, f.height) != (w, h)) {
                return Err(CaptureError::Segment {
                    camera: self.name.clone(),
                    err: crate::segment::SegmentError::ImageSize {
                        got_w: f.width,
                        got_h: f.height,
                        want_w: w,
                        want_h: h,
                    },
                });
            }
        }
        match &mut self.keyer {
            Keyer::Chroma(_) => Ok(()),
            Keyer::Adaptive(m) => m
                .relearn(frames, s.noise)
                .map_err(|err| CaptureError::Segment {
                    camera: self.name.clone(),
                    err,
                }),
            Keyer::Classic(_) => {
                self.keyer = Self::model(s, &self.name, frames)?;
                Ok(())
            }
        }
    }

    /// The silhouette in `img` and the view's report (the classic model and the key report
    /// only the foreground, at confidence 1).
    pub fn mask(
        &mut self,
        s: &SegmentSettings,
        img: &Rgb,
    ) -> Result<(Mask, ViewReport), CaptureError> {
        let seg = |err| CaptureError::Segment {
            camera: self.name.clone(),
            err,
        };
        let raw = match &mut self.keyer {
            Keyer::Adaptive(m) => return m.segment(img, &s.adaptive, &s.cleanup).map_err(seg),
            Keyer::Classic(m) => m.foreground(img, &s.thresholds),
            Keyer::Chroma(k) => k.foreground(img),
        }
        .map_err(seg)?;
        let mask = clean(&raw, &s.cleanup).map_err(seg)?;
        let report = ViewReport {
            gain: [1.0; 3],
            foreground: mask.count(),
            confidence: 1.0,
            examined: 1.0,
            ..ViewReport::default()
        };
        Ok((mask, report))
    }
}

/// Per camera its segmenter; the settings they share.
pub struct Segmenter {
    views: Vec<ViewSegmenter>,
    settings: SegmentSettings,
    /// The last frame set's reports, per camera.
    pub reports: Vec<ViewReport>,
}

/// The empty frames of `camera` in `dir` (see [`SegmentMethod::Background`]).
pub fn background_files(dir: &Path, camera: &str) -> Result<Vec<PathBuf>, CaptureError> {
    let folder = |msg: String| CaptureError::Folder {
        path: dir.display().to_string(),
        msg,
    };
    let sub = dir.join(camera);
    let is_png = |p: &Path| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if sub.is_dir() {
        let mut list: Vec<PathBuf> = crate::read_dir(&sub)?
            .into_iter()
            .filter(|p| is_png(p))
            .collect();
        list.sort();
        if list.is_empty() {
            return Err(folder(format!(
                "camera '{camera}': no empty frames (PNG) in {}",
                sub.display()
            )));
        }
        return Ok(list);
    }
    let first = dir.join(format!("{camera}.png"));
    if !first.is_file() {
        return Err(folder(format!(
            "camera '{camera}': no empty frame {camera}.png (nor a folder {camera}/ of them)"
        )));
    }
    let prefix = format!("{camera}-");
    let mut more: Vec<(u64, PathBuf)> = crate::read_dir(dir)?
        .into_iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let k = name
                .strip_prefix(&prefix)?
                .strip_suffix(".png")?
                .parse::<u64>()
                .ok()?;
            Some((k, p))
        })
        .collect();
    more.sort();
    Ok(std::iter::once(first)
        .chain(more.into_iter().map(|(_, p)| p))
        .collect())
}

impl Segmenter {
    /// Builds each camera's background model from its empty frames (checked against the
    /// camera's size), or its chroma key.
    pub fn new(s: &SegmentSettings, cameras: &[Camera]) -> Result<Self, CaptureError> {
        let views = cameras
            .iter()
            .map(|c| ViewSegmenter::new(s, &c.name, Some((c.width, c.height))))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Segmenter {
            reports: vec![ViewReport::default(); views.len()],
            views,
            settings: s.clone(),
        })
    }

    /// Every camera's silhouette of `images` into `masks` (None: no image; its mask is left
    /// alone), the views split over two threads (a view costs milliseconds; the other stages
    /// mostly wait). Returns how many views were segmented and their time (ns, summed over
    /// the views: the CPU they cost).
    pub fn masks(
        &mut self,
        images: &[Option<Rgb>],
        masks: &mut [Mask],
    ) -> Result<(u64, u64), CaptureError> {
        let settings = &self.settings;
        let mut jobs: Vec<_> = self
            .views
            .iter_mut()
            .zip(self.reports.iter_mut())
            .zip(masks.iter_mut())
            .zip(images)
            .filter_map(|(((v, r), m), img)| img.as_ref().map(|img| (v, r, m, img)))
            .collect();
        let n = jobs.len() as u64;
        let half = jobs.len().div_ceil(2);
        let (first, second) = jobs.split_at_mut(half);
        let run = |part: &mut [(&mut ViewSegmenter, &mut ViewReport, &mut Mask, &Rgb)]| {
            let mut ns = 0u64;
            for (v, r, m, img) in part.iter_mut() {
                let t0 = std::time::Instant::now();
                let (mask, report) = v.mask(settings, img)?;
                ns += t0.elapsed().as_nanos() as u64;
                **m = mask;
                **r = report;
            }
            Ok::<u64, CaptureError>(ns)
        };
        let (a, b) = std::thread::scope(|s| {
            let other = s.spawn(|| run(second));
            let mine = run(first);
            (mine, other.join().expect("a segmentation thread panicked"))
        });
        Ok((n, a? + b?))
    }

    /// Every camera's background learnt again from empty frame sets (the hand out of view),
    /// each set one image per camera.
    pub fn relearn_sets(&mut self, sets: &[Vec<Rgb>]) -> Result<(), CaptureError> {
        for (i, v) in self.views.iter_mut().enumerate() {
            let frames: Vec<Rgb> = sets.iter().filter_map(|s| s.get(i).cloned()).collect();
            v.relearn(&self.settings, &frames)?;
        }
        Ok(())
    }
}

/// Colour frames segmented into silhouettes: a [`FrameSource`] like the simulator.
pub struct SegmentedSource<C> {
    frames: C,
    segmenter: Segmenter,
    sizes: Vec<(u32, u32)>,
    /// The last set's index, masks and missing cameras: a recording played slower than the
    /// capture rate (a single `sim --images` frame, always) is not decoded and segmented again.
    cache: Option<(usize, Vec<Mask>, u32)>,
    totals: SegmentTotals,
    /// Frame sets still to collect for a new background, and those collected.
    relearn: Option<(usize, Vec<Vec<Rgb>>)>,
    /// What happened that the stage should log (a background learnt again).
    events: Vec<String>,
    relearn_from: usize,
}

impl<C: ColourFrames> SegmentedSource<C> {
    pub fn new(frames: C, segmenter: Segmenter, cameras: &[Camera]) -> Self {
        SegmentedSource {
            frames,
            segmenter,
            sizes: cameras.iter().map(|c| (c.width, c.height)).collect(),
            cache: None,
            totals: SegmentTotals {
                min_confidence: 1.0,
                ..SegmentTotals::default()
            },
            relearn: None,
            events: Vec::new(),
            relearn_from: 0,
        }
    }

    pub fn frames(&self) -> &C {
        &self.frames
    }
}

impl<C: ColourFrames> FrameSource for SegmentedSource<C> {
    fn next_frame(&mut self, masks: &mut Vec<Mask>) -> Result<FrameInfo, CaptureError> {
        if let (Some(next), Some((index, cached, missing))) =
            (self.frames.peek_index(), &self.cache)
        {
            if next == *index {
                masks.clone_from(cached);
                // Advance as a read would.
                self.frames.seek(next + 1);
                return Ok(FrameInfo {
                    index: next,
                    truth: None,
                    missing: *missing,
                });
            }
        }
        let set = self.frames.next_images()?.ok_or(CaptureError::NoSet)?;
        let learning = self.relearn.is_some();
        if let Some((left, sets)) = &mut self.relearn {
            if set.images.iter().all(Option::is_some) {
                sets.push(set.images.iter().flatten().cloned().collect());
                *left -= 1;
                if sets.len() == 1 {
                    self.relearn_from = set.index;
                }
            }
            if *left == 0 {
                let sets = std::mem::take(sets);
                self.relearn = None;
                self.segmenter.relearn_sets(&sets)?;
                self.cache = None;
                self.events.push(format!(
                    "background learnt again from {} frame sets ({}…{})",
                    sets.len(),
                    self.relearn_from,
                    set.index
                ));
            }
        }
        masks.resize_with(self.sizes.len(), || Mask::new(0, 0));
        let mut missing = 0;
        for (i, (m, (img, &(w, h)))) in masks
            .iter_mut()
            .zip(set.images.iter().zip(&self.sizes))
            .enumerate()
        {
            if img.is_none() {
                // A camera that is gone: its view is unknown (marked missing, not an empty
                // view, which would carve the hand away); its bytes stay zero.
                missing = crate::mark_missing(missing, i);
                *m = Mask::new(w, h);
            }
        }
        if learning {
            // The frames the background is learnt from show no hand, and the old background
            // cannot say so: every view is unknown (nothing carved, nothing fitted).
            for (i, (m, &(w, h))) in masks.iter_mut().zip(&self.sizes).enumerate() {
                missing = crate::mark_missing(missing, i);
                *m = Mask::new(w, h);
            }
            return Ok(FrameInfo {
                index: set.index,
                truth: None,
                missing,
            });
        }
        let (views, ns) = self.segmenter.masks(&set.images, masks)?;
        self.totals.ns += ns;
        self.totals.views += views;
        self.totals.min_confidence = self
            .segmenter
            .reports
            .iter()
            .map(|r| r.confidence)
            .fold(1.0, f64::min);
        if self.frames.frame_count().is_some() {
            self.cache = Some((set.index, masks.clone(), missing));
        }
        Ok(FrameInfo {
            index: set.index,
            truth: None,
            missing,
        })
    }

    fn len(&self) -> usize {
        self.frames.frame_count().unwrap_or(usize::MAX)
    }

    fn seek(&mut self, index: usize) {
        // Learning a background from a recording: frame after frame, however slowly (the
        // empty frames are at its start; played in time, a slow step would skip them).
        if self.relearn.is_none() {
            self.frames.seek(index);
        }
    }

    fn is_live(&self) -> bool {
        self.frames.frame_count().is_none()
    }

    fn camera_counts(&self) -> Option<(Vec<String>, GroupCounts)> {
        self.frames.counts()
    }

    fn take_events(&mut self) -> Vec<String> {
        let mut v = self.frames.take_events();
        v.append(&mut self.events);
        v
    }

    fn segmentation(&self) -> Option<SegmentTotals> {
        Some(self.totals)
    }

    fn relearn_background(&mut self, frames: usize) {
        self.relearn = (frames > 0).then(|| (frames, Vec::new()));
    }
}

impl From<RigError> for CaptureError {
    fn from(e: RigError) -> Self {
        CaptureError::Camera(e)
    }
}
