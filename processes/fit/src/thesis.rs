//! The thesis's fitting method (§3.4, §4.4, §6.4.3), kept as the baseline.
//!
//! Each sweep visits the joints in turn: every surface point outside the outer model gets a unit
//! force towards the model (the distance field's direction — the thesis leaves "towards" open),
//! made perpendicular to its link; the joint sums the torques of the points it carries about its
//! axis (which is Jᵀf) and turns by Δα in that direction. Δα starts at 4° and halves (2°, 1°) each time the torque's
//! direction flips; a flip at 1° stops the joint (oscillation), as does reaching a range limit.
//! The coarse stage does the same with lattice edge midpoints inside the inner model pushed
//! outwards. The wrist moves by forces and moments (§6.4.3): 2 mm / 2° steps halving likewise.

use crate::context::FitContext;
use crate::kinematics::apply_step;
use crate::{FitOptions, Observation, VoxelField};
use handclay_geometry::hand::{HandPose, WRIST_DOF};

#[derive(Clone, Copy, PartialEq)]
enum Joint {
    Active { step: f64, last_sign: f64 },
    Done,
}

fn link_axis(s: &crate::context::Scratch, link: usize) -> nalgebra::Vector3<f64> {
    s.posed.skeleton.links[link].r.column(0).into_owned()
}

/// One stage (coarse or fine) of the thesis's method; returns the sweeps used.
fn stage(
    ctx: &FitContext,
    field: &dyn VoxelField,
    opts: &FitOptions,
    pose: &mut HandPose,
    coarse: bool,
) -> usize {
    let n = ctx.params.n_cols();
    let level = opts.fine_level;
    let initial: Vec<f64> = (0..n)
        .map(|c| {
            if c < ctx.params.n_joint {
                4f64.to_radians()
            } else if c < ctx.params.n_joint + 3 {
                2f64.to_radians()
            } else {
                2.0
            }
        })
        .collect();
    let mut joints: Vec<Joint> = (0..n)
        .map(|c| {
            if c >= ctx.params.n_joint && !opts.fit_wrist {
                Joint::Done
            } else {
                Joint::Active {
                    step: initial[c],
                    last_sign: 0.0,
                }
            }
        })
        .collect();
    let mut s = ctx.scratch(pose, level);
    let links = &ctx.model.point_link[level];
    let mid_links: Vec<u8> = (0..ctx.midpoints.rows)
        .map(|e| {
            ctx.model.lattice.link[ctx
                .midpoints
                .row(e)
                .next()
                .map(|(c, _)| c as usize)
                .unwrap_or(0)]
        })
        .collect();
    // Torques on every column at the current pose; None when no point needs to move.
    let torques = |pose: &HandPose, s: &mut crate::context::Scratch| -> Option<Vec<f64>> {
        ctx.pose(pose, level, s, coarse);
        let mut torque = vec![0.0; n];
        let mut any = false;
        if coarse {
            for e in 0..s.mid.len() {
                let (d, out) = field.inner(&s.mid[e]);
                if d <= 0.0 {
                    continue;
                }
                any = true;
                let ax = link_axis(s, mid_links[e] as usize);
                let f = out - ax * out.dot(&ax);
                ctx.mid_row(s, e, &f, &mut torque);
            }
        } else {
            for i in 0..s.posed.surface.len() {
                let (d, dir) = field.outer(&s.posed.surface[i]);
                if d <= 0.0 {
                    continue;
                }
                any = true;
                let ax = link_axis(s, links[i] as usize);
                let f = dir - ax * dir.dot(&ax);
                ctx.fine_row(level, s, i, &f, &mut torque);
            }
        }
        any.then_some(torque)
    };
    let mut sweeps = 0;
    // Joints turn one at a time, wrist first, then proximal to distal, each seeing the forces
    // after the previous one moved (the thesis's loop of steps 3–6 per joint).
    let order: Vec<usize> = (ctx.params.n_joint..n)
        .chain(0..ctx.params.n_joint)
        .collect();
    for _ in 0..opts.max_iterations {
        let mut moving = false;
        for &c in &order {
            let Joint::Active { step: a, last_sign } = joints[c] else {
                continue;
            };
            let Some(torque) = torques(pose, &mut s) else {
                return sweeps;
            };
            let t = torque[c];
            if t.abs() < 1e-9 {
                continue; // all its points are inside: nothing pulls it
            }
            let sign = t.signum();
            let mut a = a;
            if last_sign != 0.0 && sign != last_sign {
                if a <= initial[c] / 4.0 + 1e-12 {
                    joints[c] = Joint::Done; // oscillates at the smallest step
                    continue;
                }
                a /= 2.0;
            }
            joints[c] = Joint::Active {
                step: a,
                last_sign: sign,
            };
            let mut step = vec![0.0; n];
            step[c] = sign * a;
            apply_step(&ctx.params, &mut pose.dof, &step);
            moving = true;
            // A joint that would leave its range stops at the limit.
            for d in 0..WRIST_DOF {
                let clamped = pose.dof[d].clamp(ctx.model.ranges.min[d], ctx.model.ranges.max[d]);
                if clamped != pose.dof[d] {
                    pose.dof[d] = clamped;
                    if let Some((cc, 1.0)) = ctx.params.joint[d] {
                        joints[cc] = Joint::Done;
                    }
                }
            }
        }
        sweeps += 1;
        if !moving {
            break;
        }
    }
    sweeps
}

/// The thesis's method from `start`: coarse stage (if the method has it), then fine.
pub fn fit(
    ctx: &FitContext,
    obs: &Observation,
    opts: &FitOptions,
    start: &HandPose,
) -> (HandPose, usize) {
    let field = obs.field;
    let mut pose = *start;
    pose.clamp(&ctx.model.ranges);
    let mut it = 0;
    if opts.method.coarse() {
        it += stage(ctx, field, opts, &mut pose, true);
    }
    it += stage(ctx, field, opts, &mut pose, false);
    (pose, it)
}
