//! The coverage term: voxels the model leaves unexplained pull the model towards them.
//!
//! Distances from surface points outside the voxels (the thesis's only cue) cannot see a finger
//! that hides inside its neighbour's voxels while its own voxels stay empty: the fit is then
//! "inside" everywhere and wrong. So samples of the inner model must also lie inside the hand.
//! The hand's volume is approximated by a capsule per finger bone and a box for the palm, each
//! slightly larger than the skin it stands for: the inner model lies inside the true hand, so
//! at the true pose no sample is left over and the term adds no bias; it acts only when a part
//! of the model is clearly elsewhere. A sample outside all of them pulls the nearest one.

use crate::context::FitContext;
use crate::kinematics::rigid_point_row;
use handclay_geometry::hand::volume::Volume;
use handclay_geometry::hand::SkeletonPose;
use handclay_geometry::Point;
use nalgebra::Vector3;

#[allow(clippy::too_many_arguments)]
/// Adds the coverage residuals of `samples` (weight `w`) to `add(r, row)`; returns how many
/// samples are unexplained. Only the part of a sample's distance beyond `slack` counts: phantom
/// volume of the visual hull next to the hand (§5.3) must not drag a correct model.
pub fn accumulate(
    ctx: &FitContext,
    vol: &Volume,
    sk: &SkeletonPose,
    samples: &[Point],
    explained_by: &mut Vec<u8>,
    w: f64,
    slack: f64,
    jacobian: bool,
    row: &mut [f64],
    mut add: impl FnMut(f64, &[f64]),
) -> usize {
    let mut n = 0;
    explained_by.resize(samples.len(), 0);
    for (v, last) in samples.iter().zip(explained_by.iter_mut()) {
        // Poses change little between evaluations: the primitive that explained a sample last
        // time usually still does, and then the other 15 need no look.
        if vol.distance_to(sk, v, *last as usize).0 <= slack {
            continue;
        }
        let (k, d, link, c) = vol.nearest_primitive(sk, v);
        let d = d - slack;
        if d <= 0.0 {
            *last = k as u8;
            continue;
        }
        n += 1;
        if jacobian {
            row.iter_mut().for_each(|x| *x = 0.0);
            let g: Vector3<f64> = (v - c).normalize();
            // r = |v − c| − R falls as c moves towards v.
            rigid_point_row(&ctx.params, &ctx.movers, sk, link, &c, &(-g * w), row);
        }
        add(w * d.min(crate::voxel_cost::CAP), row);
    }
    n
}

/// Fraction of `samples` farther than `slack` from every primitive: how much of the voxel model
/// the posed hand leaves unexplained (a blob, another object, a second hand).
pub fn unexplained_fraction(vol: &Volume, sk: &SkeletonPose, samples: &[Point], slack: f64) -> f64 {
    if samples.is_empty() {
        return 0.0;
    }
    let n = samples
        .iter()
        .filter(|v| vol.nearest(sk, v).0 > slack)
        .count();
    n as f64 / samples.len() as f64
}
