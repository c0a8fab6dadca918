//! Levenberg–Marquardt over the fitted columns (joint angles, then the wrist's rotation and
//! translation), for any objective that returns its normal equations. Joint ranges are kept by
//! clamping each step and freezing the joints that press against a limit.

use crate::context::FitContext;
use crate::kinematics::apply_step;
use handclay_geometry::hand::{HandPose, N_DOF, WRIST_DOF};
use nalgebra::{DMatrix, DVector};

/// The normal equations JᵀJ, Jᵀr of ½ Σ r² at a pose, with the cost split by term.
pub struct Normal {
    pub jtj: DMatrix<f64>,
    pub jtr: DVector<f64>,
    /// The part of `jtr` from rows added with `Accumulator::add_marked` (the two-sided
    /// objective's covered outline pixels): `jtr − jtr_marked` is the one-sided gradient.
    pub jtr_marked: DVector<f64>,
    pub terms: Vec<f64>,
    pub cost: f64,
}

/// Sums residuals into the normal equations; rows are sparse (a finger's point moves only its
/// chain's columns and the wrist's), so only their non-zero entries are multiplied.
pub struct Accumulator {
    pub jacobian: bool,
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
    jtr_marked: DVector<f64>,
    pub terms: Vec<f64>,
    nz: Vec<usize>,
}

impl Default for Accumulator {
    fn default() -> Self {
        Accumulator::new(0, 0, false)
    }
}

impl Accumulator {
    /// Zeroes it for `n` columns and `n_terms` terms, keeping its buffers.
    pub fn reset(&mut self, n: usize, n_terms: usize, jacobian: bool) {
        let m = if jacobian { n } else { 0 };
        self.jacobian = jacobian;
        if self.jtj.nrows() != m {
            self.jtj = DMatrix::zeros(m, m);
            self.jtr = DVector::zeros(m);
            self.jtr_marked = DVector::zeros(m);
        } else {
            self.jtj.fill(0.0);
            self.jtr.fill(0.0);
            self.jtr_marked.fill(0.0);
        }
        self.terms.clear();
        self.terms.resize(n_terms, 0.0);
    }

    /// Adds another accumulator's sums (same columns and terms) into this one.
    pub fn merge(&mut self, other: &Accumulator) {
        for (a, b) in self.terms.iter_mut().zip(&other.terms) {
            *a += b;
        }
        if self.jacobian && other.jacobian {
            self.jtj += &other.jtj;
            self.jtr += &other.jtr;
            self.jtr_marked += &other.jtr_marked;
        }
    }

    pub fn new(n: usize, n_terms: usize, jacobian: bool) -> Self {
        let m = if jacobian { n } else { 0 };
        Accumulator {
            jacobian,
            jtj: DMatrix::zeros(m, m),
            jtr: DVector::zeros(m),
            jtr_marked: DVector::zeros(m),
            terms: vec![0.0; n_terms],
            nz: Vec::with_capacity(n),
        }
    }

    /// Adds residual `r` with derivative row `row` (ignored without the Jacobian) to `term`.
    #[inline]
    pub fn add(&mut self, term: usize, r: f64, row: &[f64]) {
        self.terms[term] += 0.5 * r * r;
        if !self.jacobian {
            return;
        }
        self.nz.clear();
        self.nz.extend(
            row.iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(i, _)| i),
        );
        for (k, &a) in self.nz.iter().enumerate() {
            let ra = row[a];
            self.jtr[a] += ra * r;
            for &b in &self.nz[k..] {
                self.jtj[(a, b)] += ra * row[b];
            }
        }
    }

    /// As `add`, also keeping the row's share of Jᵀr apart (`Normal::jtr_marked`).
    #[inline]
    pub fn add_marked(&mut self, term: usize, r: f64, row: &[f64]) {
        self.add(term, r, row);
        if self.jacobian {
            for &a in &self.nz {
                self.jtr_marked[a] += row[a] * r;
            }
        }
    }

    /// A residual depending on one column only (priors).
    #[inline]
    pub fn add_diagonal(&mut self, term: usize, r: f64, col: usize, d: f64) {
        self.terms[term] += 0.5 * r * r;
        if self.jacobian {
            self.jtr[col] += d * r;
            self.jtj[(col, col)] += d * d;
        }
    }

    pub fn finish(mut self) -> Normal {
        let n = self.jtj.nrows();
        for a in 0..n {
            for b in 0..a {
                self.jtj[(a, b)] = self.jtj[(b, a)];
            }
        }
        let cost = self.terms.iter().sum();
        Normal {
            jtj: self.jtj,
            jtr: self.jtr,
            jtr_marked: self.jtr_marked,
            terms: self.terms,
            cost,
        }
    }
}

