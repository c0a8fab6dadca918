//! `eval random --arm-known`: a ceiling for the forearm, as `--start truth` is the objective's
//! floor. The simulator's arm is drawn alone and its pixels are given to the fit as unknown
//! (arm, or hand seen over the arm), grown by the 2 px the arm's tube is (handclay_carve::arm:
//! segmentation noise along the arm's outline); nothing is cut, the voxel model is the whole
//! views' hull.
//! What a fit from scratch reaches this way is what a perfect "which pixels are arm" would
//! give — the gap between it and the cut (handclay_fit::forearm) is the cut's, not the fit's.

use super::pipeline::Pipeline;
use anyhow::{Context, Result};
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitResult, Observation};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;

/// Fits the carved case in `pipe` (rendered from `truth` with `true_model` and its arm) with
/// the arm's own pixels unknown, from `start` or from scratch.
pub fn fit(
    pipe: &Pipeline,
    true_model: &HandModel,
    truth: &HandPose,
    fitter: &Fitter,
    start: Option<&HandPose>,
) -> Result<FitResult> {
    let arm = pipe
        .forearm
        .as_ref()
        .context("--arm-known needs a forearm (--forearm, --forearm-deg or --realistic)")?;
    let mut arm_only: Vec<Mask> = pipe
        .masks
        .iter()
        .map(|m| Mask::new(m.width, m.height))
        .collect();
    arm.render_into(true_model, truth, &pipe.sim.cameras, &mut arm_only);
    let known: Vec<Mask> = pipe
        .masks
        .iter()
        .zip(&arm_only)
        .map(|(m, a)| {
            let a = a.dilated(handclay_carve::arm::GROW_PX);
            let mut k = m.clone();
            for (p, &q) in k.data.iter_mut().zip(&a.data) {
                if q != 0 {
                    *p = 0;
                }
            }
            k
        })
        .collect();
    let field = CarvedField::new(&pipe.voxels);
    let sil = Silhouettes::with_unknown(&pipe.fit_cameras, &pipe.masks, &known);
    let obs = Observation {
        field: &field,
        silhouettes: Some(&sil),
    };
    Ok(match start {
        Some(s) => fitter.fit(&obs, s)?,
        None => fitter.fit_from_scratch(&obs)?,
    })
}
