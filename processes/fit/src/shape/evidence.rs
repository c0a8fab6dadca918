//! What one frame says about the hand's shape, at a fitted pose.
//!
//! The silhouette objective is evaluated once more at the fitted pose, differentiated by pose
//! and shape together; the pose is eliminated (Schur complement), leaving the normal equations
//! of the shape alone with the pose refitted to every shape — how much, and in which
//! directions, another hand would explain these silhouettes better. Two uses:
//! - the model-mismatch test: the step this frame asks for against the current belief
//!   (prior, or the calibration so far), pose refitted, moves the joints by `shift_mm` on
//!   average; a fit whose joints would move by more than `MISMATCH_SHIFT_MM` for a plausible
//!   hand is not trusted (`Lost::ModelMismatch`): its pose is as wrong as its hand is;
//! - the online calibration accumulates the evidence (`online`).

use crate::context::FitContext;
use crate::kinematics::apply_step;
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::{Settings, SilhouetteCost};
use crate::solver::{Normal, Objective};
use handclay_geometry::hand::shape::{self, prior_sigma, Shape, N_SHAPE};
use handclay_geometry::hand::{HandPose, N_KEYPOINTS, WRIST_DOF};
use nalgebra::{DMatrix, DVector};

/// The objective (½ Σ r², mm²) is taken as the negative log-likelihood of residuals of this
/// spread: the residuals of neighbouring outline pixels are far from independent, so this is
/// wider than any one pixel's error. It weighs the silhouettes against the shape's prior and
/// scales the uncertainties reported.
pub const RESIDUAL_SIGMA_MM: f64 = 2.0;

/// Mean keypoint shift (mm) above which a fit is not trusted for the hand's shape: a plausible
/// other hand, with the pose refitted, would put the joints this far from where they are.
/// Measured (`eval random`, 4 runs of 40 fits, with 1 px silhouette noise and 0.5 px of
/// calibration error among them): the shipped hand's own fits shift at most 0.87 mm (p95
/// 0.5–0.7); other hands' fits 3–8 mm off shift 1.4–3.6 mm.
pub const MISMATCH_SHIFT_MM: f64 = 1.2;

/// Data weight against the prior: 1/σ².
pub fn kappa() -> f64 {
    1.0 / (RESIDUAL_SIGMA_MM * RESIDUAL_SIGMA_MM)
}

/// A Gaussian belief about the shape (relative to the context's base hand): mean and
/// information (inverse covariance).
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeBelief {
    pub mean: Shape,
    pub info: DMatrix<f64>,
}

impl ShapeBelief {
    /// The anthropometric prior (`shape::prior_sigma`) about the base hand.
    pub fn prior() -> Self {
        let s = prior_sigma();
        ShapeBelief {
            mean: Shape::default(),
            info: DMatrix::from_diagonal(&DVector::from_iterator(
                N_SHAPE,
                s.iter().map(|v| 1.0 / (v * v)),
            )),
        }
    }

    /// Standard deviation of each parameter (log units, mm for the CM offsets).
    pub fn sigma(&self) -> [f64; N_SHAPE] {
        let cov = covariance(&self.info);
        std::array::from_fn(|j| cov[(j, j)].max(0.0).sqrt())
    }
}

/// The inverse of an information matrix (symmetric positive definite; a pseudo-inverse
/// fallback keeps a degenerate one finite).
pub fn covariance(info: &DMatrix<f64>) -> DMatrix<f64> {
    match info.clone().cholesky() {
        Some(c) => c.inverse(),
        None => info
            .clone()
            .pseudo_inverse(1e-12)
            .unwrap_or_else(|_| DMatrix::zeros(info.nrows(), info.ncols())),
    }
}

/// A shaped objective's normal equations with the pose eliminated.
#[derive(Clone, Debug)]
pub struct Reduced {
    /// Shape-only normal equations: C − Bᵀ A⁻¹ B and g_s − Bᵀ A⁻¹ g_p.
    pub h: DMatrix<f64>,
    pub g: DVector<f64>,
    /// A⁻¹ B and A⁻¹ g_p, for the pose's part of a step: Δp = −(A⁻¹ g_p + A⁻¹ B Δs).
    pub a_inv_b: DMatrix<f64>,
    pub a_inv_g: DVector<f64>,
}

