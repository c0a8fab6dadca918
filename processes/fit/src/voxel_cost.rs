//! The voxel objective (the previous default, kept for comparison as `lm-voxels`): the thesis's
//! two conditions as least-squares residuals — the distance of skin points outside the outer
//! model, the depth of lattice edge midpoints inside the inner model (coarse stage, weighted by
//! `COARSE_WEIGHT`) — plus a coverage term (inner-model samples far from every bone pull the
//! nearest one) and a weak prior towards the start. Derivatives are exact (kinematics.rs)
//! given the distance field's directions.

use crate::context::{FitContext, Scratch};
use crate::prior::PriorWeights;
use crate::solver::{solve, Accumulator, Normal, Objective};
use crate::{FitOptions, VoxelField};
use handclay_geometry::hand::HandPose;

/// Weight of a midpoint's depth relative to a surface point's distance.
pub const COARSE_WEIGHT: f64 = 0.7;
/// Weight of an unexplained inner-model sample's distance to the model's volume.
pub const COVERAGE_WEIGHT: f64 = 1.0;
/// Distance (in cells, at least 4 mm) an inner sample may lie from the model for free.
pub const COVERAGE_SLACK_CELLS: f64 = 3.0;
/// The pull towards the start pose.
pub const PRIOR: PriorWeights = PriorWeights {
    joint: 3.0,
    wrist_rotation: 30.0,
    translation: 0.3,
};
/// Distances are capped here (mm) so a few wild points cannot dominate.
pub const CAP: f64 = 40.0;

/// The objective's parts.
pub const TERMS: [&str; 4] = ["outer", "coarse", "coverage", "prior"];

pub struct VoxelCost<'a> {
    pub ctx: &'a FitContext<'a>,
    pub field: &'a dyn VoxelField,
    pub level: usize,
    pub coarse: bool,
    pub coverage: bool,
    pub start: HandPose,
    s: Scratch,
    row: Vec<f64>,
}

impl<'a> VoxelCost<'a> {
    pub fn new(
        ctx: &'a FitContext<'a>,
        field: &'a dyn VoxelField,
        opts: &FitOptions,
        start: &HandPose,
    ) -> Self {
        VoxelCost {
            ctx,
            field,
            level: opts.fine_level,
            coarse: opts.method.coarse(),
            coverage: opts.coverage,
            start: *start,
            s: ctx.scratch(start, opts.fine_level),
            row: vec![0.0; ctx.params.n_cols()],
        }
    }
}

impl Objective for VoxelCost<'_> {
    fn evaluate(&mut self, pose: &HandPose, jacobian: bool) -> Normal {
        let (ctx, field, level) = (self.ctx, self.field, self.level);
        let n = ctx.params.n_cols();
        ctx.pose(pose, level, &mut self.s, self.coarse);
        let s = &mut self.s;
        let row = &mut self.row;
        let mut acc = Accumulator::new(n, TERMS.len(), jacobian);
        for i in 0..s.posed.surface.len() {
            let (d, dir) = field.outer(&s.posed.surface[i]);
            if d <= 0.0 {
                continue;
            }
            if jacobian {
                row.iter_mut().for_each(|v| *v = 0.0);
                // r falls as the point moves along dir: ∂r/∂θ = −dir · ∂d/∂θ.
                ctx.fine_row(level, s, i, &(-dir), row);
            }
            acc.add(0, d.min(CAP), row);
        }
        if self.coarse {
            for e in 0..s.mid.len() {
                let (d, out) = field.inner(&s.mid[e]);
                if d <= 0.0 {
                    continue;
                }
                if jacobian {
                    row.iter_mut().for_each(|v| *v = 0.0);
                    ctx.mid_row(s, e, &(-out * COARSE_WEIGHT), row);
                }
                acc.add(1, COARSE_WEIGHT * d.min(CAP), row);
            }
        }
        if self.coverage {
            let mut crow = vec![0.0; n];
            crate::coverage::accumulate(
                ctx,
                &ctx.volume,
                &s.posed.skeleton,
                field.inner_samples(),
                &mut s.explained_by,
                COVERAGE_WEIGHT,
                (COVERAGE_SLACK_CELLS * field.cell()).max(4.0),
                jacobian,
                &mut crow,
                |r, row| acc.add(2, r, row),
            );
        }
        crate::prior::accumulate(ctx, &PRIOR, &self.start, pose, 3, &mut acc);
        acc.finish()
    }
}

/// The voxel fit from `start`: with the wrist free, the joints are fitted first with the wrist
/// held, since otherwise a finger's pull is often answered by turning the whole hand (the wrist
/// has the longest lever), which then traps every finger.
pub fn fit(
    ctx: &FitContext,
    field: &dyn VoxelField,
    opts: &FitOptions,
    start: &HandPose,
) -> (HandPose, usize) {
    let mut cost = VoxelCost::new(ctx, field, opts, start);
    if !opts.fit_wrist || !opts.hold_wrist_first {
        return solve(ctx, &mut cost, start, opts.fit_wrist, opts.max_iterations);
    }
    let (p, a) = solve(ctx, &mut cost, start, false, opts.max_iterations);
    let (q, b) = solve(ctx, &mut cost, &p, true, opts.max_iterations);
    (q, a + b)
}

/// The objective at `pose` (prior towards `start`).
pub fn cost(
    ctx: &FitContext,
    field: &dyn VoxelField,
    opts: &FitOptions,
    start: &HandPose,
    pose: &HandPose,
) -> Normal {
    VoxelCost::new(ctx, field, opts, start).evaluate(pose, false)
}
