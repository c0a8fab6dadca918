//! Colour frame sets → the silhouettes the capture stage publishes: per camera a background
//! model of empty frames or a chroma key (crate::segment), then the morphological clean-up.
//! [`SegmentedSource`] is a [`FrameSource`] over any [`ColourFrames`]: live cameras
//! ([`CameraRig`]) or folders of camera images ([`super::images::ImageFolderSource`]).

use super::grouping::GroupCounts;
use super::rig::{CameraRig, RigError};
use super::CameraDevice;
use crate::segment::{clean, BackgroundModel, BackgroundThresholds, ChromaKey, Cleanup};
use crate::{CaptureError, FrameInfo, FrameSource};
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

#[derive(Clone, Debug)]
pub struct SegmentSettings {
    pub method: SegmentMethod,
    pub thresholds: BackgroundThresholds,
    /// Background model: the sensor's σ (grey levels) when there is one empty frame.
    pub noise: f64,
    pub cleanup: Cleanup,
}

enum Keyer {
    Background(BackgroundModel),
    Chroma(ChromaKey),
}

/// Per camera its background model or key, and the clean-up.
pub struct Segmenter {
    keyers: Vec<Keyer>,
    names: Vec<String>,
    thresholds: BackgroundThresholds,
    cleanup: Cleanup,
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
        let mut keyers = Vec::new();
        for c in cameras {
            let seg = |err| CaptureError::Segment {
                camera: c.name.clone(),
                err,
            };
            keyers.push(match &s.method {
                SegmentMethod::ChromaKey { key, tolerance } => Keyer::Chroma(ChromaKey {
                    tolerance: *tolerance,
                    ..ChromaKey::new(*key)
                }),
                SegmentMethod::Background(dir) => {
                    let mut frames = Vec::new();
                    for f in background_files(dir, &c.name)? {
                        let img = Rgb::read_png(&f).map_err(|err| CaptureError::Image {
                            camera: c.name.clone(),
                            err,
                        })?;
                        if (img.width, img.height) != (c.width, c.height) {
                            return Err(CaptureError::Image {
                                camera: c.name.clone(),
                                err: handclay_geometry::image::ImageError::Size {
                                    path: f.display().to_string(),
                                    got_w: img.width,
                                    got_h: img.height,
                                    want_w: c.width,
                                    want_h: c.height,
                                },
                            });
                        }
                        frames.push(img);
                    }
                    Keyer::Background(BackgroundModel::from_frames(&frames, s.noise).map_err(seg)?)
                }
            });
        }
        Ok(Segmenter {
            keyers,
            names: cameras.iter().map(|c| c.name.clone()).collect(),
            thresholds: s.thresholds,
            cleanup: s.cleanup,
        })
    }

    /// Camera `i`'s silhouette in `img`.
    pub fn mask(&self, i: usize, img: &Rgb) -> Result<Mask, CaptureError> {
        let seg = |err| CaptureError::Segment {
            camera: self.names[i].clone(),
            err,
        };
        let raw = match &self.keyers[i] {
            Keyer::Background(m) => m.foreground(img, &self.thresholds),
            Keyer::Chroma(k) => k.foreground(img),
        }
        .map_err(seg)?;
        clean(&raw, &self.cleanup).map_err(seg)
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
}

impl<C: ColourFrames> SegmentedSource<C> {
    pub fn new(frames: C, segmenter: Segmenter, cameras: &[Camera]) -> Self {
        SegmentedSource {
            frames,
            segmenter,
            sizes: cameras.iter().map(|c| (c.width, c.height)).collect(),
            cache: None,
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
        masks.resize_with(self.sizes.len(), || Mask::new(0, 0));
        let mut missing = 0;
        for (i, ((m, img), &(w, h))) in masks
            .iter_mut()
            .zip(&set.images)
            .zip(&self.sizes)
            .enumerate()
        {
            *m = match img {
                Some(img) => self.segmenter.mask(i, img)?,
                // A camera that is gone: its view is unknown (marked missing, not an empty
                // view, which would carve the hand away); its bytes stay zero.
                None => {
                    missing = crate::mark_missing(missing, i);
                    Mask::new(w, h)
                }
            };
        }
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
        self.frames.seek(index);
    }

    fn is_live(&self) -> bool {
        self.frames.frame_count().is_none()
    }

    fn camera_counts(&self) -> Option<(Vec<String>, GroupCounts)> {
        self.frames.counts()
    }

    fn take_events(&mut self) -> Vec<String> {
        self.frames.take_events()
    }
}

impl From<RigError> for CaptureError {
    fn from(e: RigError) -> Self {
        CaptureError::Camera(e)
    }
}
