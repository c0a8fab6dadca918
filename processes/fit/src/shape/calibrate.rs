//! Offline calibration: one hand shape from frames of any poses (`handclay hand calibrate`).
//!
//! 1. Each frame's pose is found from scratch with the starting hand (the search).
//! 2. Rounds: the shape's coarse parameters (scale, palm length and width) are fitted with
//!    every pose; the frames the changed hand still does not explain are searched again with
//!    it. A hand 12 % too large is placed 5–17 mm off by the search; once the scale is near,
//!    the search finds the poses (measured while developing: 0.3–1.5 mm after two rounds).
//! 3. Every parameter and every pose together (`joint`).
//! 4. A frame left far worse explained than the others (a pose no search found) is searched
//!    once more, then left out.
//! 5. The uncertainty from the two-sided information (`Settings::EVIDENCE`); a parameter the
//!    frames do not constrain — its spread after them over half its prior's — keeps the
//!    start's value (its proportion to the hand) and is named; the rest is refitted with it
//!    held. Never a value the frames did not give.
//! 6. Every frame searched once more with the calibrated hand (a pose left in a wrong minimum
//!    biases the shape around it), and 3–5 again (`eval random --hands 4 --calibrate 8`, seed
//!    7: other poses fitted with the result 0.72 → 0.69 mm median, the exact hand 0.40).

use super::evidence::{covariance, ShapeBelief};
use super::joint::{context_at, data_information, solve, JointFrame, JointOptions};
use crate::context::FitContext;
use crate::fitter::Fitter;
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::{Settings, SilhouetteCost};
use crate::solver::Objective;
use crate::{FitError, FitOptions, Observation};
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{
    self, prior_sigma, Shape, N_SHAPE, PALM_LENGTH, PALM_WIDTH, SCALE,
};
use handclay_geometry::hand::{HandModel, HandPose};
use nalgebra::DMatrix;

/// A parameter is constrained by the frames when its spread after them is at most this share
/// of its prior spread (the frames carry at least 3× the prior's information about it).
pub const CONSTRAINED_RATIO: f64 = 0.5;

/// A frame whose objective stays above this many times the median frame's (plus
/// `OUTLIER_FLOOR`, mm²) after the joint fit is taken for a pose the search did not find.
pub const OUTLIER_FACTOR: f64 = 10.0;
pub const OUTLIER_FLOOR: f64 = 10.0;

/// A calibration is fit to keep only when its hand explains at least this share of the frames
/// (used, and judged to agree with their silhouettes): Pose-A…H of a hand, with or without a
/// forearm in view, are 6–8 of 8 (the fist of Pose-A and -E is judged to disagree even with
/// the exact hand); random poses with a forearm in view, whose armed fits are 2–26 mm off,
/// were 2–5 of 8 and their scale 1.3–5.5 % off.
pub const MIN_EXPLAINED_SHARE: f64 = 0.75;

#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// Rounds of coarse shape fit + searches again (stops early once no frame changes).
    pub rounds: usize,
    /// The searches' options (`FitOptions::default()`).
    pub fit: FitOptions,
    pub joint_iterations: usize,
    /// The shape the searches and the fit start from, relative to the start hand (whose
    /// prior stays the belief's): a calibration again on frames cut anew at the wrists an
    /// earlier one found (`handclay hand calibrate` with a forearm in view).
    pub start_shape: Shape,
    /// Parameters the frames cannot tell whatever they show, held at the start's proportion
    /// and named unconstrained: with a forearm cut off at the hand's wrist, the palm's length
    /// (the cut lies where the hand's wrist is believed to be, so a longer palm is explained
    /// by a cut further up the arm: calibrations from 8 armed frames of a 12 % smaller hand
    /// gave the palm +9 mm).
    pub held: [bool; N_SHAPE],
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            rounds: 3,
            fit: FitOptions::default(),
            joint_iterations: 30,
            start_shape: Shape::default(),
            held: [false; N_SHAPE],
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("no frames to calibrate from")]
    NoFrames,
    #[error("frame {0} has no silhouettes (calibration fits silhouettes)")]
    NoSilhouettes(usize),
    #[error("no frame shows a hand the search could place (every frame lost: {0})")]
    NothingFound(String),
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// One frame's part in the result.
#[derive(Clone, Debug)]
pub struct FrameReport {
    pub pose: HandPose,
    /// The exact objective at the result (mm²), and the judge's worst view shares.
    pub cost: f64,
    pub unexplained: f64,
    pub spurious: f64,
    /// Whether the frame's silhouettes disagree with the calibrated hand (the judge).
    pub disagrees: bool,
    /// Whether it took part in the final fit (an outlier is left out).
    pub used: bool,
    /// Searches from scratch run for it.
    pub searches: usize,
}

