//! Frame sets with views missing (a camera unplugged under `on_unplug = "continue"`, marked in
//! `missing_views`). A missing view is unknown, not empty: an empty view would carve the hand
//! away and make fit judge it out of view, so carve and fit use only the cameras present.

use anyhow::Result;
use handclay_carve::{CarveConfig, Carver, Octree};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::Lost;
use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use handclay_ipc_types::view_missing;

/// Views a hand needs to be placed in depth.
pub const MIN_VIEWS: usize = 2;

/// Indices (rig order) of the cameras that have an image under `missing`.
pub fn present(cameras: usize, missing: u32) -> Vec<usize> {
    (0..cameras)
        .filter(|&c| !view_missing(missing, c))
        .collect()
}

/// The cameras that have an image under `missing`, in rig order.
pub fn present_cameras(cams: &[Camera], missing: u32) -> Vec<Camera> {
    present(cams.len(), missing)
        .into_iter()
        .map(|c| cams[c].clone())
        .collect()
}

/// The `missing` mask of a frame's silhouettes: which rig cameras its views are not of (each
/// view is matched to the camera whose projection built it). None when a view matches none.
pub fn missing_of(cams: &[Camera], sil: &Silhouettes) -> Option<u32> {
    let ps: Vec<_> = cams.iter().map(|c| c.depth_p()).collect();
    let mut next = 0;
    let mut missing = mask_of(cams.len());
    for v in &sil.views {
        let i = (next..cams.len()).find(|&i| ps[i] == v.p)?;
        missing &= !1u32.checked_shl(i as u32).unwrap_or(0);
        next = i + 1;
    }
    Some(missing)
}

/// Lost before any fit when fewer than [`MIN_VIEWS`] cameras have an image.
pub fn too_few_views(cameras: usize, missing: u32) -> Option<Lost> {
    let present = present(cameras, missing).len();
    (missing != 0 && present < MIN_VIEWS).then_some(Lost::TooFewViews { present, cameras })
}

/// The silhouettes of the cameras present (`masks` in rig order, one per camera).
pub fn present_silhouettes(cams: &[Camera], masks: &[Mask], missing: u32) -> Silhouettes {
    if missing == 0 {
        return Silhouettes::new(cams, masks);
    }
    let keep = present(cams.len(), missing);
    let cams: Vec<Camera> = keep.iter().map(|&c| cams[c].clone()).collect();
    let masks: Vec<Mask> = keep.iter().map(|&c| masks[c].clone()).collect();
    Silhouettes::new(&cams, &masks)
}

/// A result's camera index back in rig order (the fit saw only the cameras present).
pub fn lost_in_rig_order(lost: &mut Option<Lost>, cameras: usize, missing: u32) {
    if let Some(Lost::WholeView { camera }) = lost {
        if let Some(&c) = present(cameras, missing).get(*camera) {
            *camera = c;
        }
    }
}

/// The carver of the whole rig and one of the cameras present when some are missing. A
/// `Carver` is tied to its cameras; building one is cheap (projection matrices; its
/// projection table fills as it carves), and the missing set changes rarely (an unplug), so
/// the subset carver is rebuilt when it does rather than many kept (each table may grow to
/// its budget).
pub struct Carvers {
    cams: Vec<Camera>,
    cfg: CarveConfig,
    full: Carver,
    subset: Option<(u32, Carver)>,
}

impl Carvers {
    pub fn new(cams: &[Camera], cfg: CarveConfig) -> Result<Self> {
        Ok(Carvers {
            full: Carver::new(cams, cfg.clone())?,
            cams: cams.to_vec(),
            cfg,
            subset: None,
        })
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cams
    }

    /// The carver of the cameras present under `missing`; None when fewer than [`MIN_VIEWS`]
    /// are: fit judges such a frame lost unseen, and one view's cone would fill the cube
    /// with leaves (25 ms a frame at level 8) for nothing.
    pub fn carver(&mut self, missing: u32) -> Result<Option<&mut Carver>> {
        let missing = missing & mask_of(self.cams.len());
        if missing == 0 {
            return Ok(Some(&mut self.full));
        }
        let cams = present_cameras(&self.cams, missing);
        if cams.len() < MIN_VIEWS {
            return Ok(None);
        }
        if self.subset.as_ref().is_none_or(|(m, _)| *m != missing) {
            tracing::info!(
                "carving from {} of {} cameras (missing views {missing:#b})",
                cams.len(),
                self.cams.len()
            );
            self.subset = Some((missing, Carver::new(&cams, self.cfg.clone())?));
        }
        Ok(self.subset.as_mut().map(|(_, c)| c))
    }

