//! The fitter: one frame's fit from a start (tracking, or the truth for the cost's floor) or
//! from nothing (the search), and the judgement of the result — never an untrusted pose handed
//! out as if it were good.

use crate::context::FitContext;
use crate::init::initial_pose;
use crate::shape::evidence::{evidence, ShapeBelief, MISMATCH_SHIFT_MM};
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::{self, Settings, SilhouetteCost};
use crate::solver::{solve, solve_with_objective, Normal, Objective};
use crate::{
    thesis, voxel_cost, FitError, FitOptions, FitResult, Lost, Method, Observation, VoxelField,
};
use handclay_geometry::hand::shape::Shape;
use handclay_geometry::hand::{HandModel, HandPose, N_DOF, WRIST_DOF};

/// A fit is lost when more than this fraction of its surface lies outside the outer model…
pub const LOST_OUTSIDE_FRACTION: f64 = 0.12;
/// …or the outside part is on average this many cells away…
pub const LOST_MEAN_CELLS: f64 = 3.0;
/// …or more than this fraction of the inner model lies over `UNEXPLAINED_MM` from the hand.
pub const LOST_UNEXPLAINED_FRACTION: f64 = 0.08;
pub const UNEXPLAINED_MM: f64 = 10.0;

pub struct Fitter<'m> {
    pub ctx: FitContext<'m>,
    pub options: FitOptions,
    /// What the hand's shape is believed to be (relative to the model's own hand file): the
    /// shape test's prior (`FitOptions::shape_check`). The anthropometric prior unless a
    /// calibration says more (`Fitter::set_belief`).
    pub belief: ShapeBelief,
}

impl<'m> Fitter<'m> {
    pub fn new(model: &'m HandModel, options: FitOptions) -> Result<Self, FitError> {
        if options.fine_level > handclay_geometry::hand::MAX_LEVEL {
            return Err(FitError::BadLevel(options.fine_level));
        }
        let mut ctx = FitContext::new(model);
        if options.shape_check && options.method == Method::Lm {
            ctx.enable_shape(&model.spec, Shape::default());
        }
        Ok(Fitter {
            ctx,
            options,
            belief: ShapeBelief::prior(),
        })
    }

    /// The shape test's belief (see `belief`); the context must have shape derivatives for
    /// the test to run.
    pub fn set_belief(&mut self, belief: ShapeBelief) {
        self.belief = belief;
    }

    /// A fitter over a context built elsewhere (e.g. `FitContext::with_model` for a
    /// calibrated hand).
    pub fn from_context(ctx: FitContext<'m>, options: FitOptions) -> Result<Self, FitError> {
        if options.fine_level > handclay_geometry::hand::MAX_LEVEL {
            return Err(FitError::BadLevel(options.fine_level));
        }
        Ok(Fitter {
            ctx,
            options,
            belief: ShapeBelief::prior(),
        })
    }

    /// Fits from `start` (a local fit: tracking, or the truth for the cost's floor) and judges
    /// the result.
    pub fn fit(&self, obs: &Observation, start: &HandPose) -> Result<FitResult, FitError> {
        self.check_start(start)?;
        if let Some(lost) = self.empty(obs) {
            return Ok(self.lost_result(*start, lost));
        }
        let (pose, iterations) = match self.options.method {
            Method::Thesis | Method::ThesisFine => {
                thesis::fit(&self.ctx, obs, &self.options, start)
            }
            Method::Lm => match obs.silhouettes {
                // Multistart: the wrist is the start's, the fingers are searched.
                Some(sil) if self.options.multistart => {
                    let f =
                        crate::search::finalist(&self.ctx, sil, start, self.options.max_iterations);
                    (f.pose, f.iterations)
                }
                Some(sil) => {
                    // The solver's last objective is the result's: no second evaluation.
                    let (q, n, obj) = self.fit_silhouettes_with_objective(sil, start, start);
                    return Ok(self.finish_with(obs, start, q, n, Some(obj)));
                }
                None => voxel_cost::fit(&self.ctx, obs.field, &self.options, start),
            },
            Method::LmVoxels | Method::LmVoxelsFine if self.options.multistart => {
                self.multistart(obs, start)
            }
            Method::LmVoxels | Method::LmVoxelsFine => {
                voxel_cost::fit(&self.ctx, obs.field, &self.options, start)
            }
        };
        Ok(self.finish(obs, start, pose, iterations))
    }