/// A calibrated hand.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The starting hand file the shape is relative to, the shape, and the calibrated file.
    pub base: HandSpec,
    pub shape: Shape,
    pub spec: HandSpec,
    /// The shape's covariance (prior and frames).
    pub covariance: DMatrix<f64>,
    /// Parameters the frames constrain; the others kept the start's value.
    pub constrained: [bool; N_SHAPE],
    pub frames: Vec<FrameReport>,
    /// Coarse rounds run, and joint LM steps in all.
    pub rounds: usize,
    pub iterations: usize,
}

impl Calibration {
    /// Frames the calibrated hand explains: used, and judged to agree with their silhouettes.
    pub fn explained_frames(&self) -> usize {
        self.frames
            .iter()
            .filter(|f| f.used && !f.disagrees)
            .count()
    }

    /// Whether the hand explains enough of the frames to be kept ([`MIN_EXPLAINED_SHARE`]).
    pub fn is_explained(&self) -> bool {
        self.explained_frames() as f64 >= MIN_EXPLAINED_SHARE * self.frames.len() as f64
    }
}

/// Calibrates from `frames` (each with silhouettes) starting from `start`.
pub fn calibrate(
    start: &HandModel,
    frames: &[Observation],
    opts: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    if frames.is_empty() {
        return Err(CalibrationError::NoFrames);
    }
    let sils: Vec<&Silhouettes> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| f.silhouettes.ok_or(CalibrationError::NoSilhouettes(i)))
        .collect::<Result<_, _>>()?;
    let base = start.spec.clone();
    let mut template = FitContext::new(start);
    template.enable_shape(&base, Shape::default());
    let belief = ShapeBelief::prior();
    let mut searches = vec![0usize; frames.len()];
    // 1. Each frame from scratch with the starting hand.
    // Held parameters start (and stay) at the start hand's proportion.
    let start_shape = Shape(std::array::from_fn(|j| {
        if opts.held[j] {
            0.0
        } else {
            opts.start_shape.0[j]
        }
    }));
    let first = if start_shape == Shape::default() {
        template.with_model(start.clone())
    } else {
        context_at(&template, &start_shape)
    };
    let fitter = Fitter::from_context(first, opts.fit.clone())?;
    let mut poses = Vec::with_capacity(frames.len());
    let mut lost = Vec::new();
    for (i, obs) in frames.iter().enumerate() {
        let r = fitter.fit_from_scratch(obs)?;
        searches[i] += 1;
        if let Some(l) = &r.lost {
            lost.push(l.to_string());
        }
        poses.push(r.pose);
    }
    if lost.len() == frames.len() && frames.iter().all(|f| fitter.empty(f).is_some()) {
        return Err(CalibrationError::NothingFound(lost.join("; ")));
    }
    let mut shape = start_shape;
    let mut iterations = 0;
    // 2. Coarse rounds.
    let mut coarse = [false; N_SHAPE];
    for j in [SCALE, PALM_LENGTH, PALM_WIDTH] {
        coarse[j] = !opts.held[j];
    }

    let mut rounds = 0;
    for _ in 0..opts.rounds {
        rounds += 1;
        let jf = joint_frames(&sils, &poses, &poses);
        let r = solve(
            &template,
            &jf,
            shape,
            &belief,
            &JointOptions {
                iterations: opts.joint_iterations.min(15),
                free: coarse,
                settings: Settings::FINE,
            },
        );
        iterations += r.iterations;
        let moved = (r.shape.0[SCALE] - shape.0[SCALE]).abs();
        shape = r.shape;
        poses = r.poses;
        let changed = search_disagreeing(
            &template,
            &shape,
            frames,
            &sils,
            &mut poses,
            &mut searches,
            opts,
        )?;
        if changed == 0 && moved < 0.003 {
            break;
        }
    }
    // 3–5. Everything together, outliers, what the frames constrain.
    let mut research = |i: usize, ctx: &FitContext| -> Result<Option<HandPose>, FitError> {
        let f = Fitter::from_context(ctx.with_model((*ctx.model).clone()), opts.fit.clone())?;
        searches[i] += 1;
        Ok(Some(f.fit_from_scratch(&frames[i])?.pose))
    };
    let refined = refine(
        &template,
        &sils,
        &poses,
        shape,
        &belief,
        &Refinement {
            iterations: opts.joint_iterations,
            held: opts.held,
        },
        &mut research,
    )?;
    iterations += refined.iterations;
    // Once more with the calibrated hand: every frame searched again with it, its pose kept
    // where the search explains the frame better, and the whole refit (a pose the first
    // searches left in a wrong minimum biases the shape around it).
    let mut poses = refined.poses.clone();
    search_all(
        &template,
        &refined.shape,
        frames,
        &sils,
        &mut poses,
        &mut searches,
        opts,
    )?;
    let mut research = |i: usize, ctx: &FitContext| -> Result<Option<HandPose>, FitError> {
        let f = Fitter::from_context(ctx.with_model((*ctx.model).clone()), opts.fit.clone())?;
        searches[i] += 1;
        Ok(Some(f.fit_from_scratch(&frames[i])?.pose))
    };
    let refined = refine(
        &template,
        &sils,
        &poses,
        refined.shape,
        &belief,
        &Refinement {
            iterations: opts.joint_iterations,
            held: opts.held,
        },
        &mut research,
    )?;
    iterations += refined.iterations;
    let (shape, poses, used) = (refined.shape, refined.poses, refined.used);
    let (covariance, constrained) = (refined.covariance, refined.constrained);
    let ctx = context_at(&template, &shape);
    let reports = (0..frames.len())
        .map(|i| {
            let a = crate::judge::agreement(&ctx, sils[i], &poses[i]);
            FrameReport {
                pose: poses[i],
                cost: cost_at(&ctx, sils[i], &poses[i]),
                unexplained: a.worst_unexplained(),
                spurious: a.worst_spurious(),
                disagrees: a.mismatch(),
                used: used[i],
                searches: searches[i],
            }
        })
        .collect();
    Ok(Calibration {
        spec: shape::apply(&base, &shape),
        base,
        shape,
        covariance,
        constrained,
        frames: reports,
        rounds,
        iterations,
    })
}

