//! Levenberg–Marquardt fit of all joint angles and the wrist.
//!
//! Residuals: for each surface point outside the outer model, its distance to the model; for each
//! lattice edge midpoint inside the inner model (coarse stage), its depth, weighted by
//! `COARSE_WEIGHT`; and a weak pull towards the starting pose so joints the voxels say nothing
//! about stay put. Derivatives are exact (kinematics.rs) given the field's directions. Joint ranges
//! are kept by clamping each step and freezing joints that press against a limit.

use crate::context::{FitContext, Scratch};
use crate::kinematics::apply_step;
use crate::{FitOptions, Observation};
use handclay_geometry::hand::{HandPose, N_DOF, WRIST_DOF};
use nalgebra::{DMatrix, DVector};

/// Weight of a midpoint's depth relative to a surface point's distance.
pub const COARSE_WEIGHT: f64 = 0.7;
/// Weight of an unexplained inner-model sample's distance to the model's volume.
pub const COVERAGE_WEIGHT: f64 = 1.0;
/// Weight of an unexplained silhouette sample (its distance in mm at the capsule's depth).
pub const SILHOUETTE_WEIGHT: f64 = 1.0;
/// Pixels a silhouette sample may lie beyond the projected capsules for free: the capsules
/// approximate the skin (palm corners, thumb web) and must not drag a correct model.
pub const SILHOUETTE_SLACK_PX: f64 = 8.0;
/// Distance (in cells, at least 4 mm) an inner sample may lie from the model for free.
pub const COVERAGE_SLACK_CELLS: f64 = 3.0;
/// mm of residual per radian of departure from the start pose (joints), and per mm (wrist).
pub const PRIOR_JOINT: f64 = 3.0;
pub const PRIOR_TRANSLATION: f64 = 0.3;
/// mm of residual per radian of wrist rotation away from the start.
pub const PRIOR_WRIST_ROTATION: f64 = 30.0;
/// Distances are capped here (mm) so a few wild points cannot dominate.
pub const CAP: f64 = 40.0;

/// The objective's parts: outer distance, coarse depth, voxel coverage, silhouette, prior.
pub const TERMS: [&str; 5] = ["outer", "coarse", "coverage", "silhouette", "prior"];

pub struct Normal {
    pub jtj: DMatrix<f64>,
    pub jtr: DVector<f64>,
    pub terms: [f64; 5],
    pub cost: f64,
}

/// Cost (½ Σ r²) at `pose`, and the normal equations when `jacobian` is set.
pub fn evaluate(
    ctx: &FitContext,
    obs: &Observation,
    opts: &FitOptions,
    start: &HandPose,
    pose: &HandPose,
    s: &mut Scratch,
    jacobian: bool,
) -> Normal {
    let field = obs.field;
    let n = ctx.params.n_cols();
    let level = opts.fine_level;
    let coarse = opts.method.coarse();
    ctx.pose(pose, level, s, coarse);
    let mut jtj = DMatrix::zeros(if jacobian { n } else { 0 }, if jacobian { n } else { 0 });
    let mut jtr = DVector::zeros(if jacobian { n } else { 0 });
    let mut terms = [0.0; 5];
    let mut row = vec![0.0; n];
    let mut add =
        |term: usize, r: f64, row: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>| {
            terms[term] += 0.5 * r * r;
            if jacobian {
                for a in 0..n {
                    if row[a] == 0.0 {
                        continue;
                    }
                    jtr[a] += row[a] * r;
                    for b in a..n {
                        jtj[(a, b)] += row[a] * row[b];
                    }
                }
            }
        };
    for i in 0..s.posed.surface.len() {
        let (d, dir) = field.outer(&s.posed.surface[i]);
        if d <= 0.0 {
            continue;
        }
        let r = d.min(CAP);
        if jacobian {
            row.iter_mut().for_each(|v| *v = 0.0);
            // r falls as the point moves along dir: ∂r/∂θ = −dir · ∂d/∂θ.
            ctx.fine_row(level, s, i, &(-dir), &mut row);
        }
        add(0, r, &row, &mut jtj, &mut jtr);
    }
    if coarse {
        for e in 0..s.mid.len() {
            let (d, out) = field.inner(&s.mid[e]);
            if d <= 0.0 {
                continue;
            }
            if jacobian {
                row.iter_mut().for_each(|v| *v = 0.0);
                ctx.mid_row(s, e, &(-out * COARSE_WEIGHT), &mut row);
            }
            add(1, COARSE_WEIGHT * d.min(CAP), &row, &mut jtj, &mut jtr);
        }
    }
    if opts.coverage {
        let mut crow = vec![0.0; n];
        let explained_by = &mut s.explained_by;
        crate::coverage::accumulate(
            ctx,
            &ctx.volume,
            &s.posed.skeleton,
            field.inner_samples(),
            explained_by,
            COVERAGE_WEIGHT,
            (COVERAGE_SLACK_CELLS * field.cell()).max(4.0),
            jacobian,
            &mut crow,
            |r, row| add(2, r, row, &mut jtj, &mut jtr),
        );
    }
    if let (true, Some(sil)) = (opts.silhouette, obs.silhouettes) {
        let mut crow = vec![0.0; n];
        crate::silhouette::accumulate(
            ctx,
            &s.posed.skeleton,
            sil,
            SILHOUETTE_WEIGHT,
            SILHOUETTE_SLACK_PX,
            jacobian,
            &mut crow,
            |r, row| add(3, r, row, &mut jtj, &mut jtr),
        );
    }
    let mut cost = 0.0;
    // Prior towards the start.
    for d in 0..WRIST_DOF {
        if let Some((c, 1.0)) = ctx.params.joint[d] {
            let r = PRIOR_JOINT * (pose.dof[d] - start.dof[d]).to_radians();
            cost += 0.5 * r * r;
            if jacobian {
                jtr[c] += PRIOR_JOINT * r;
                jtj[(c, c)] += PRIOR_JOINT * PRIOR_JOINT;
            }
        }
    }
    // The wrist's rotation prior is on the angle between the two rotations, as 3 small-angle
    // components about world axes (the columns' parameterisation).
    {
        let ws = handclay_geometry::hand::skeleton::wrist_frame(
            start.dof[25],
            start.dof[26],
            start.dof[27],
            [0.0; 3],
        );
        let wp = handclay_geometry::hand::skeleton::wrist_frame(
            pose.dof[25],
            pose.dof[26],
            pose.dof[27],
            [0.0; 3],
        );
        let rel = nalgebra::Rotation3::from_matrix_unchecked(wp.r * ws.r.transpose());
        let v = rel.scaled_axis();
        for k in 0..3 {
            let r = PRIOR_WRIST_ROTATION * v[k];
            cost += 0.5 * r * r;
            if jacobian {
                let c = ctx.params.n_joint + k;
                jtr[c] += PRIOR_WRIST_ROTATION * r;
                jtj[(c, c)] += PRIOR_WRIST_ROTATION * PRIOR_WRIST_ROTATION;
            }
        }
    }
    for k in 0..3 {
        let r = PRIOR_TRANSLATION * (pose.dof[28 + k] - start.dof[28 + k]);
        cost += 0.5 * r * r;
        if jacobian {
            let c = ctx.params.n_joint + 3 + k;
            jtr[c] += PRIOR_TRANSLATION * r;
            jtj[(c, c)] += PRIOR_TRANSLATION * PRIOR_TRANSLATION;
        }
    }
    if jacobian {
        for a in 0..n {
            for b in 0..a {
                jtj[(a, b)] = jtj[(b, a)];
            }
        }
    }
    terms[4] = cost;
    let cost = terms.iter().sum();
    Normal {
        jtj,
        jtr,
        terms,
        cost,
    }
}

