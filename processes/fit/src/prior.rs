//! A weak pull towards a reference pose (the start, or the tracker's prediction), so joints the
//! observation says nothing about stay where they were rather than drift.

use crate::context::FitContext;
use crate::solver::Accumulator;
use handclay_geometry::hand::skeleton::wrist_frame;
use handclay_geometry::hand::{HandPose, WRIST_DOF};

#[derive(Clone, Copy, Debug)]
pub struct PriorWeights {
    /// mm of residual per radian of joint departure.
    pub joint: f64,
    /// mm of residual per radian of wrist rotation.
    pub wrist_rotation: f64,
    /// mm of residual per mm of wrist translation.
    pub translation: f64,
}

/// Adds the prior's residuals towards `reference` to `term` of `acc`.
pub fn accumulate(
    ctx: &FitContext,
    w: &PriorWeights,
    reference: &HandPose,
    pose: &HandPose,
    term: usize,
    acc: &mut Accumulator,
) {
    if w.joint > 0.0 {
        for d in 0..WRIST_DOF {
            if let Some((c, 1.0)) = ctx.params.joint[d] {
                let r = w.joint * (pose.dof[d] - reference.dof[d]).to_radians();
                acc.add_diagonal(term, r, c, w.joint);
            }
        }
    }
    // The rotation prior is on the angle between the two rotations, as 3 small-angle
    // components about world axes (the columns' parameterisation).
    if w.wrist_rotation > 0.0 {
        let ws = wrist_frame(
            reference.dof[25],
            reference.dof[26],
            reference.dof[27],
            [0.0; 3],
        );
        let wp = wrist_frame(pose.dof[25], pose.dof[26], pose.dof[27], [0.0; 3]);
        let rel = nalgebra::Rotation3::from_matrix_unchecked(wp.r * ws.r.transpose());
        let v = rel.scaled_axis();
        for k in 0..3 {
            acc.add_diagonal(
                term,
                w.wrist_rotation * v[k],
                ctx.params.n_joint + k,
                w.wrist_rotation,
            );
        }
    }
    if w.translation > 0.0 {
        for k in 0..3 {
            let r = w.translation * (pose.dof[28 + k] - reference.dof[28 + k]);
            acc.add_diagonal(term, r, ctx.params.n_joint + 3 + k, w.translation);
        }
    }
}
