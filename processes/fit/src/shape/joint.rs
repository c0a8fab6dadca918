//! One hand shape and one pose per frame, fitted together by Levenberg–Marquardt.
//!
//! The objective is κ Σ_f cost_f(shape, pose_f) + ½ (s − μ)ᵀ Λ (s − μ): every frame's
//! silhouette objective (`SilhouetteCost` at the exact settings, each frame's prior towards
//! its own first pose) and a Gaussian belief about the shape. Its normal equations are block
//! arrow-shaped — each pose couples only to the shape — so every step eliminates the poses
//! frame by frame (Schur complement), solves the 31 × 31 shape system, and back-substitutes
//! each pose's step: the cost grows with the frames, not with their square.

use super::evidence::{frozen_columns, kappa, reduce, Reduced, ShapeBelief};
use crate::context::{FitContext, Points};
use crate::kinematics::apply_step;
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::{Settings, SilhouetteCost};
use crate::solver::{Normal, Objective};
use handclay_geometry::hand::shape::{self, Shape, N_SHAPE};
use handclay_geometry::hand::HandPose;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// One frame of a joint fit.
#[derive(Clone)]
pub struct JointFrame<'a> {
    pub silhouettes: &'a Silhouettes,
    pub pose: HandPose,
    /// The pose prior's reference (the frame's first pose: a finger no view sees stays there).
    pub reference: HandPose,
}

#[derive(Clone, Debug)]
pub struct JointOptions {
    /// LM steps at most.
    pub iterations: usize,
    /// The shape parameters fitted; the others keep the start's values.
    pub free: [bool; N_SHAPE],
    pub settings: Settings,
}

impl Default for JointOptions {
    fn default() -> Self {
        JointOptions {
            iterations: 30,
            free: [true; N_SHAPE],
            settings: Settings::FINE,
        }
    }
}

#[derive(Clone, Debug)]
pub struct JointResult {
    pub shape: Shape,
    pub poses: Vec<HandPose>,
    /// Each frame's silhouette objective at the result (mm²).
    pub costs: Vec<f64>,
    /// The whole objective (κ-weighted costs and the prior) at the start and the result.
    pub start_objective: f64,
    pub objective: f64,
    /// The data's information about the shape at the result, Σ_f κ H̃_f (the prior not
    /// included; undamped).
    pub data_info: DMatrix<f64>,
    /// Accepted LM steps.
    pub iterations: usize,
}

/// The context of shape `s` (relative to `template`'s base hand).
pub fn context_at(template: &FitContext, s: &Shape) -> FitContext<'static> {
    let base = &template
        .shape
        .as_ref()
        .expect("a joint fit needs shape derivatives")
        .base;
    let model = template.model.with_spec(shape::apply(base, s));
    template.with_shaped_model(model, Some(*s))
}

struct Evaluated {
    ctx: FitContext<'static>,
    normals: Vec<Normal>,
    objective: f64,
}

fn evaluate(
    template: &FitContext,
    frames: &[JointFrame],
    poses: &[HandPose],
    s: &Shape,
    belief: &ShapeBelief,
    settings: Settings,
) -> Evaluated {
    let ctx = context_at(template, s);
    let normals: Vec<Normal> = frames
        .par_iter()
        .zip(poses.par_iter())
        .map(|(f, p)| {
            let mut c = SilhouetteCost::shaped(&ctx, f.silhouettes, settings, &f.reference);
            c.evaluate(p, true)
        })
        .collect();
    let objective = kappa() * normals.iter().map(|n| n.cost).sum::<f64>() + prior_cost(s, belief);
    Evaluated {
        ctx,
        normals,
        objective,
    }
}

/// ½ (s − μ)ᵀ Λ (s − μ).
pub fn prior_cost(s: &Shape, belief: &ShapeBelief) -> f64 {
    let d = DVector::from_iterator(N_SHAPE, (0..N_SHAPE).map(|j| s.0[j] - belief.mean.0[j]));
    0.5 * d.dot(&(&belief.info * &d))
}

/// Damped steps tried per iteration before the fit stops (mu ×4 after each worse probe).
const MAX_PROBES: usize = 16;