/// Offered a frame far worse explained than the others (its index, and the context of the
/// hand so far): a pose to try instead, or None to leave it.
pub type Research<'r> = dyn FnMut(usize, &FitContext) -> Result<Option<HandPose>, FitError> + 'r;

/// `refine`'s LM steps, and the parameters it holds at the start's proportion whatever the
/// frames show (`CalibrationOptions::held`).
#[derive(Clone, Debug)]
pub struct Refinement {
    pub iterations: usize,
    pub held: [bool; N_SHAPE],
}

/// The joint fit's result on frames whose poses are near (`refine`).
#[derive(Clone, Debug)]
pub struct Refined {
    pub shape: Shape,
    pub poses: Vec<HandPose>,
    /// Frames that took part (an outlier is left out).
    pub used: Vec<bool>,
    pub covariance: DMatrix<f64>,
    pub constrained: [bool; N_SHAPE],
    pub iterations: usize,
}

/// Steps 3–5 of the module's doc on frames whose poses are already near: every parameter and
/// pose together (`Settings::SHAPE`); a frame far worse explained than the others is offered
/// to `research` (a search with the current hand: Some(pose) to try instead, None to leave it)
/// once, then left out; the posterior, the parameters the frames constrain, and those they do
/// not (or `budget.held`, whatever they show) held at the start's value. The online
/// calibration's batches run it on their keyframes with no searches.
pub fn refine(
    template: &FitContext,
    sils: &[&Silhouettes],
    poses: &[HandPose],
    start: Shape,
    belief: &ShapeBelief,
    budget: &Refinement,
    research: &mut Research,
) -> Result<Refined, FitError> {
    let (iterations, held) = (budget.iterations, &budget.held);
    let n = sils.len();
    let all = JointOptions {
        iterations,
        free: std::array::from_fn(|j| !held[j]),
        settings: Settings::SHAPE,
    };
    let mut start = start;
    for j in 0..N_SHAPE {
        if held[j] {
            start.0[j] = 0.0;
        }
    }
    let mut poses = poses.to_vec();
    let mut refs = poses.clone();
    let mut used = vec![true; n];
    let mut steps = 0;
    let mut fit_used = |shape: Shape,
                        poses: &mut Vec<HandPose>,
                        refs: &[HandPose],
                        used: &[bool],
                        free: [bool; N_SHAPE]| {
        let idx: Vec<usize> = (0..n).filter(|&i| used[i]).collect();
        let s: Vec<&Silhouettes> = idx.iter().map(|&i| sils[i]).collect();
        let p: Vec<HandPose> = idx.iter().map(|&i| poses[i]).collect();
        let rf: Vec<HandPose> = idx.iter().map(|&i| refs[i]).collect();
        let r = solve(
            template,
            &joint_frames(&s, &p, &rf),
            shape,
            belief,
            &JointOptions {
                free,
                ..all.clone()
            },
        );
        for (k, &i) in idx.iter().enumerate() {
            poses[i] = r.poses[k];
        }
        steps += r.iterations;
        r.shape
    };
    let mut shape = fit_used(start, &mut poses, &refs, &used, all.free);
    // Outliers: offered to a search once, then left out (a few passes: a frame's cost moves
    // with the others').
    let mut offered = vec![false; n];
    for _ in 0..3 {
        let found = outliers(template, &shape, sils, &poses, &used);
        if found.is_empty() {
            break;
        }
        let ctx = context_at(template, &shape);
        for &i in &found {
            if offered[i] {
                // Searched again already and still far worse than the rest: left out, as
                // long as most frames stay.
                if used.iter().filter(|u| **u).count() * 2 > n {
                    used[i] = false;
                }
                continue;
            }
            offered[i] = true;
            if let Some(p) = research(i, &ctx)? {
                if cost_at(&ctx, sils[i], &p) < cost_at(&ctx, sils[i], &poses[i]) {
                    poses[i] = p;
                    refs[i] = p;
                }
            }
        }
        shape = fit_used(shape, &mut poses, &refs, &used, all.free);
    }
    // What the frames constrain; the rest held at the start's value.
    let cov = posterior(template, &shape, sils, &poses, &used, belief);
    let prior = prior_sigma();
    let constrained: [bool; N_SHAPE] = std::array::from_fn(|j| {
        !held[j] && cov[(j, j)].max(0.0).sqrt() <= CONSTRAINED_RATIO * prior[j]
    });
    let mut covariance = cov;
    if constrained.iter().any(|c| !c) {
        for j in 0..N_SHAPE {
            if !constrained[j] {
                shape.0[j] = 0.0;
            }
        }
        shape = fit_used(shape, &mut poses, &refs, &used, constrained);
        covariance = posterior(template, &shape, sils, &poses, &used, belief);
        for j in 0..N_SHAPE {
            if !constrained[j] {
                covariance[(j, j)] = covariance[(j, j)].max(prior[j] * prior[j]);
            }
        }
    }
    Ok(Refined {
        shape,
        poses,
        used,
        covariance,
        constrained,
        iterations: steps,
    })
}

