//! Fitting with a seen forearm cut off at the wrist: the one implementation the offline fit
//! (`handclay fit`), the evaluation (`eval random`), the hand's calibration and the rig's
//! search after a loss all call, so that they cannot diverge.
//!
//! Whether an arm is seen, and where its first cut lies, is [`seen_arm`]'s decision
//! (handclay_carve::forearm: a silhouette leaves its image *and* the hull goes on past the
//! wrist; a hand alone that crosses a border is fitted as it is). The views are cut there —
//! pixels whose rays meet the hull only beyond the plane go, those that also meet it beyond
//! are unknown —, fitted, cut again at the fitted hand's own wrist (the first plane of a
//! curled hand, the hull's guess, keeps some arm) and fitted locally from the first fit. A
//! search takes the arm's pixels from its tube fitted to the views instead (nothing is cut
//! then and the whole views' hull is searched: `ArmPixels::Tube`, handclay_carve::arm).

use crate::silhouette::Silhouettes;
use crate::voxels::CarvedField;
use crate::{FitError, FitResult, Observation};
use handclay_carve::forearm::{
    coarse_plane, cut_with, hand_length, may_show_arm, seen_arm, volume_beyond, ArmPixels, SeenArm,
    WristPlane, POSE_MARGIN_MM, WRIST_MARGIN_MM,
};
use handclay_carve::{CarveError, Carver, Octree, VoxelModel};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;

/// Cells of band around the outer model in which distances are exact: the one value the
/// offline fit, the evaluation and the rig build their distance fields with.
pub const FIELD_BAND: u32 = 16;

#[derive(Debug, thiserror::Error)]
pub enum ArmFitError {
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error("carving the cut views: {0}")]
    Carve(#[from] CarveError),
}

/// A fit and what was cut.
pub struct CutFit {
    pub fit: FitResult,
    /// What the last fit had to explain: the cut's surely-hand pixels, or the masks as given.
    pub known: Vec<Mask>,
    /// The arm seen (its first plane), None when none was: nothing was cut.
    pub arm: Option<SeenArm>,
    /// Silhouette pixels the last cut took for the arm.
    pub unknown_px: Option<usize>,
}

/// The pass a fit callback is asked for.
#[derive(Clone, Copy, Debug)]
pub enum Pass<'a> {
    /// The first fit: the caller's own (a search from scratch, or a tracker's step).
    First,
    /// Locally from this pose, after cutting again at its wrist.
    From(&'a HandPose),
}

/// Fits `masks` (one per camera; `whole` their voxel model, its field built), cutting a seen
/// forearm off first. `pose` places the first cut (a tracker's prediction, a start), else the
/// hull does. `fit` fits one observation for the given pass. With no arm seen, `fit(First)` of
/// the whole views is all that runs. A fit from a pose takes the hull's pixels beyond the wrist
/// for arm and fits in the hull clipped there, a search (no pose) the arm's tube
/// ([`ArmPixels`]) in the whole hull. Nothing is carved again.
pub fn fit_cutting_arm(
    model: &HandModel,
    cameras: &[Camera],
    masks: &[Mask],
    whole: &VoxelModel,
    pose: Option<&HandPose>,
    fit: impl FnMut(&Observation, Pass) -> Result<FitResult, FitError>,
) -> Result<CutFit, ArmFitError> {
    let plane = pose.and_then(|p| WristPlane::of_pose(model, p, POSE_MARGIN_MM));
    let how = if pose.is_some() {
        ArmPixels::Hull
    } else {
        ArmPixels::Tube
    };
    fit_cutting_arm_at(model, cameras, masks, whole, plane, how, fit)
}