    /// Carves a frame set's images (one per rig camera, rig order) from the cameras present
    /// under `missing`, as the carve stage does.
    pub fn carve(&mut self, images: &[&[u8]], missing: u32, out: &mut Octree) -> Result<()> {
        anyhow::ensure!(
            images.len() == self.cams.len(),
            "{} images for {} cameras",
            images.len(),
            self.cams.len()
        );
        let present: Vec<&[u8]> = present(self.cams.len(), missing)
            .into_iter()
            .map(|c| images[c])
            .collect();
        match self.carver(missing)? {
            Some(c) => {
                c.set_silhouette_views(&present)?;
                c.carve_into(out)?;
            }
            None => self.empty_octree(out),
        }
        Ok(())
    }

    /// What carving too few views gives: no leaves, the root cube of the rig.
    pub fn empty_octree(&self, out: &mut Octree) {
        out.origin = self.cfg.origin();
        out.side = self.cfg.side;
        out.level = self.cfg.level;
        out.unknown_outside = self.cfg.unknown_outside;
        out.leaves.clear();
    }
}

/// The bits of `cameras` cameras (at most 32).
fn mask_of(cameras: usize) -> u32 {
    match u32::try_from(cameras) {
        Ok(n) if n < 32 => (1u32 << n) - 1,
        _ => u32::MAX,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cams() -> Vec<Camera> {
        handclay_geometry::camera::rig_cameras(
            &handclay_config::rig::RigFile::load_or_named("thesis4").unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn missing_views_pick_the_cameras_present() {
        assert_eq!(present(4, 0b0010), vec![0, 2, 3]);
        assert_eq!(present(4, 0), vec![0, 1, 2, 3]);
        // Bits beyond the rig are ignored.
        assert_eq!(present(2, 0b1100), vec![0, 1]);
        assert_eq!(too_few_views(4, 0b0010), None);
        assert_eq!(
            too_few_views(4, 0b1110),
            Some(Lost::TooFewViews {
                present: 1,
                cameras: 4
            })
        );
        let mut lost = Some(Lost::WholeView { camera: 1 });
        lost_in_rig_order(&mut lost, 4, 0b0010);
        assert_eq!(lost, Some(Lost::WholeView { camera: 2 }));
    }

    #[test]
    fn a_frames_views_name_its_missing_cameras() {
        let cams = cams();
        let masks: Vec<Mask> = cams.iter().map(|c| Mask::new(c.width, c.height)).collect();
        for missing in [0, 0b0010, 0b1001] {
            let sil = present_silhouettes(&cams, &masks, missing);
            assert_eq!(missing_of(&cams, &sil), Some(missing));
        }
        // Views of another rig's cameras are no frame of this one.
        let mut other = cams.clone();
        other[1].p[(0, 3)] += 1.0;
        let sil = present_silhouettes(&other, &masks, 0);
        assert_eq!(missing_of(&cams, &sil), None);
    }

    #[test]
    fn a_carver_per_missing_set_is_built_when_it_changes() {
        let cams = cams();
        let mut c = Carvers::new(&cams, CarveConfig::default()).unwrap();
        assert_eq!(c.carver(0).unwrap().unwrap().cameras().len(), 4);
        let sub = c.carver(0b0010).unwrap().unwrap();
        let names: Vec<&str> = sub.cameras().iter().map(|c| c.name.as_str()).collect();
        let want: Vec<&str> = [0, 2, 3].iter().map(|&i| cams[i].name.as_str()).collect();
        assert_eq!(names, want);
        assert_eq!(c.carver(0b1000).unwrap().unwrap().cameras().len(), 3);
        assert!(c.carver(0b1110).unwrap().is_none());
        assert!(c.carver(0b1111).unwrap().is_none());
    }
}