/// Eliminates the first `n_pose` columns of a shaped normal (pose, then shape). `damping`
/// is added to the pose block's diagonal relative to itself (LM), `frozen` pose columns are
/// held (a joint pressing on its range).
pub fn reduce(n: &Normal, n_pose: usize, damping: f64, frozen: &[bool]) -> Option<Reduced> {
    let total = n.jtj.nrows();
    let ns = total - n_pose;
    let mut a = n.jtj.view((0, 0), (n_pose, n_pose)).into_owned();
    let mut b = n.jtj.view((0, n_pose), (n_pose, ns)).into_owned();
    let c = n.jtj.view((n_pose, n_pose), (ns, ns)).into_owned();
    let mut gp = n.jtr.rows(0, n_pose).into_owned();
    let gs = n.jtr.rows(n_pose, ns).into_owned();
    let scale = (0..n_pose).map(|i| a[(i, i)]).fold(0.0, f64::max).max(1e-9);
    for i in 0..n_pose {
        a[(i, i)] += damping * a[(i, i)] + 1e-9 * scale;
        if frozen.get(i).copied().unwrap_or(false) {
            for k in 0..n_pose {
                a[(i, k)] = 0.0;
                a[(k, i)] = 0.0;
            }
            a[(i, i)] = 1.0;
            b.row_mut(i).fill(0.0);
            gp[i] = 0.0;
        }
    }
    let ch = a.cholesky()?;
    let a_inv_b = ch.solve(&b);
    let a_inv_g = ch.solve(&gp);
    let h = &c - b.transpose() * &a_inv_b;
    let g = &gs - b.transpose() * &a_inv_g;
    let h = (&h + h.transpose()) * 0.5;
    Some(Reduced {
        h,
        g,
        a_inv_b,
        a_inv_g,
    })
}

/// What one frame says about the shape at `pose` (see the module's doc).
#[derive(Clone, Debug)]
pub struct ShapeEvidence {
    /// The pose-eliminated normal equations (objective units: mm²), at the context's shape:
    /// the two-sided information, and the one-sided objective's gradient.
    pub h: DMatrix<f64>,
    pub g: DVector<f64>,
    /// The objective at the pose.
    pub cost: f64,
    /// The shape at which it was taken (relative to the context's base hand).
    pub at: Shape,
    /// The step this frame asks for against the belief it was judged with.
    pub step: Shape,
    /// Mean keypoint shift (mm) of that step, the pose refitted with it (beside the pose
    /// refitted with the hand as it is).
    pub shift_mm: f64,
}

/// The two-sided objective (`Settings::EVIDENCE`) at `pose`, prior towards `pose` itself:
/// its normal equations over pose then shape columns. None without shape derivatives.
pub fn shaped_normal(ctx: &FitContext, sil: &Silhouettes, pose: &HandPose) -> Option<Normal> {
    ctx.shape.as_ref()?;
    let mut cost = SilhouetteCost::shaped(ctx, sil, Settings::SHAPE_EVIDENCE, pose);
    Some(cost.evaluate(pose, true))
}

/// A frame whose every view shows the whole hand and nothing else: no silhouette reaches its
/// image's edge, none has a region marked unknown (a forearm cut off at the wrist). Such a
/// frame teaches every parameter; one cut from an arm ([`shows_hand_cut_from_arm`]) all but
/// the palm's length (the sliver of arm a cut plane leaves reads as a longer palm), and any
/// other (what a view cannot see shapes the outline) nothing.
pub fn shows_whole_hand(sil: &Silhouettes) -> bool {
    sil.views
        .iter()
        .all(|v| !v.at_border && v.unknown.is_empty())
}

/// A frame whose views show the whole hand but for a forearm cut off at the wrist: every view
/// either whole, or reaching its edge with a region marked unknown (the arm), and at least one
/// such. The test runs on it, it becomes a keyframe and it bootstraps a shape with the palm's
/// length held (`evidence`, `online`).
pub fn shows_hand_cut_from_arm(sil: &Silhouettes) -> bool {
    sil.views.iter().any(|v| !v.unknown.is_empty())
        && sil
            .views
            .iter()
            .all(|v| !v.at_border || !v.unknown.is_empty())
}

