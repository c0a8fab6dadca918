//! Fitting with nothing known: a search over wrist hypotheses, each completed by the finger
//! search (fingers.rs) and refined by LM, the best by the silhouette objective winning.
//!
//! 1. Wrist orientations: a grid over the workspace's rotations and the voxel model's principal
//!    axes (§3.5.3's idea, turned about each axis, since bent fingers tilt the axes).
//! 2. For each, the palm's position: the box of the palm placed where it holds the most of the
//!    inner voxel model (one 3-D prefix sum over a grid of offsets).
//! 3. The hypotheses ranked by what the palm explains of the silhouettes; the best dozen get
//!    the coarse finger search and are ranked again by what the whole hand explains; the best
//!    few get the full finger search, LM on the coarse and then the exact objective, and the
//!    lowest objective wins. Hypotheses run in parallel (rayon).

use crate::context::FitContext;
use crate::fingers::FingerSearch;
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::{Settings, SilhouetteCost};
use crate::solver::{solve, Objective};
use crate::VoxelField;
use handclay_geometry::hand::skeleton::wrist_frame;
use handclay_geometry::hand::HandPose;
use handclay_geometry::Point;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;

/// How much searching to do.
#[derive(Clone, Copy, Debug)]
pub struct SearchBudget {
    /// Wrist hypotheses given the coarse finger search.
    pub hypotheses: usize,
    /// Of those, how many get the full finger search and LM.
    pub finalists: usize,
    /// LM iterations of each stage of a finalist's fit.
    pub final_iterations: usize,
    /// Rounds of further search while the best disagrees with the silhouettes.
    pub retries: usize,
}

impl Default for SearchBudget {
    fn default() -> Self {
        SearchBudget {
            hypotheses: 32,
            finalists: 2,
            final_iterations: 20,
            retries: 2,
        }
    }
}

/// Half-range (degrees) of the orientation grid about home, and its step.
const GRID_DEG: f64 = 45.0;
const GRID_STEP_DEG: f64 = 15.0;
/// Offsets (mm) of the palm's placement searched about the voxels' centroid, and the step.
const OFFSET_MM: f64 = 45.0;
const OFFSET_STEP: f64 = 5.0;

/// Principal axes (columns, by decreasing variance) of a covariance matrix.
fn principal_axes(cov: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    Matrix3::from_columns(&[
        eig.eigenvectors.column(idx[0]).into_owned(),
        eig.eigenvectors.column(idx[1]).into_owned(),
        eig.eigenvectors.column(idx[2]).into_owned(),
    ])
}

/// Rolls (degrees) about the fingers' axis beyond the home grid, each with `ROLL_TILTS_DEG`
/// of flexion and deviation: a palm turned sideways, up, or anywhere between.
const ROLLS_DEG: [f64; 9] = [
    60.0, 90.0, 120.0, 150.0, 180.0, -150.0, -120.0, -90.0, -60.0,
];
const ROLL_TILTS_DEG: [f64; 3] = [-30.0, 0.0, 30.0];
/// Rolls of the principal-axis frames (degrees, 30° apart round the whole turn).
const AXIS_ROLL_STEP_DEG: f64 = 30.0;