/// Runs LM from `start`; returns the pose and the number of accepted steps. With the wrist free,
/// the joints are fitted first with the wrist held: otherwise a finger's pull is often answered
/// by turning the whole hand (the wrist has the longest lever), which then traps every finger.
pub fn fit(
    ctx: &FitContext,
    obs: &Observation,
    opts: &FitOptions,
    start: &HandPose,
) -> (HandPose, usize) {
    if !opts.fit_wrist || !opts.hold_wrist_first {
        return fit_stage(ctx, obs, opts, start, start);
    }
    let held = FitOptions {
        fit_wrist: false,
        ..opts.clone()
    };
    let (p, a) = fit_stage(ctx, obs, &held, start, start);
    let (q, b) = fit_stage(ctx, obs, opts, start, &p);
    (q, a + b)
}

/// One LM run from `from`, with the prior towards `start`.
fn fit_stage(
    ctx: &FitContext,
    obs: &Observation,
    opts: &FitOptions,
    start: &HandPose,
    from: &HandPose,
) -> (HandPose, usize) {
    let n = ctx.params.n_cols();
    let ranges = &ctx.model.ranges;
    let mut pose = *from;
    pose.clamp(ranges);
    let mut s = ctx.scratch(&pose, opts.fine_level);
    let mut cur = evaluate(ctx, obs, opts, start, &pose, &mut s, true);
    let mut mu = 1e-3;
    let mut accepted = 0;
    for _ in 0..opts.max_iterations {
        if cur.cost < 1e-12 {
            break;
        }
        // Joints pressing against a range limit are frozen for this step.
        let mut frozen = vec![!opts.fit_wrist; n];
        for f in frozen.iter_mut().take(ctx.params.n_joint) {
            *f = false;
        }
        for d in 0..WRIST_DOF {
            if let Some((c, 1.0)) = ctx.params.joint[d] {
                let at_min = pose.dof[d] <= ranges.min[d] + 1e-9;
                let at_max = pose.dof[d] >= ranges.max[d] - 1e-9;
                // The descent direction is −Jᵀr.
                if (at_min && cur.jtr[c] > 0.0) || (at_max && cur.jtr[c] < 0.0) {
                    frozen[c] = true;
                }
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = cur.jtj.clone();
            let mut b = -cur.jtr.clone();
            for c in 0..n {
                a[(c, c)] += mu * a[(c, c)].max(1e-6) + 1e-9;
                if frozen[c] {
                    for k in 0..n {
                        a[(c, k)] = 0.0;
                        a[(k, c)] = 0.0;
                    }
                    a[(c, c)] = 1.0;
                    b[c] = 0.0;
                }
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&b)) else {
                mu *= 10.0;
                continue;
            };
            if !step.iter().all(|v| v.is_finite()) {
                mu *= 10.0;
                continue;
            }
            let mut cand = pose;
            apply_step(&ctx.params, &mut cand.dof, step.as_slice());
            cand.clamp(ranges);
            let probe = evaluate(ctx, obs, opts, start, &cand, &mut s, false);
            if probe.cost < cur.cost {
                let next = evaluate(ctx, obs, opts, start, &cand, &mut s, true);
                let moved = (0..N_DOF)
                    .map(|d| (cand.dof[d] - pose.dof[d]).abs())
                    .fold(0.0, f64::max);
                pose = cand;
                cur = next;
                mu = (mu / 3.0).max(1e-7);
                accepted += 1;
                improved = moved > 1e-3;
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (pose, accepted)
}