/// The frame's evidence at `pose` and the step it asks for against `belief`. None without
/// shape derivatives, when the pose's system is degenerate, or when a silhouette reaches its
/// image's edge other than by an arm cut off: what the view cannot see of the hand then shapes
/// the outline, and no hand would explain it (a hand leaving the views was judged a mismatch).
/// With an arm cut off the step holds the palm's length.
pub fn evidence(
    ctx: &FitContext,
    sil: &Silhouettes,
    pose: &HandPose,
    belief: &ShapeBelief,
) -> Option<ShapeEvidence> {
    let sh = ctx.shape.as_ref()?;
    let armed = !shows_whole_hand(sil);
    if armed && !shows_hand_cut_from_arm(sil) {
        return None;
    }
    let mut n = shaped_normal(ctx, sil, pose)?;
    let n_pose = ctx.params.n_cols();
    let frozen = frozen_columns(ctx, pose, &n);
    // The test reads the signed residuals (the most the silhouettes say about where the skin
    // should be); what is learnt reads the one-sided gradient, which is unbiased.
    let r = reduce(&n, n_pose, 0.0, &frozen)?;
    n.jtr -= &n.jtr_marked;
    let unbiased = reduce(&n, n_pose, 0.0, &frozen)?;
    let k = kappa();
    let offset = DVector::from_iterator(
        N_SHAPE,
        (0..N_SHAPE).map(|j| sh.shape.0[j] - belief.mean.0[j]),
    );
    let mut lhs = &r.h * k + &belief.info;
    if armed {
        // Where the palm ends is where the arm was cut: a longer palm is the sliver of arm
        // the cut leaves, not evidence of another hand.
        lhs[(shape::PALM_LENGTH, shape::PALM_LENGTH)] += 1e12;
    }
    let rhs = -(&r.g * k + &belief.info * offset);
    let ds = lhs.cholesky()?.solve(&rhs);
    let step = Shape(std::array::from_fn(|j| ds[j]));
    let shift_mm = keypoint_shift(ctx, pose, &r, &ds);
    Some(ShapeEvidence {
        h: r.h,
        g: unbiased.g,
        cost: n.cost,
        at: sh.shape,
        step,
        shift_mm,
    })
}

/// Joint columns pressing against their range (held in a step, as the solver holds them).
pub fn frozen_columns(ctx: &FitContext, pose: &HandPose, n: &Normal) -> Vec<bool> {
    let ranges = &ctx.model.ranges;
    let mut frozen = vec![false; ctx.params.n_cols()];
    for d in 0..WRIST_DOF {
        if let Some((c, 1.0)) = ctx.params.joint[d] {
            let at_min = pose.dof[d] <= ranges.min[d] + 1e-9;
            let at_max = pose.dof[d] >= ranges.max[d] - 1e-9;
            if (at_min && n.jtr[c] > 0.0) || (at_max && n.jtr[c] < 0.0) {
                frozen[c] = true;
            }
        }
    }
    frozen
}

/// Mean keypoint distance between the hand as it is with the pose refitted alone
/// (Δp = −A⁻¹ g_p) and the hand changed by `ds` with the pose refitted with it.
fn keypoint_shift(ctx: &FitContext, pose: &HandPose, r: &Reduced, ds: &DVector<f64>) -> f64 {
    let Some(sh) = &ctx.shape else { return 0.0 };
    let params = &ctx.params;
    let step_pose = |dp: DVector<f64>| {
        let mut p = *pose;
        apply_step(params, &mut p.dof, dp.as_slice());
        p.clamp(&ctx.model.ranges);
        if ctx.model.coupled {
            p.couple_dip();
        }
        p
    };
    let alone = step_pose(-&r.a_inv_g);
    let with = step_pose(-(&r.a_inv_g + &r.a_inv_b * ds));
    let changed = Shape(std::array::from_fn(|j| sh.shape.0[j] + ds[j]));
    let spec = shape::apply(&sh.base, &changed);
    let a = ctx.model.skeleton.pose(&alone.dof).keypoints;
    let b = shape::keypoints(&spec, &with.dof);
    a.iter().zip(&b).map(|(p, q)| (p - q).norm()).sum::<f64>() / N_KEYPOINTS as f64
}