/// Fits the shape and every frame's pose from `start` (see the module's doc). `template` is a
/// context with shape derivatives whose base hand the shapes are relative to.
pub fn solve(
    template: &FitContext,
    frames: &[JointFrame],
    start: Shape,
    belief: &ShapeBelief,
    opts: &JointOptions,
) -> JointResult {
    let n_pose = template.params.n_cols();
    let k = kappa();
    let mut s = start;
    let mut poses: Vec<HandPose> = frames.iter().map(|f| f.pose).collect();
    let mut cur = evaluate(template, frames, &poses, &s, belief, opts.settings);
    let start_objective = cur.objective;
    let mut mu = 1e-3;
    let mut accepted = 0;
    for _ in 0..opts.iterations {
        let mut improved = false;
        // Up to mu ≈ 1e6: where a keyframe is cut from its arm the objective is rough, and the
        // rig's batches stopped at once in about one of three (0 steps from mu = 1e-3 … 16,
        // every probe worse by 10–400 %: the wrist's rotation over-stepped) — a shape stuck
        // at its bootstrap's 3.5 % too large. A descent step was then found at mu 1e-3 … 1e3.
        for _ in 0..MAX_PROBES {
            let Some((ds, steps)) = step(&cur, &poses, &s, belief, opts, n_pose, mu) else {
                mu *= 10.0;
                continue;
            };
            let cand_s = Shape(std::array::from_fn(|j| s.0[j] + ds[j]));
            let cand_poses: Vec<HandPose> = poses
                .iter()
                .zip(&steps)
                .map(|(p, dp)| {
                    let mut q = *p;
                    apply_step(&cur.ctx.params, &mut q.dof, dp.as_slice());
                    q.clamp(&cur.ctx.model.ranges);
                    if cur.ctx.model.coupled {
                        q.couple_dip();
                    }
                    q
                })
                .collect();
            if !cand_s.is_finite()
                || cand_poses
                    .iter()
                    .any(|p| !p.dof.iter().all(|v| v.is_finite()))
            {
                mu *= 10.0;
                continue;
            }
            let probe = evaluate(
                template,
                frames,
                &cand_poses,
                &cand_s,
                belief,
                opts.settings,
            );
            if probe.objective < cur.objective {
                let gain = cur.objective - probe.objective;
                let moved = ds.amax();
                improved = gain > 1e-5 * cur.objective.max(1e-9) || moved > 1e-4;
                s = cand_s;
                poses = cand_poses;
                cur = probe;
                mu = (mu / 3.0).max(1e-7);
                accepted += 1;
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let evidence = if opts.settings.cover == Points::Skin2 {
        Settings::SHAPE_INFORMATION
    } else {
        Settings::EVIDENCE
    };
    let data_info = data_information(&cur.ctx, frames, &poses, n_pose, evidence) * k;
    JointResult {
        shape: s,
        costs: cur.normals.iter().map(|n| n.cost).collect(),
        poses,
        start_objective,
        objective: cur.objective,
        data_info,
        iterations: accepted,
    }
}

/// The damped step: the shape's, and each frame's pose step.
fn step(
    cur: &Evaluated,
    poses: &[HandPose],
    s: &Shape,
    belief: &ShapeBelief,
    opts: &JointOptions,
    n_pose: usize,
    mu: f64,
) -> Option<(DVector<f64>, Vec<DVector<f64>>)> {
    let k = kappa();
    let reduced: Vec<Reduced> = cur
        .normals
        .iter()
        .zip(poses)
        .map(|(n, p)| {
            let frozen = frozen_columns(&cur.ctx, p, n);
            reduce(n, n_pose, mu, &frozen)
        })
        .collect::<Option<Vec<_>>>()?;
    let offset = DVector::from_iterator(N_SHAPE, (0..N_SHAPE).map(|j| s.0[j] - belief.mean.0[j]));
    let mut h = belief.info.clone();
    let mut g = &belief.info * offset;
    for (r, n) in reduced.iter().zip(&cur.normals) {
        h += &r.h * k;
        g += &r.g * k;
        // The shape block's own damping (the pose block's is inside `reduce`).
        for j in 0..N_SHAPE {
            h[(j, j)] += mu * k * n.jtj[(n_pose + j, n_pose + j)];
        }
    }
    for j in 0..N_SHAPE {
        if !opts.free[j] {
            h.row_mut(j).fill(0.0);
            h.column_mut(j).fill(0.0);
            h[(j, j)] = 1.0;
            g[j] = 0.0;
        }
    }
    let ds = h.cholesky()?.solve(&(-g));
    let steps = reduced
        .iter()
        .map(|r| -(&r.a_inv_g + &r.a_inv_b * &ds))
        .collect();
    Some((ds, steps))
}

/// Σ_f H̃_f of the two-sided objective (`Settings::EVIDENCE`: the one-sided one has no rows
/// left at a perfect fit) at `poses`, undamped.
pub fn data_information(
    ctx: &FitContext,
    frames: &[JointFrame],
    poses: &[HandPose],
    n_pose: usize,
    settings: Settings,
) -> DMatrix<f64> {
    let parts: Vec<Option<Reduced>> = frames
        .par_iter()
        .zip(poses.par_iter())
        .map(|(f, p)| {
            let mut c = SilhouetteCost::shaped(ctx, f.silhouettes, settings, p);
            let n = c.evaluate(p, true);
            let frozen = frozen_columns(ctx, p, &n);
            reduce(&n, n_pose, 0.0, &frozen)
        })
        .collect();
    let mut h = DMatrix::zeros(N_SHAPE, N_SHAPE);
    for r in parts.into_iter().flatten() {
        h += r.h;
    }
    h
}