    /// A local fit from `start` with its own LM budget (coarse, then exact steps): the tracker
    /// catching up from an older pose. Silhouette method only; the others fit as `fit` does.
    pub fn fit_local(
        &self,
        obs: &Observation,
        start: &HandPose,
        coarse_iterations: usize,
        fine_iterations: usize,
    ) -> Result<FitResult, FitError> {
        let (Method::Lm, Some(sil)) = (self.options.method, obs.silhouettes) else {
            return self.fit(obs, start);
        };
        self.check_start(start)?;
        if let Some(lost) = self.empty(obs) {
            return Ok(self.lost_result(*start, lost));
        }
        let (q, n, obj) =
            self.fit_silhouettes_budget(sil, start, start, coarse_iterations, fine_iterations);
        Ok(self.finish_with(obs, start, q, n, Some(obj)))
    }

    /// A local silhouette fit from `from` with the prior towards `reference`: the coarse
    /// objective first (a wider basin, cheaper), then the exact one.
    pub fn fit_silhouettes(
        &self,
        sil: &Silhouettes,
        from: &HandPose,
        reference: &HandPose,
    ) -> (HandPose, usize) {
        let (q, n, _) = self.fit_silhouettes_with_objective(sil, from, reference);
        (q, n)
    }

    /// As [`Fitter::fit_silhouettes`], also returning the exact objective at the result.
    fn fit_silhouettes_with_objective(
        &self,
        sil: &Silhouettes,
        from: &HandPose,
        reference: &HandPose,
    ) -> (HandPose, usize, Normal) {
        let (ci, fi) = (self.options.coarse_iterations, self.options.fine_iterations);
        self.fit_silhouettes_budget(sil, from, reference, ci, fi)
    }

    fn fit_silhouettes_budget(
        &self,
        sil: &Silhouettes,
        from: &HandPose,
        reference: &HandPose,
        ci: usize,
        fi: usize,
    ) -> (HandPose, usize, Normal) {
        let fit_wrist = self.options.fit_wrist;
        let (p, a) = if ci > 0 {
            let mut coarse = SilhouetteCost::new(&self.ctx, sil, Settings::COARSE, reference);
            solve(&self.ctx, &mut coarse, from, fit_wrist, ci)
        } else {
            (*from, 0)
        };
        let mut fine = SilhouetteCost::new(&self.ctx, sil, Settings::FINE, reference);
        let (q, b, n) = solve_with_objective(&self.ctx, &mut fine, &p, fit_wrist, fi);
        (q, a + b, n)
    }

    fn check_start(&self, start: &HandPose) -> Result<(), FitError> {
        if let Some(d) = start.dof.iter().position(|v| !v.is_finite()) {
            return Err(FitError::BadStart(format!(
                "{} = {}",
                handclay_config::pose::DOF_NAMES[d],
                start.dof[d]
            )));
        }
        Ok(())
    }