fn joint_frames<'a>(
    sils: &[&'a Silhouettes],
    poses: &[HandPose],
    refs: &[HandPose],
) -> Vec<JointFrame<'a>> {
    sils.iter()
        .zip(poses)
        .zip(refs)
        .map(|((s, p), r)| JointFrame {
            silhouettes: s,
            pose: *p,
            reference: *r,
        })
        .collect()
}

/// The exact objective of `pose` (prior towards itself: the silhouettes' part only).
fn cost_at(ctx: &FitContext, sil: &Silhouettes, pose: &HandPose) -> f64 {
    SilhouetteCost::new(ctx, sil, Settings::SHAPE, pose)
        .evaluate(pose, false)
        .cost
}

/// Searches again, with the hand of `shape`, each frame it does not explain; keeps what the
/// search finds where it is better. Returns how many frames changed.
fn search_disagreeing(
    template: &FitContext,
    shape: &Shape,
    frames: &[Observation],
    sils: &[&Silhouettes],
    poses: &mut [HandPose],
    searches: &mut [usize],
    opts: &CalibrationOptions,
) -> Result<usize, CalibrationError> {
    let ctx = context_at(template, shape);
    let fitter = Fitter::from_context(ctx, opts.fit.clone())?;
    let mut changed = 0;
    for (i, obs) in frames.iter().enumerate() {
        if !crate::judge::agreement(&fitter.ctx, sils[i], &poses[i]).mismatch() {
            continue;
        }
        let r = fitter.fit_from_scratch(obs)?;
        searches[i] += 1;
        if cost_at(&fitter.ctx, sils[i], &r.pose) < cost_at(&fitter.ctx, sils[i], &poses[i]) {
            poses[i] = r.pose;
            changed += 1;
        }
    }
    Ok(changed)
}

