//! Fitting with the forearm cut off at the wrist (handclay_carve::forearm): silhouettes that
//! leave an image (a seen forearm) are cut at a first wrist plane — the start's, or one found
//! from the hull alone — fitted, cut again at the fitted hand's wrist and fitted locally from
//! there. Silhouettes wholly inside every image are fitted as they are.

use anyhow::Result;
use handclay_carve::forearm::{coarse_plane, cut, hand_length, touches_border, WristPlane};
use handclay_carve::{Carver, Octree, VoxelModel};
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitResult, Observation};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;

pub use handclay_carve::forearm::{POSE_MARGIN_MM, WRIST_MARGIN_MM};
/// Distance field band (cells), as the evaluation pipeline's.
const FIELD_BAND: u32 = 16;

/// A fit and what was cut.
pub struct CutFit {
    pub fit: FitResult,
    /// What the last fit had to explain (the cut's known pixels, or the masks as given).
    pub masks: Vec<Mask>,
    /// Silhouette pixels the final cut removed; None when no forearm was seen (no silhouette
    /// leaves its image) or no plane was found, and nothing was cut.
    pub removed_px: Option<usize>,
}

/// Fits `masks` (carved as `octree`) from `start` (None: the fitter's search), cutting a seen
/// forearm off first.
#[allow(clippy::too_many_arguments)]
pub fn fit_without_forearm(
    model: &HandModel,
    fitter: &Fitter,
    carver: &mut Carver,
    cameras: &[Camera],
    masks: &[Mask],
    octree: &Octree,
    start: Option<&HandPose>,
) -> Result<CutFit> {
    // Carves `m`; fits with `known` to explain and the rest of `masks` unknown (arm or hand).
    let fit_cut = |m: &[Mask],
                   known: &[Mask],
                   carver: &mut Carver,
                   from: Option<&HandPose>|
     -> Result<FitResult> {
        let mut voxels = VoxelModel::default();
        carver.set_silhouettes(m)?;
        let mut oct = Octree::default();
        carver.carve_into(&mut oct)?;
        voxels.update(oct, handclay_carve::DEFAULT_MAX_GRID_CELLS)?;
        voxels.build_field(FIELD_BAND);
        let field = CarvedField::new(&voxels);
        let sil = Silhouettes::with_unknown(cameras, masks, known);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        Ok(match from {
            Some(p) => fitter.fit(&obs, p)?,
            None => fitter.fit_from_scratch(&obs)?,
        })
    };
    if !masks.iter().any(touches_border) {
        return Ok(CutFit {
            fit: fit_cut(masks, masks, carver, start)?,
            masks: masks.to_vec(),
            removed_px: None,
        });
    }
    // With nothing known, the plane from the hull alone. (Also trying planes at 0.8 and 0.6
    // hand lengths, for curled hands, and keeping the best judged fit changed nothing on
    // `eval random --seed 5 --forearm 15` at 2–3× the time.)
    let planes: Vec<WristPlane> = start
        .and_then(|p| WristPlane::of_pose(model, p, POSE_MARGIN_MM))
        .or_else(|| coarse_plane(octree, cameras, masks, hand_length(model) + WRIST_MARGIN_MM))
        .into_iter()
        .collect();
    if planes.is_empty() {
        return Ok(CutFit {
            fit: fit_cut(masks, masks, carver, start)?,
            masks: masks.to_vec(),
            removed_px: None,
        });
    }
    let mut best: Option<CutFit> = None;
    for first in planes {
        let c = cut(octree, cameras, &first, masks);
        let fit = fit_cut(&c.kept, &c.known, carver, start)?;
        // Again at the fitted wrist, from the fit: the first plane of a curled hand keeps
        // some arm.
        let candidate = match WristPlane::of_pose(model, &fit.pose, POSE_MARGIN_MM) {
            None => CutFit {
                fit,
                masks: c.known,
                removed_px: Some(c.stats.removed_px),
            },
            Some(second) => {
                let c = cut(octree, cameras, &second, masks);
                let refit = fit_cut(&c.kept, &c.known, carver, Some(&fit.pose))?;
                CutFit {
                    fit: refit,
                    masks: c.known,
                    removed_px: Some(c.stats.removed_px),
                }
            }
        };
        let score = |f: &CutFit| (f.fit.lost.is_some(), f.fit.cost);
        if best.as_ref().is_none_or(|b| score(&candidate) < score(b)) {
            best = Some(candidate);
        }
    }
    Ok(best.expect("one plane at least"))
}