    /// Why there is nothing to fit, if so. With silhouettes they alone decide (no view sees
    /// anything, too few views see anything to place a hand, or a view is silhouette from edge
    /// to edge), as they alone judge a fit: the voxel model is not read, so a local fit on
    /// silhouettes may be given the last one carved (the rig fits before this frame's octree
    /// is carved). Without them, an empty voxel model is nothing to fit.
    pub fn empty(&self, obs: &Observation) -> Option<Lost> {
        let none = match obs.silhouettes {
            Some(s) if s.is_empty() => true,
            Some(s) => {
                // One view alone cannot place a hand (`judge::OTHER_VIEWS_SHARE`).
                if s.views.len() > 1 && s.views.iter().filter(|v| v.area > 0).count() < 2 {
                    return Some(Lost::OutOfView { others: 0.0 });
                }
                let whole = |v: &crate::silhouette::View| v.area == (v.width * v.height) as usize;
                return s
                    .views
                    .iter()
                    .position(whole)
                    .map(|camera| Lost::WholeView { camera });
            }
            None => {
                obs.field.inner_centroid().is_none()
                    && obs
                        .field
                        .outer(&handclay_geometry::Point::zeros())
                        .0
                        .is_infinite()
            }
        };
        none.then_some(Lost::EmptyModel)
    }

    /// Judges a fitted pose and fills in its objective.
    fn finish(
        &self,
        obs: &Observation,
        start: &HandPose,
        pose: HandPose,
        iterations: usize,
    ) -> FitResult {
        self.finish_with(obs, start, pose, iterations, None)
    }

    /// As `finish`, with the exact silhouette objective at `pose` when already known.
    fn finish_with(
        &self,
        obs: &Observation,
        start: &HandPose,
        pose: HandPose,
        iterations: usize,
        known: Option<Normal>,
    ) -> FitResult {
        let finite = pose.dof.iter().all(|v| v.is_finite());
        let mut r = match (self.options.method, obs.silhouettes) {
            // The silhouettes are the evidence: the voxel model is not consulted (it need not
            // even have its distance field).
            (Method::Lm, Some(sil)) if finite => self.judge_silhouettes(sil, pose, iterations),
            _ => self.judge(obs.field, pose, iterations),
        };
        if r.lost.is_none() {
            if let Some(mm) = self.outside_workspace(&r.pose) {
                r.lost = Some(Lost::OutsideWorkspace { mm });
            }
        }
        if let (true, None, Method::Lm, Some(sil)) = (
            self.options.shape_check,
            &r.lost,
            self.options.method,
            obs.silhouettes,
        ) {
            r.shape = evidence(&self.ctx, sil, &r.pose, &self.belief);
            if let Some(e) = &r.shape {
                if e.shift_mm > MISMATCH_SHIFT_MM {
                    r.lost = Some(Lost::ModelMismatch {
                        shift_mm: e.shift_mm,
                    });
                }
            }
        }
        let (names, n) = match known {
            Some(n) => (&silhouette_cost::TERMS[..], n),
            None => self.objective(obs, start, &r.pose),
        };
        r.cost = n.cost;
        r.terms = names.iter().copied().zip(n.terms).collect();
        r
    }

    /// How far (mm, along the farthest axis) the hand's centre — the mean of its keypoints —
    /// lies outside the workspace cube; None inside it or with no workspace.
    pub fn outside_workspace(&self, pose: &HandPose) -> Option<f64> {
        let (centre, side) = self.options.workspace?;
        let k = self.ctx.model.skeleton.pose(&pose.dof).keypoints;
        let mean = k
            .iter()
            .fold(handclay_geometry::Point::zeros(), |a, p| a + p)
            / k.len() as f64;
        let out = (0..3)
            .map(|i| (mean[i] - centre[i]).abs() - side / 2.0)
            .fold(f64::MIN, f64::max);
        (out > 0.0).then_some(out)
    }