/// Searches every frame again with the hand of `shape`; keeps what the search finds where it
/// is better. Returns how many frames changed.
fn search_all(
    template: &FitContext,
    shape: &Shape,
    frames: &[Observation],
    sils: &[&Silhouettes],
    poses: &mut [HandPose],
    searches: &mut [usize],
    opts: &CalibrationOptions,
) -> Result<usize, CalibrationError> {
    let fitter = Fitter::from_context(context_at(template, shape), opts.fit.clone())?;
    let mut changed = 0;
    for (i, obs) in frames.iter().enumerate() {
        let r = fitter.fit_from_scratch(obs)?;
        searches[i] += 1;
        if cost_at(&fitter.ctx, sils[i], &r.pose) < cost_at(&fitter.ctx, sils[i], &poses[i]) {
            poses[i] = r.pose;
            changed += 1;
        }
    }
    Ok(changed)
}

/// Used frames whose objective is far above the median used frame's (`OUTLIER_FACTOR`).
fn outliers(
    template: &FitContext,
    shape: &Shape,
    sils: &[&Silhouettes],
    poses: &[HandPose],
    used: &[bool],
) -> Vec<usize> {
    let ctx = context_at(template, shape);
    let costs: Vec<(usize, f64)> = (0..sils.len())
        .filter(|&i| used[i])
        .map(|i| (i, cost_at(&ctx, sils[i], &poses[i])))
        .collect();
    let mut sorted: Vec<f64> = costs.iter().map(|c| c.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    costs
        .into_iter()
        .filter(|&(_, c)| c > OUTLIER_FACTOR * median + OUTLIER_FLOOR)
        .map(|(i, _)| i)
        .collect()
}

/// The shape's covariance after the used frames (two-sided information + prior).
fn posterior(
    template: &FitContext,
    shape: &Shape,
    sils: &[&Silhouettes],
    poses: &[HandPose],
    used: &[bool],
    belief: &ShapeBelief,
) -> DMatrix<f64> {
    let ctx = context_at(template, shape);
    let idx: Vec<usize> = (0..sils.len()).filter(|&i| used[i]).collect();
    let s: Vec<&Silhouettes> = idx.iter().map(|&i| sils[i]).collect();
    let p: Vec<HandPose> = idx.iter().map(|&i| poses[i]).collect();
    let info = data_information(
        &ctx,
        &joint_frames(&s, &p, &p),
        &p,
        ctx.params.n_cols(),
        Settings::SHAPE_INFORMATION,
    ) * super::evidence::kappa();
    covariance(&(info + &belief.info))
}