/// Wrist orientations to try: the grid about home, a coarser one over every roll of the palm
/// about the fingers' axis, and the voxel model's principal axes — the long axis either way,
/// rolled round the whole turn, tilted about the other two.
fn orientations(field: &dyn VoxelField) -> Vec<Matrix3<f64>> {
    let mut out = Vec::new();
    let n = (2.0 * GRID_DEG / GRID_STEP_DEG).round() as i32;
    let g: Vec<f64> = (0..=n)
        .map(|k| -GRID_DEG + k as f64 * GRID_STEP_DEG)
        .collect();
    for &rx in &g {
        for &ry in &g {
            for &rz in &g {
                out.push(wrist_frame(rx, ry, rz, [0.0; 3]).r);
            }
        }
    }
    for &rx in &ROLLS_DEG {
        for &ry in &ROLL_TILTS_DEG {
            for &rz in &ROLL_TILTS_DEG {
                out.push(wrist_frame(rx, ry, rz, [0.0; 3]).r);
            }
        }
    }
    if let Some(cov) = field.inner_covariance() {
        let a = principal_axes(&cov);
        // Every roll of either direction of the long axis (the home-up frames below are two
        // of these, kept with their tilts).
        let x0: Vector3<f64> = a.column(0).into_owned();
        for sign in [1.0, -1.0] {
            let x = x0 * sign;
            let z0: Vector3<f64> = a.column(2).into_owned();
            let y = z0.cross(&x).normalize();
            let z = x.cross(&y);
            let base = Matrix3::from_columns(&[x, y, z]);
            let n = (360.0 / AXIS_ROLL_STEP_DEG).round() as i32;
            for k in 0..n {
                let roll = k as f64 * AXIS_ROLL_STEP_DEG;
                out.push(base * Rotation3::new(Vector3::x() * roll.to_radians()).into_inner());
            }
        }
        let mut x: Vector3<f64> = a.column(0).into_owned();
        let mut z: Vector3<f64> = a.column(2).into_owned();
        // Fingers towards +x and the back of the hand up (the workspace's home), within it.
        if x.x < 0.0 {
            x = -x;
        }
        if z.z < 0.0 {
            z = -z;
        }
        let y = z.cross(&x).normalize();
        let z = x.cross(&y);
        let base = Matrix3::from_columns(&[x, y, z]);
        for (axis, deg) in [
            (Vector3::x(), 0.0f64),
            (Vector3::x(), 25.0),
            (Vector3::x(), -25.0),
            (Vector3::y(), 25.0),
            (Vector3::y(), -25.0),
            (Vector3::z(), 25.0),
            (Vector3::z(), -25.0),
        ] {
            let r = Rotation3::new(axis * deg.to_radians()).into_inner();
            out.push(base * r);
        }
    }
    out
}

/// The wrist translation that puts the palm's box over the most inner-voxel samples, for
/// orientation `r`; returns (translation, samples held).
fn place_palm(
    ctx: &FitContext,
    field: &dyn VoxelField,
    r: &Matrix3<f64>,
) -> Option<(Point, usize)> {
    let (c, _) = field.inner_centroid()?;
    let samples = field.inner_samples();
    if samples.is_empty() {
        return None;
    }
    let (lo, hi) = ctx.volume.palm;
    // τ: the wrist's offset from the centroid in the hand frame. A sample q (hand frame, from
    // the centroid) is in the box iff q − hi ≤ τ ≤ q − lo.
    let tau0 = -(lo + hi) / 2.0;
    let n = (2.0 * OFFSET_MM / OFFSET_STEP) as i64 + 1;
    let idx = |v: f64, k: usize| ((v - (tau0[k] - OFFSET_MM)) / OFFSET_STEP).ceil() as i64;
    let dim = (n + 1) as usize;
    let mut diff = vec![0i32; dim * dim * dim];
    let at = |x: i64, y: i64, z: i64| (x as usize * dim + y as usize) * dim + z as usize;
    for p in samples {
        let q = r.transpose() * (p - c);
        let (a, b) = (q - hi, q - lo);
        let mut lo_i = [0i64; 3];
        let mut hi_i = [0i64; 3];
        let mut empty = false;
        for k in 0..3 {
            lo_i[k] = idx(a[k], k).max(0);
            // Last grid index with τ ≤ b.
            hi_i[k] = (((b[k] - (tau0[k] - OFFSET_MM)) / OFFSET_STEP).floor() as i64).min(n - 1);
            if lo_i[k] > hi_i[k] {
                empty = true;
            }
        }
        if empty {
            continue;
        }
        // +1 over the box lo..=hi in a 3-D difference array.
        for (dx, x) in [(1, lo_i[0]), (-1, hi_i[0] + 1)] {
            for (dy, y) in [(1, lo_i[1]), (-1, hi_i[1] + 1)] {
                for (dz, z) in [(1, lo_i[2]), (-1, hi_i[2] + 1)] {
                    diff[at(x, y, z)] += dx * dy * dz;
                }
            }
        }
    }
    // Prefix sums along each axis turn the differences into counts.
    for x in 0..dim {
        for y in 0..dim {
            for z in 1..dim {
                diff[(x * dim + y) * dim + z] += diff[(x * dim + y) * dim + z - 1];
            }
        }
    }
    for x in 0..dim {
        for z in 0..dim {
            for y in 1..dim {
                diff[(x * dim + y) * dim + z] += diff[(x * dim + y - 1) * dim + z];
            }
        }
    }
    for y in 0..dim {
        for z in 0..dim {
            for x in 1..dim {
                diff[(x * dim + y) * dim + z] += diff[((x - 1) * dim + y) * dim + z];
            }
        }
    }
    let mut best = (0i32, f64::MAX, [0i64; 3]);
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                let v = diff[at(x, y, z)];
                // Ties: nearest the centred placement.
                let d = ((x - n / 2).pow(2) + (y - n / 2).pow(2) + (z - n / 2).pow(2)) as f64;
                if v > best.0 || (v == best.0 && d < best.1) {
                    best = (v, d, [x, y, z]);
                }
            }
        }
    }
    let tau = Vector3::new(
        tau0.x - OFFSET_MM + best.2[0] as f64 * OFFSET_STEP,
        tau0.y - OFFSET_MM + best.2[1] as f64 * OFFSET_STEP,
        tau0.z - OFFSET_MM + best.2[2] as f64 * OFFSET_STEP,
    );
    Some((c + r * tau, best.0.max(0) as usize))
}

