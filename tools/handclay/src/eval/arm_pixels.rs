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
    let arm_only = arm_alone(pipe, true_model, truth)
        .context("--arm-known needs a forearm (--forearm, --forearm-deg or --realistic)")?;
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

/// The simulator's arm drawn alone into every view, None without an arm.
fn arm_alone(pipe: &Pipeline, true_model: &HandModel, truth: &HandPose) -> Option<Vec<Mask>> {
    let arm = pipe.forearm.as_ref()?;
    let mut arm_only: Vec<Mask> = pipe
        .masks
        .iter()
        .map(|m| Mask::new(m.width, m.height))
        .collect();
    arm.render_into(true_model, truth, &pipe.sim.cameras, &mut arm_only);
    Some(arm_only)
}

/// How a cut's pixels (`known`: what it left surely hand) compare with the arm's own, per
/// view: the share of the hand's pixels (the silhouette off the arm grown by `GROW_PX`) it
/// made unknown, and the share of the arm's pixels in the silhouette it left surely hand.
/// None without an arm.
pub fn cut_errors(
    pipe: &Pipeline,
    true_model: &HandModel,
    truth: &HandPose,
    known: &[Mask],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let arm_only = arm_alone(pipe, true_model, truth)?;
    let mut taken = Vec::new();
    let mut left = Vec::new();
    for ((m, a), k) in pipe.masks.iter().zip(&arm_only).zip(known) {
        let grown = a.dilated(handclay_carve::arm::GROW_PX);
        let (mut hand, mut hand_taken, mut arm, mut arm_left) = (0usize, 0usize, 0usize, 0usize);
        for i in 0..m.data.len() {
            if m.data[i] == 0 {
                continue;
            }
            if grown.data[i] == 0 {
                hand += 1;
                hand_taken += (k.data[i] == 0) as usize;
            }
            if a.data[i] != 0 {
                arm += 1;
                arm_left += (k.data[i] != 0) as usize;
            }
        }
        taken.push(hand_taken as f64 / hand.max(1) as f64);
        left.push(arm_left as f64 / arm.max(1) as f64);
    }
    Some((taken, left))
}