/// What a solver minimises.
pub trait Objective {
    /// ½ Σ r² at `pose`, with the normal equations when `jacobian` is set.
    fn evaluate(&mut self, pose: &HandPose, jacobian: bool) -> Normal;
}

/// Runs LM from `from`; returns the pose and the number of accepted steps. `fit_wrist` false
/// holds the wrist's six columns.
pub fn solve(
    ctx: &FitContext,
    obj: &mut dyn Objective,
    from: &HandPose,
    fit_wrist: bool,
    max_iterations: usize,
) -> (HandPose, usize) {
    let (p, n, _) = solve_with_objective(ctx, obj, from, fit_wrist, max_iterations);
    (p, n)
}

/// As [`solve`], also returning the objective at the result.
pub fn solve_with_objective(
    ctx: &FitContext,
    obj: &mut dyn Objective,
    from: &HandPose,
    fit_wrist: bool,
    max_iterations: usize,
) -> (HandPose, usize, Normal) {
    let n = ctx.params.n_cols();
    let ranges = &ctx.model.ranges;
    let mut pose = *from;
    pose.clamp(ranges);
    if ctx.model.coupled {
        pose.couple_dip();
    }
    let mut cur = obj.evaluate(&pose, true);
    // Damping (relative to JᵀJ's diagonal) and its growth on a rejected step (Nielsen 1999).
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut accepted = 0;
    for _ in 0..max_iterations {
        if cur.cost < 1e-12 {
            break;
        }
        let mut frozen = vec![!fit_wrist; n];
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
            let damping: Vec<f64> = (0..n).map(|c| mu * a[(c, c)].max(1e-6) + 1e-9).collect();
            for c in 0..n {
                a[(c, c)] += damping[c];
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
            // The decrease the quadratic model predicts: ½ hᵀ(μ D h − Jᵀr).
            let predicted = 0.5
                * (0..n)
                    .map(|c| step[c] * (b[c] + damping[c] * step[c]))
                    .sum::<f64>();
            let mut cand = pose;
            apply_step(&ctx.params, &mut cand.dof, step.as_slice());
            cand.clamp(ranges);
            // Probed with the Jacobian: most probes are accepted, and then it is needed.
            let probe = obj.evaluate(&cand, true);
            if probe.cost < cur.cost {
                let moved = (0..N_DOF)
                    .map(|d| (cand.dof[d] - pose.dof[d]).abs())
                    .fold(0.0, f64::max);
                let gain = cur.cost - probe.cost;
                let rho = gain / predicted.max(1e-12);
                pose = cand;
                cur = probe;
                mu = (mu * (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3))).max(1e-7);
                nu = 2.0;
                accepted += 1;
                // Converged: the step is small and bought almost nothing.
                improved = moved > 1e-3
                    && gain > 1e-4 * cur.cost
                    && !(moved < 0.2 && gain < 2e-3 * cur.cost.max(1e-9));
                break;
            }
            mu *= nu;
            nu *= 2.0;
        }
        if !improved {
            break;
        }
    }
    (pose, accepted, cur)
}