fn with_wrist(model_flat: &HandPose, r: &Matrix3<f64>, t: &Point) -> HandPose {
    let mut p = *model_flat;
    let (rx, ry, rz) = Rotation3::from_matrix_unchecked(*r).euler_angles();
    p.dof[25] = rx.to_degrees();
    p.dof[26] = ry.to_degrees();
    p.dof[27] = rz.to_degrees();
    p.dof[28] = t.x;
    p.dof[29] = t.y;
    p.dof[30] = t.z;
    p
}

/// The result of a search: the pose, its exact objective, LM steps taken.
#[derive(Clone, Copy, Debug)]
pub struct Found {
    pub pose: HandPose,
    pub cost: f64,
    pub iterations: usize,
}

/// Coarse finger search from `start`, then a short LM on the coarse objective.
fn complete(
    ctx: &FitContext,
    sil: &Silhouettes,
    start: &HandPose,
    coarse: bool,
    iterations: usize,
) -> (HandPose, f64, usize) {
    let fs = FingerSearch::new(ctx, sil, coarse);
    let from = fs
        .choose(start, if coarse { 4 } else { 6 }, 1)
        .first()
        .map(|c| c.pose)
        .unwrap_or(*start);
    let mut cost = SilhouetteCost::new(ctx, sil, Settings::COARSE, &from);
    let (p, it) = solve(ctx, &mut cost, &from, true, iterations);
    let c = cost.evaluate(&p, false).cost;
    (p, c, it)
}

