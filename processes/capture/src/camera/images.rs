//! Folders of colour camera images played like cameras, so that the camera path (colour →
//! segmentation → silhouettes) runs without cameras. Two layouts:
//! - what `handclay sim --images` writes: `images/<camera>.png`, one frame per camera (the
//!   folder's `background/` holds the empty frames for `[capture.segment] background`);
//! - one sub-folder per camera, `<camera>/NNNN.png`, the same number of frames each, played
//!   in file-name order (as the silhouette folders of `source = "png"`).

use super::source::{ColourFrames, ColourSet};
use crate::{camera_files, CaptureError};
use handclay_geometry::camera::Camera;
use handclay_geometry::image::{png_size, ImageError, Rgb};
use std::path::{Path, PathBuf};

pub struct ImageFolderSource {
    /// Per camera, its files in order.
    files: Vec<Vec<PathBuf>>,
    /// Per camera, its name and image size.
    cameras: Vec<(String, u32, u32)>,
    next: usize,
}

impl ImageFolderSource {
    /// Lists the folder and checks every file's PNG header against its camera's size (the
    /// pixels are decoded frame by frame).
    pub fn open(dir: &Path, cameras: &[Camera]) -> Result<Self, CaptureError> {
        let sim = dir.join("images");
        let sim_layout = !cameras.is_empty()
            && cameras
                .iter()
                .all(|c| sim.join(format!("{}.png", c.name)).is_file());
        let files = if sim_layout {
            cameras
                .iter()
                .map(|c| vec![sim.join(format!("{}.png", c.name))])
                .collect()
        } else {
            camera_files(dir, cameras).map_err(|e| match e {
                CaptureError::Folder { path, msg } => CaptureError::Folder {
                    path,
                    msg: format!(
                        "{msg} (or, as `handclay sim --images` writes, images/<camera>.png per camera)"
                    ),
                },
                e => e,
            })?
        };
        for (c, list) in cameras.iter().zip(&files) {
            for f in list {
                check_size(f, c)?;
            }
        }
        Ok(ImageFolderSource {
            files,
            cameras: cameras
                .iter()
                .map(|c| (c.name.clone(), c.width, c.height))
                .collect(),
            next: 0,
        })
    }
}

fn check_size(f: &Path, c: &Camera) -> Result<(), CaptureError> {
    let image = |err| CaptureError::Image {
        camera: c.name.clone(),
        err,
    };
    let (w, h) = png_size(f).map_err(image)?;
    if (w, h) != (c.width, c.height) {
        return Err(image(ImageError::Size {
            path: f.display().to_string(),
            got_w: w,
            got_h: h,
            want_w: c.width,
            want_h: c.height,
        }));
    }
    Ok(())
}

impl ColourFrames for ImageFolderSource {
    fn next_images(&mut self) -> Result<Option<ColourSet>, CaptureError> {
        let index = self.next;
        self.next = (self.next + 1) % self.files[0].len();
        // Decoded two at a time: a PNG of 640×480 costs milliseconds.
        let read = |(files, (name, w, h)): (&Vec<PathBuf>, &(String, u32, u32))| {
            let err = |err| CaptureError::Image {
                camera: name.clone(),
                err,
            };
            // Checked at `open`, read again: the file may have changed since.
            let img = Rgb::read_png(&files[index]).map_err(err)?;
            if (img.width, img.height) != (*w, *h) {
                return Err(err(ImageError::Size {
                    path: files[index].display().to_string(),
                    got_w: img.width,
                    got_h: img.height,
                    want_w: *w,
                    want_h: *h,
                }));
            }
            Ok(Some(img))
        };
        let jobs: Vec<_> = self.files.iter().zip(&self.cameras).collect();
        let half = jobs.len().div_ceil(2);
        let (first, second) = jobs.split_at(half);
        let (a, b) = std::thread::scope(|s| {
            let other = s.spawn(|| second.iter().map(|&j| read(j)).collect::<Vec<_>>());
            let mine: Vec<_> = first.iter().map(|&j| read(j)).collect();
            (mine, other.join().expect("a decoding thread panicked"))
        });
        let images = a.into_iter().chain(b).collect::<Result<Vec<_>, _>>()?;
        Ok(Some(ColourSet { index, images }))
    }

    fn frame_count(&self) -> Option<usize> {
        Some(self.files[0].len())
    }

    fn seek(&mut self, index: usize) {
        self.next = index % self.files[0].len();
    }

    fn peek_index(&self) -> Option<usize> {
        Some(self.next)
    }
}