    /// The objective of this fitter's method at `pose` (prior towards `start`), with its names.
    fn objective(
        &self,
        obs: &Observation,
        start: &HandPose,
        pose: &HandPose,
    ) -> (&'static [&'static str], Normal) {
        match (self.options.method, obs.silhouettes) {
            (Method::Lm, Some(sil)) => (
                &silhouette_cost::TERMS,
                SilhouetteCost::new(&self.ctx, sil, Settings::FINE, start).evaluate(pose, false),
            ),
            _ => {
                let opts = FitOptions {
                    method: Method::LmVoxels,
                    ..self.options.clone()
                };
                (
                    &voxel_cost::TERMS,
                    voxel_cost::cost(&self.ctx, obs.field, &opts, start, pose),
                )
            }
        }
    }

    /// A fit with no known start: the hand placed on the voxels (§3.5.3), then the per-chain
    /// search.
    pub fn fit_from_scratch(&self, obs: &Observation) -> Result<FitResult, FitError> {
        if let Some(lost) = self.empty(obs) {
            return Ok(self.lost_result(self.ctx.model.flat_pose(), lost));
        }
        if let (Method::Lm, Some(sil)) = (self.options.method, obs.silhouettes) {
            let budget = crate::search::SearchBudget::default();
            return Ok(
                match crate::search::search(&self.ctx, obs.field, sil, &budget) {
                    Some(f) => self.finish(obs, &f.pose, f.pose, f.iterations),
                    None => self.lost_result(self.ctx.model.flat_pose(), Lost::EmptyModel),
                },
            );
        }
        match initial_pose(&self.ctx.model, obs.field) {
            Some(init) => self.fit_searching(obs, &init),
            None => Ok(self.lost_result(self.ctx.model.flat_pose(), Lost::EmptyModel)),
        }
    }

    /// The fingers searched afresh with the wrist of `pose` (the full finger search, then LM):
    /// a recovery when the hand is still near but a finger went astray. Silhouette method
    /// only; the others fall back to `fit_searching`.
    pub fn fit_at_wrist(&self, obs: &Observation, pose: &HandPose) -> Result<FitResult, FitError> {
        self.check_start(pose)?;
        if let Some(lost) = self.empty(obs) {
            return Ok(self.lost_result(*pose, lost));
        }
        match (self.options.method, obs.silhouettes) {
            (Method::Lm, Some(sil)) => {
                let f = crate::search::finalist(&self.ctx, sil, pose, self.options.max_iterations);
                Ok(self.finish(obs, pose, f.pose, f.iterations))
            }
            _ => self.fit_searching(obs, pose),
        }
    }

    /// A fit with the per-chain search on, whatever the options say (for recovering a loss).
    pub fn fit_searching(
        &self,
        obs: &Observation,
        start: &HandPose,
    ) -> Result<FitResult, FitError> {
        self.check_start(start)?;
        let (pose, iterations) = self.multistart(obs, start);
        Ok(self.finish(obs, start, pose, iterations))
    }

    fn local(&self, obs: &Observation, from: &HandPose) -> (HandPose, usize) {
        match (self.options.method, obs.silhouettes) {
            (Method::Lm, Some(sil)) => self.fit_silhouettes(sil, from, from),
            _ => voxel_cost::fit(&self.ctx, obs.field, &self.options, from),
        }
    }

    fn cost(&self, obs: &Observation, start: &HandPose, pose: &HandPose) -> f64 {
        self.objective(obs, start, pose).1.cost
    }

    /// A fit far from its start (initialisation) can settle with a finger in the wrong place
    /// (in a neighbour's voxels, or straight where it should bend). So after the first fit each
    /// chain's main angles are searched on a coarse grid, the others held, by the objective
    /// alone; the best grid point restarts LM, and a result is kept only if its objective falls.
    fn multistart(&self, obs: &Observation, start: &HandPose) -> (HandPose, usize) {
        let (mut best, mut it) = self.local(obs, start);
        let mut best_cost = self.cost(obs, start, &best);
        for chain in 0..5 {
            let (p, c, n) = self.search_chain(obs, start, &best, chain);
            it += n;
            if c < best_cost {
                best = p;
                best_cost = c;
            }
        }
        (best, it)
    }
    /// One chain's grid search from `pose` (0 thumb, 1… fingers) followed by LM from the best
    /// grid point: the pose, its objective and the LM steps taken.
    fn search_chain(
        &self,
        obs: &Observation,
        start: &HandPose,
        pose: &HandPose,
        chain: usize,
    ) -> (HandPose, f64, usize) {
        use handclay_geometry::hand::finger_dof;
        let ranges = &self.ctx.model.ranges;
        // (DOF, grid values) of the angles searched for this chain.
        let axes: Vec<(usize, Vec<f64>)> = if chain == 0 {
            vec![
                (0, vec![0.0, 25.0, 50.0]),
                (1, vec![-10.0, 15.0, 40.0]),
                (3, vec![0.0, 30.0, 60.0]),
            ]
        } else {
            let f = chain - 1;
            vec![
                (finger_dof(f, 1), vec![-12.0, 0.0, 12.0]),
                (finger_dof(f, 2), vec![0.0, 25.0, 50.0, 75.0]),
                (finger_dof(f, 3), vec![0.0, 30.0, 60.0, 90.0]),
            ]
        };
        let mut grid_best: Option<(f64, HandPose)> = None;
        let mut idx = vec![0usize; axes.len()];
        loop {
            let mut cand = *pose;
            for (k, (d, vals)) in axes.iter().enumerate() {
                cand.dof[*d] = vals[idx[k]];
            }
            cand.clamp(ranges);
            if self.ctx.model.coupled {
                cand.couple_dip();
            }
            let c = self.cost(obs, start, &cand);
            if grid_best.as_ref().is_none_or(|(b, _)| c < *b) {
                grid_best = Some((c, cand));
            }
            // Next grid point (odometer order).
            let mut k = 0;
            while k < idx.len() {
                idx[k] += 1;
                if idx[k] < axes[k].1.len() {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
            if k == idx.len() {
                break;
            }
        }
        let Some((_, cand)) = grid_best else {
            return (*pose, f64::INFINITY, 0);
        };
        let (p, n) = self.local(obs, &cand);
        let c = self.cost(obs, start, &p);
        (p, c, n)
    }

    fn judge(&self, field: &dyn VoxelField, pose: HandPose, iterations: usize) -> FitResult {
        if pose.dof.iter().any(|v| !v.is_finite()) {
            return self.lost_result(pose, Lost::NotFinite);
        }
        let level = self.options.fine_level;
        let mut s = self.ctx.scratch(&pose, level);
        self.ctx.pose(&pose, level, &mut s, false);
        let (convergence, outside_fraction, mean_outside_mm) = self.ctx.assess(field, level, &s);
        let unexplained_fraction = crate::coverage::unexplained_fraction(
            &self.ctx.volume,
            &s.posed.skeleton,
            field.inner_samples(),
            UNEXPLAINED_MM,
        );
        let lost = if outside_fraction > LOST_OUTSIDE_FRACTION
            || mean_outside_mm > LOST_MEAN_CELLS * field.cell()
        {
            Some(Lost::PoorFit {
                outside_fraction,
                mean_outside_mm,
            })
        } else if unexplained_fraction > LOST_UNEXPLAINED_FRACTION {
            Some(Lost::Unexplained {
                fraction: unexplained_fraction,
            })
        } else {
            None
        };
        FitResult {
            pose,
            cost: f64::NAN,
            terms: Vec::new(),
            iterations,
            convergence,
            outside_fraction,
            mean_outside_mm,
            unexplained_fraction,
            agreement: None,
            observed: [true; 5],
            lost,
            shape: None,
        }
    }

    /// The silhouette method's judgement: agreement per view and per chain, and the thesis's
    /// convergence ratios measured on the silhouettes.
    fn judge_silhouettes(&self, sil: &Silhouettes, pose: HandPose, iterations: usize) -> FitResult {
        let a = crate::judge::agreement(&self.ctx, sil, &pose);
        let mut convergence = [100.0; N_DOF];
        for (d, slot) in convergence.iter_mut().enumerate() {
            let col = if d < WRIST_DOF {
                match self.ctx.params.joint[d] {
                    Some((c, _)) => c,
                    None => continue,
                }
            } else {
                self.ctx.params.n_joint + (d - WRIST_DOF)
            };
            let links = &self.ctx.column_links[col];
            if !links.is_empty() {
                *slot = 100.0 * links.iter().map(|&l| a.link_inside[l]).sum::<f64>()
                    / links.len() as f64;
            }
        }
        FitResult {
            pose,
            cost: f64::NAN,
            terms: Vec::new(),
            iterations,
            convergence,
            outside_fraction: a.outside,
            mean_outside_mm: a.mean_outside_mm,
            unexplained_fraction: a.worst_unexplained(),
            observed: std::array::from_fn(|c| a.chains[c].observed()),
            lost: if a.mismatch() {
                Some(Lost::Mismatch {
                    unexplained: a.worst_unexplained(),
                    spurious: a.worst_spurious(),
                })
            } else if a.out_of_view() {
                Some(Lost::OutOfView {
                    others: a.other_views(),
                })
            } else {
                None
            },
            agreement: Some(a),
            shape: None,
        }
    }

    pub(crate) fn lost_result(&self, pose: HandPose, why: Lost) -> FitResult {
        FitResult {
            pose,
            cost: f64::INFINITY,
            terms: Vec::new(),
            iterations: 0,
            convergence: [0.0; 31],
            outside_fraction: 1.0,
            mean_outside_mm: f64::INFINITY,
            unexplained_fraction: 1.0,
            agreement: None,
            observed: [false; 5],
            lost: Some(why),
            shape: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handclay_geometry::image::Mask;

    fn thesis4() -> Vec<handclay_geometry::camera::Camera> {
        let rig = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
        handclay_geometry::camera::rig_cameras(&rig).unwrap()
    }

    #[test]
    fn silhouettes_with_nothing_to_place_a_hand_in_are_lost_before_any_fit() {
        let model = HandModel::default_adult();
        let f = Fitter::new(&model, FitOptions::default()).unwrap();
        let cams = thesis4();
        let no_voxels = handclay_carve::VoxelModel::default();
        let empty = crate::voxels::CarvedField::new(&no_voxels);
        let blob = |m: &mut Mask| m.data[100_000..100_400].fill(255);
        let lost = |masks: &[Mask]| {
            let sil = Silhouettes::new(&cams, masks);
            let obs = Observation {
                field: &empty,
                silhouettes: Some(&sil),
            };
            (f.empty(&obs), f.fit_from_scratch(&obs).unwrap().lost)
        };
        let mut masks: Vec<Mask> = cams.iter().map(|c| Mask::new(c.width, c.height)).collect();
        assert_eq!(
            lost(&masks),
            (Some(Lost::EmptyModel), Some(Lost::EmptyModel))
        );
        blob(&mut masks[1]);
        let one = Some(Lost::OutOfView { others: 0.0 });
        assert_eq!(lost(&masks), (one.clone(), one));
        blob(&mut masks[2]);
        assert_eq!(lost(&masks).0, None);
        masks[3].data.fill(255);
        let whole = Some(Lost::WholeView { camera: 3 });
        assert_eq!(lost(&masks), (whole.clone(), whole));
    }

    #[test]
    fn a_hand_whose_centre_leaves_the_carving_cube_is_outside_the_workspace() {
        let model = HandModel::default_adult();
        let f = Fitter::new(&model, FitOptions::default()).unwrap();
        let mut pose = model.flat_pose();
        assert_eq!(f.outside_workspace(&pose), None);
        // The flat hand's centre is ~0 in y: moved 300 mm, it is ~44 mm beyond y = 256.
        pose.dof[29] += 300.0;
        let out = f.outside_workspace(&pose).unwrap();
        assert!((30.0..60.0).contains(&out), "{out}");
        let anywhere = Fitter::new(
            &model,
            FitOptions {
                workspace: None,
                ..FitOptions::default()
            },
        )
        .unwrap();
        assert_eq!(anywhere.outside_workspace(&pose), None);
    }
}
