//! Where `handclay fit` gets a frame's silhouettes: PNG silhouettes read as `handclay carve`
//! reads them, or colour camera images segmented as `handclay segment` does; and the frame
//! folders of a sequence.

use crate::carve::read_silhouettes;
use crate::segment::{Classifier, SegmentFlags};
use anyhow::{bail, Context, Result};
use handclay_geometry::camera::Camera;
use handclay_geometry::image::{Mask, Rgb};
use std::path::{Path, PathBuf};

/// One frame: its folder, and its name within a sequence.
pub struct Frame {
    pub name: Option<String>,
    pub dir: PathBuf,
}

/// The frame folders of a sequence: every sub-folder of `dir`, numbers by value, then other
/// names by name (hidden folders and plain files skipped).
pub fn sequence_frames(dir: &Path) -> Result<Vec<Frame>> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("reading the folder {}", dir.display()))?;
    let mut frames: Vec<(Option<u64>, String, PathBuf)> = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("reading the folder {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !e.path().is_dir() {
            continue;
        }
        let number = name
            .bytes()
            .all(|b| b.is_ascii_digit())
            .then(|| name.parse::<u64>().ok())
            .flatten();
        frames.push((number, name, e.path()));
    }
    // Numbered frames first, in order of their numbers ("9" before "10").
    frames.sort_by(|a, b| match (a.0, b.0) {
        (Some(x), Some(y)) => x.cmp(&y).then_with(|| a.1.cmp(&b.1)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.1.cmp(&b.1),
    });
    if frames.is_empty() {
        bail!(
            "--sequence {}: no frame folders in it (expected {}/0000/<camera>.png, {}/0001/…)",
            dir.display(),
            dir.display(),
            dir.display()
        );
    }
    Ok(frames
        .into_iter()
        .map(|(_, name, dir)| Frame {
            name: Some(name),
            dir,
        })
        .collect())
}

/// How a frame folder becomes one silhouette per camera.
pub enum SilhouetteSource {
    /// `<camera>.png` silhouettes.
    Files,
    /// `<camera>.png` colour images, each camera with its classifier (its background model is
    /// built once, for every frame).
    Images { classifiers: Vec<Classifier> },
}

impl SilhouetteSource {
    pub fn images(
        flags: &SegmentFlags,
        background: Option<&Path>,
        cams: &[Camera],
    ) -> Result<Self> {
        if let (None, Some(dir)) = (flags.chroma_key, background) {
            if !dir.is_dir() {
                bail!("--background {}: no such folder", dir.display());
            }
        }
        let classifiers = cams
            .iter()
            .map(|c| Classifier::new(flags, background, &c.name))
            .collect::<Result<Vec<_>>>()?;
        Ok(SilhouetteSource::Images { classifiers })
    }

    /// The silhouettes of the frame in `dir`, one per camera of the rig, each its camera's size.
    pub fn masks(&mut self, dir: &Path, rig: &str, cams: &[Camera]) -> Result<Vec<Mask>> {
        if !dir.is_dir() {
            bail!("{}: no such folder", dir.display());
        }
        let classifiers = match self {
            SilhouetteSource::Files => return read_silhouettes(dir, rig, cams),
            SilhouetteSource::Images { classifiers } => classifiers,
        };
        cams.iter()
            .zip(classifiers)
            .map(|(cam, classifier)| {
                let path = dir.join(format!("{}.png", cam.name));
                let img = Rgb::read_png(&path)
                    .with_context(|| format!("camera '{}' of rig {rig}", cam.name))?;
                if (img.width, img.height) != (cam.width, cam.height) {
                    bail!(
                        "camera '{}' of rig {rig}: {}: the image is {}x{} pixels, expected {}x{}",
                        cam.name,
                        path.display(),
                        img.width,
                        img.height,
                        cam.width,
                        cam.height
                    );
                }
                let (mask, _) = classifier
                    .silhouette(&img)
                    .with_context(|| format!("camera '{}' of rig {rig}", cam.name))?;
                Ok(mask)
            })
            .collect()
    }
}