/// As [`fit_cutting_arm`], the first cut at `pose_plane` when one is known (the rig's search
/// takes the plane carve cut the frame at: a recent pose's wrist, or the hull's guess), the
/// arm's pixels taken as `how` says.
pub fn fit_cutting_arm_at(
    model: &HandModel,
    cameras: &[Camera],
    masks: &[Mask],
    whole: &VoxelModel,
    pose_plane: Option<WristPlane>,
    how: ArmPixels,
    mut fit: impl FnMut(&Observation, Pass) -> Result<FitResult, FitError>,
) -> Result<CutFit, ArmFitError> {
    let mut views = Views {
        cameras,
        masks,
        whole,
        fit: &mut fit,
        how,
    };
    if let Some(arm) = seen_arm(&whole.octree, cameras, masks, model, pose_plane) {
        return views.cut_and_refit(model, arm);
    }
    let field = CarvedField::new(whole);
    let sil = Silhouettes::new(cameras, masks);
    let obs = Observation {
        field: &field,
        silhouettes: Some(&sil),
    };
    let as_is = CutFit {
        fit: (views.fit)(&obs, Pass::First)?,
        known: masks.to_vec(),
        arm: None,
        unknown_px: None,
    };
    // The hull's test misses an arm that soon leaves the views, or one behind a curled hand
    // (the hull is then shorter than a hand past the plane). With no pose to place the wrist,
    // a hand not found as it is, whose silhouettes leave their images, is tried once more with
    // the hull's cut; the trusted fit is kept.
    let retry = as_is.fit.lost.is_some() && pose_plane.is_none() && may_show_arm(cameras, masks);
    let plane = retry
        .then(|| {
            coarse_plane(
                &whole.octree,
                cameras,
                masks,
                hand_length(model) + WRIST_MARGIN_MM,
            )
        })
        .flatten();
    let Some(plane) = plane else {
        return Ok(as_is);
    };
    let arm = SeenArm {
        plane,
        beyond_mm3: volume_beyond(&whole.octree, &plane),
        from_pose: false,
    };
    let cut_fit = views.cut_and_refit(model, arm)?;
    // Trusted first; of two lost fits, the one that disagrees less with what it explained.
    let key = |c: &CutFit| (c.fit.lost.is_some(), disagreement(&c.fit));
    Ok(if key(&cut_fit) < key(&as_is) {
        cut_fit
    } else {
        as_is
    })
}

/// The worst view's share of unexplained and spurious pixels (∞ when not judged).
fn disagreement(r: &FitResult) -> f64 {
    r.agreement
        .as_ref()
        .and_then(|a| {
            a.views
                .iter()
                .map(|v| v.unexplained + v.spurious)
                .reduce(f64::max)
        })
        .unwrap_or(f64::INFINITY)
}

/// Carves `masks` with `carver` into a voxel model with its distance field (the band the
/// offline fit and the rig's search use).
pub fn carve_voxels(carver: &mut Carver, masks: &[Mask]) -> Result<VoxelModel, CarveError> {
    carver.set_silhouettes(masks)?;
    let mut octree = Octree::default();
    carver.carve_into(&mut octree)?;
    voxels_of(octree)
}

/// `octree` as a voxel model with its distance field (the band the offline fit and the rig's
/// search use).
pub fn voxels_of(octree: Octree) -> Result<VoxelModel, CarveError> {
    let mut v = VoxelModel::default();
    v.update(octree, handclay_carve::DEFAULT_MAX_GRID_CELLS)?;
    v.build_field(FIELD_BAND);
    Ok(v)
}

/// One frame's views and the caller's fit.
struct Views<'a, F: FnMut(&Observation, Pass) -> Result<FitResult, FitError>> {
    cameras: &'a [Camera],
    masks: &'a [Mask],
    whole: &'a VoxelModel,
    fit: &'a mut F,
    how: ArmPixels,
}

impl<F: FnMut(&Observation, Pass) -> Result<FitResult, FitError>> Views<'_, F> {
    /// Cuts at `plane`, fits in the hull the cut leaves with the arm's pixels unknown.
    fn pass(
        &mut self,
        plane: &WristPlane,
        p: Pass,
    ) -> Result<(FitResult, Vec<Mask>, usize), ArmFitError> {
        let c = cut_with(
            &self.whole.octree,
            self.cameras,
            plane,
            self.masks,
            self.how,
        );
        // With the tube nothing is cut: the whole views' hull is the one to search.
        let clipped;
        let voxels = match c.clipped {
            Some(o) => {
                clipped = voxels_of(o)?;
                &clipped
            }
            None => self.whole,
        };
        let field = CarvedField::new(voxels);
        let sil = Silhouettes::with_unknown(self.cameras, self.masks, &c.known);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        Ok(((self.fit)(&obs, p)?, c.known, c.stats.unknown_px))
    }

    /// The cut at the arm's plane, a fit, the cut at the fitted wrist and a local refit.
    fn cut_and_refit(&mut self, model: &HandModel, arm: SeenArm) -> Result<CutFit, ArmFitError> {
        let (first, known, removed) = self.pass(&arm.plane, Pass::First)?;
        let Some(second) = WristPlane::of_pose(model, &first.pose, POSE_MARGIN_MM) else {
            return Ok(CutFit {
                fit: first,
                known,
                arm: Some(arm),
                unknown_px: Some(removed),
            });
        };
        let (refit, known2, removed2) = self.pass(&second, Pass::From(&first.pose))?;
        // The refit unless it lost a hand the first pass had.
        Ok(if refit.lost.is_none() || first.lost.is_some() {
            CutFit {
                fit: refit,
                known: known2,
                arm: Some(arm),
                unknown_px: Some(removed2),
            }
        } else {
            CutFit {
                fit: first,
                known,
                arm: Some(arm),
                unknown_px: Some(removed),
            }
        })
    }
}