/// Searches for the hand with no start: see the module's doc.
pub fn search(
    ctx: &FitContext,
    field: &dyn VoxelField,
    sil: &Silhouettes,
    budget: &SearchBudget,
) -> Option<Found> {
    let flat = ctx.model.flat_pose();
    let palm_probe = FingerSearch::new(ctx, sil, true);
    // Hypotheses with the palm placed, ranked by the palm's explanation of the silhouettes.
    let mut hyps: Vec<(f64, HandPose)> = orientations(field)
        .par_iter()
        .filter_map(|r| {
            let (t, _) = place_palm(ctx, field, r)?;
            let p = with_wrist(&flat, r, &t);
            let w = wrist_frame(
                p.dof[25],
                p.dof[26],
                p.dof[27],
                [p.dof[28], p.dof[29], p.dof[30]],
            );
            let (bits, outside) = palm_probe.palm(&w);
            let score = bits.count() as f64 / palm_probe.samples.max(1) as f64 - outside;
            Some((score, p))
        })
        .collect();
    if hyps.is_empty() {
        return None;
    }
    hyps.sort_by(|a, b| b.0.total_cmp(&a.0));
    hyps.truncate(budget.hypotheses.max(1));
    // Each completed by the coarse finger search, ranked by how much of the silhouettes the
    // whole hand then explains.
    let mut ranked: Vec<(f64, HandPose)> = hyps
        .par_iter()
        .map(|(_, p)| {
            let fs = FingerSearch::new(ctx, sil, true);
            match fs.choose(p, 4, 1).first() {
                Some(c) => (c.score, c.pose),
                None => (f64::NEG_INFINITY, *p),
            }
        })
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let k = budget.finalists.max(1);
    let run = |from: &[(f64, HandPose)]| {
        from.par_iter()
            .map(|(_, p)| finalist(ctx, sil, p, budget.final_iterations))
            .collect::<Vec<_>>()
            .into_iter()
            .min_by(|a, b| a.cost.total_cmp(&b.cost))
    };
    let mut best = run(&ranked[..k.min(ranked.len())])?;
    // The best disagrees with the silhouettes: its wrist is now refined, so the fingers are
    // searched again from it, and the next finalists are tried too.
    for round in 0..budget.retries {
        if !crate::judge::agreement(ctx, sil, &best.pose).mismatch() {
            break;
        }
        let mut more: Vec<(f64, HandPose)> = vec![(0.0, best.pose)];
        let next = retry_finalists(ranked.len(), k, round);
        more.extend(ranked[next].iter().copied());
        if let Some(f) = run(&more) {
            if f.cost < best.cost {
                best = Found {
                    iterations: best.iterations + f.iterations,
                    ..f
                };
            }
        }
    }
    Some(best)
}

/// Which of the ranked hypotheses retry `round` tries beside the best so far: the `k` after
/// the first round's and the earlier retries' (it once took `k − 1` of them and skipped one
/// each round: with two finalists ranks 2 and 4 were tried, 3 and 5 never; `eval random
/// --seed 1001 --count 10` then had p90 1.53 mm and one fit flagged, now 1.3 and none).
fn retry_finalists(ranked: usize, k: usize, round: usize) -> std::ops::Range<usize> {
    let from = (k * (round + 1)).min(ranked);
    from..(from + k).min(ranked)
}

/// A finalist: the full finger search from its wrist, LM on the coarse objective, then on the
/// exact one.
pub fn finalist(ctx: &FitContext, sil: &Silhouettes, p: &HandPose, iterations: usize) -> Found {
    let (q, _, it1) = complete(ctx, sil, p, false, iterations);
    let mut fine = SilhouetteCost::new(ctx, sil, Settings::FINE, &q);
    let (q, it2) = solve(ctx, &mut fine, &q, true, iterations);
    let cost = fine.evaluate(&q, false).cost;
    Found {
        pose: q,
        cost,
        iterations: it1 + it2,
    }
}

#[cfg(test)]
mod tests {
    use super::retry_finalists;

    #[test]
    fn retries_try_the_next_ranks_with_none_skipped() {
        for k in 1..4 {
            let mut next = k;
            for round in 0..5 {
                let r = retry_finalists(100, k, round);
                assert_eq!(r, next..next + k, "k {k}, round {round}");
                next = r.end;
            }
        }
        // Fewer ranked than asked: what is left, then nothing.
        assert_eq!(retry_finalists(5, 2, 1), 4..5);
        assert_eq!(retry_finalists(5, 2, 2), 5..5);
    }
}
