//! Online calibration: the tracker refines the hand's shape from the frames it follows
//! (after Tan et al. 2016, "Fits like a glove", and Tkach et al. 2017: shape evidence from the
//! frames tracked, accumulated until the shape is certain).
//!
//! The tracker offers every frame it follows; one whose pose differs from every keyframe held
//! (some joint or the wrist's rotation by `NOVEL_DEG`, or the wrist by `NOVEL_MM`) becomes a
//! keyframe: consecutive frames see nearly the same pose and repeat each other's errors, so
//! they would count the same evidence many times over. When `BATCH_AT` keyframes are held, a
//! batch refits the shape and every keyframe's pose together — the offline calibration's own
//! joint fit (`calibrate::refine`), from the tracked poses, no searches — off the pose path
//! (the rig runs it on a worker; `Tracker::step` runs it in the frame). Its posterior is the
//! new belief and its mean the tracker's next model (`version` counts them). The last batch
//! settles the shape: the parameters the keyframes constrain are fixed, the others keep the
//! start's proportion, as offline.
//!
//! A hand too far from the model for any fit to agree with the silhouettes (one 12 % off is
//! never followed) is bootstrapped from one frame by the joint fit (`bootstrap`) — only until
//! the first batch is in: a batch's keyframes outweigh any one frame, and a later search whose
//! hand disagrees is a pose the search missed, not another hand. (In the rig a 12 % smaller
//! hand's frame cut from its arm bootstraps 0.911 for 0.88: adopted again over the batches it
//! would undo them.)
//!
//! A frame whose forearm was cut off at the wrist (every real camera sees one) teaches the
//! shape too, but not where the palm ends: that is where the cut lies, so the sliver of arm a
//! cut leaves would read as a longer palm. Batches with such a keyframe, and a bootstrap from
//! one, hold the palm's length at the start's proportion (as `hand calibrate` does with an
//! arm, `armed`); the scale, widths, fingers and thumb are learnt as from whole views. The
//! rig cuts them into the palm first: a keyframe `armed::KEYFRAME_CUT_INTO_PALM_MM` before its
//! batch (the shape worker), a bootstrap's frame `armed::BOOTSTRAP_CUT_INTO_PALM_MM` (the search
//! worker). `Tracker::step`'s own batches (offline) take armed keyframes as they come.

use super::calibrate::{refine, Refinement, CONSTRAINED_RATIO};
use super::evidence::{covariance, shows_hand_cut_from_arm, shows_whole_hand, ShapeBelief};
use super::joint::{context_at, solve, JointFrame, JointOptions};
use crate::context::FitContext;
use crate::silhouette::Silhouettes;
use crate::silhouette_cost::Settings;
use crate::FitError;
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{self, Shape, N_SHAPE, PALM_LENGTH, PALM_WIDTH, SCALE};
use handclay_geometry::hand::HandPose;
use nalgebra::DMatrix;

/// A frame becomes a keyframe once it differs from every keyframe by this much in some joint
/// or the wrist's rotation (degrees), or in the wrist's position (mm).
pub const NOVEL_DEG: f64 = 25.0;
pub const NOVEL_MM: f64 = 25.0;
/// Batches run when this many keyframes are held; the last settles the shape…
pub const BATCH_AT: [usize; 4] = [2, 4, 8, 12];
/// …as does one run when no new keyframe has come for this many frames (4 s at 30 Hz: the
/// user's poses have all been seen; a repeated motion shows no more), given two keyframes.
pub const QUIET_FRAMES: u64 = 120;
/// Searches that skip the bootstrap after one whose bootstrap failed, doubling with each
/// failure in a row up to the last: a frame no hand explains (an arm's remnant beside the hand,
/// a pose the search missed) would otherwise double every search's cost while it lasts (the rig
/// with an arm in view tracked 7–26 % of frames instead of 36–50 %). A hand the bootstrap can
/// fit is usually fitted at its first try.
pub const BOOTSTRAP_BACKOFF: [u32; 4] = [2, 4, 8, 16];
/// LM steps of a batch's joint fit.
pub const BATCH_ITERATIONS: usize = 20;

/// A frame kept for the batches: its silhouettes and the pose tracked (refined by each batch).
#[derive(Clone)]
pub struct Keyframe {
    pub silhouettes: Silhouettes,
    pub pose: HandPose,
    /// A forearm was cut off (`evidence::shows_hand_cut_from_arm`): the palm's end unknown.
    pub armed: bool,
}

/// A batch to run (`run_batch`): the keyframes held when it was due, from the model's shape.
#[derive(Clone)]
pub struct BatchJob {
    pub start: Shape,
    pub keyframes: Vec<Keyframe>,
    /// The last batch: it settles the shape.
    pub last: bool,
}

#[derive(Clone, Debug)]
pub struct BatchResult {
    pub shape: Shape,
    pub covariance: DMatrix<f64>,
    pub constrained: [bool; N_SHAPE],
    /// The keyframes' refined poses (the job's order).
    pub poses: Vec<HandPose>,
    /// Keyframes left out as outliers.
    pub left_out: usize,
    /// LM steps taken, over all its fits.
    pub iterations: usize,
    pub last: bool,
}

#[derive(Clone)]
pub struct OnlineCalibration {
    /// The hand file shapes are relative to (the starting hand).
    pub base: HandSpec,
    /// What the shape is believed to be: the prior, a bootstrap's, or the last batch's.
    pub belief: ShapeBelief,
    /// The shape of the model the tracker fits with, and its version (one per model).
    pub model: Shape,
    pub version: u32,
    /// After the last batch: the parameters the keyframes constrain.
    pub constrained: [bool; N_SHAPE],
    /// The last batch is in.
    pub settled: bool,
    /// Followed frames offered, and the count when the shape settled.
    pub frames: u64,
    pub settled_at: Option<u64>,
    pub batches: usize,
    keyframes: Vec<Keyframe>,
    /// A batch is running (its job taken, its result not yet adopted).
    pending: bool,
    /// `frames` when the last keyframe was taken.
    last_keyframe_at: u64,
    /// Keyframes the last batch used (the list is freed once settled).
    keyframes_used: usize,
    /// Searches still to skip the bootstrap, and the failures in a row (`BOOTSTRAP_BACKOFF`).
    bootstrap_wait: u32,
    bootstrap_failures: usize,
}

impl OnlineCalibration {
    pub fn new(base: &HandSpec) -> Self {
        OnlineCalibration {
            base: base.clone(),
            belief: ShapeBelief::prior(),
            model: Shape::default(),
            version: 0,
            constrained: [false; N_SHAPE],
            settled: false,
            frames: 0,
            settled_at: None,
            batches: 0,
            keyframes: Vec::new(),
            pending: false,
            last_keyframe_at: 0,
            keyframes_used: 0,
            bootstrap_wait: 0,
            bootstrap_failures: 0,
        }
    }

    /// The hand file of the model in use.
    pub fn spec(&self) -> HandSpec {
        shape::apply(&self.base, &self.model)
    }

    /// Keyframes held (once settled: those the last batch used).
    pub fn keyframes(&self) -> usize {
        self.keyframes.len().max(self.keyframes_used)
    }

    /// Each dimension's standard deviation under the belief (mm; the scale as a factor).
    pub fn dimension_sigma(&self) -> [f64; N_SHAPE] {
        let jac = super::dimensions::jacobian(&self.base, &self.belief.mean);
        super::dimensions::sigmas(&jac, &covariance(&self.belief.info))
    }

    /// Whether a frame at `pose` would become a keyframe.
    pub fn is_novel(&self, pose: &HandPose) -> bool {
        self.keyframes.iter().all(|k| {
            (0..28).any(|d| (pose.dof[d] - k.pose.dof[d]).abs() >= NOVEL_DEG)
                || (28..31).any(|d| (pose.dof[d] - k.pose.dof[d]).abs() >= NOVEL_MM)
        })
    }

    /// A followed frame: kept as a keyframe when its pose is new (until the shape settles).
    pub fn offer(&mut self, sil: &Silhouettes, pose: &HandPose) {
        self.frames += 1;
        let armed = !shows_whole_hand(sil);
        if self.settled
            || self.keyframes.len() >= BATCH_AT[BATCH_AT.len() - 1]
            || (armed && !shows_hand_cut_from_arm(sil))
        {
            return;
        }
        if self.is_novel(pose) {
            self.keyframes.push(Keyframe {
                silhouettes: sil.clone(),
                pose: *pose,
                armed,
            });
            self.last_keyframe_at = self.frames;
        }
    }

    /// The batch due now, if one is (it is then pending until its result is adopted).
    pub fn take_job(&mut self) -> Option<BatchJob> {
        if self.pending || self.settled {
            return None;
        }
        let n = self.keyframes.len();
        let max = BATCH_AT[BATCH_AT.len() - 1];
        let scheduled = BATCH_AT.get(self.batches).is_some_and(|&at| n >= at);
        let quiet = n >= 2 && self.frames >= self.last_keyframe_at + QUIET_FRAMES;
        if !(scheduled || quiet) {
            return None;
        }
        self.pending = true;
        Some(BatchJob {
            start: self.model,
            keyframes: self.keyframes.clone(),
            last: n >= max || quiet,
        })
    }

    /// A batch's result: the new belief and model.
    pub fn adopt_batch(&mut self, r: BatchResult) {
        self.pending = false;
        self.batches += 1;
        self.keyframes_used = r.poses.len();
        for (k, p) in self.keyframes.iter_mut().zip(&r.poses) {
            k.pose = *p;
        }
        let info = match r.covariance.clone().cholesky() {
            Some(c) => c.inverse(),
            None => return,
        };
        self.belief = ShapeBelief {
            mean: r.shape,
            info: (&info + info.transpose()) * 0.5,
        };
        self.constrained = r.constrained;
        self.model = r.shape;
        self.version += 1;
        if r.last {
            self.settled = true;
            self.settled_at = Some(self.frames);
            // What settling frees: the batches need the keyframes no more.
            self.keyframes.clear();
        }
    }

    /// A batch that could not run (e.g. its fit failed): the next keyframes try again.
    pub fn abandon_job(&mut self) {
        self.pending = false;
    }

    /// Takes a bootstrapped belief (`bootstrap`, e.g. on the search's worker) and its mean
    /// as the new model.
    /// Returns false, leaving all as it was, once a batch is in (a search started before it
    /// may end after it).
    pub fn adopt(&mut self, belief: ShapeBelief) -> bool {
        if self.batches > 0 || self.settled {
            return false;
        }
        self.belief = belief;
        self.model = self.belief.mean;
        self.version += 1;
        true
    }

    /// The shape's summary: settled, or the keyframes held against the last batch's count.
    pub fn is_settled(&self) -> bool {
        self.settled
    }

    /// The next search may bootstrap a shape: no batch in yet, and not backing off.
    pub fn bootstrap_due(&self) -> bool {
        !self.settled && self.batches == 0 && self.bootstrap_wait == 0
    }

    /// A search ended; `failed`: it bootstrapped and no hand it found agreed.
    pub fn searched(&mut self, bootstrapped: bool, failed: bool) {
        match (bootstrapped, failed) {
            (true, true) => {
                let last = BOOTSTRAP_BACKOFF.len() - 1;
                self.bootstrap_wait = BOOTSTRAP_BACKOFF[self.bootstrap_failures.min(last)];
                self.bootstrap_failures += 1;
            }
            (true, false) => {
                self.bootstrap_wait = 0;
                self.bootstrap_failures = 0;
            }
            (false, _) => self.bootstrap_wait = self.bootstrap_wait.saturating_sub(1),
        }
    }
}

/// Runs a batch: the joint fit of the shape and the keyframes' poses from the job's start
/// (`calibrate::refine` with the anthropometric prior, no searches); with a keyframe cut
/// from an arm, the palm's length held.
pub fn run_batch(template: &FitContext, job: &BatchJob) -> Result<BatchResult, FitError> {
    let sils: Vec<&Silhouettes> = job.keyframes.iter().map(|k| &k.silhouettes).collect();
    let poses: Vec<HandPose> = job.keyframes.iter().map(|k| k.pose).collect();
    let prior = ShapeBelief::prior();
    let mut no_search = |_: usize, _: &FitContext| Ok(None);
    let mut held = [false; N_SHAPE];
    held[PALM_LENGTH] = job.keyframes.iter().any(|k| k.armed);
    let r = refine(
        template,
        &sils,
        &poses,
        job.start,
        &prior,
        &Refinement {
            iterations: BATCH_ITERATIONS,
            held,
        },
        &mut no_search,
    )?;
    let mut constrained = r.constrained;
    if !job.last {
        // Only the last batch names what is not constrained; before it, all is provisional.
        let sigma_prior = shape::prior_sigma();
        constrained = std::array::from_fn(|j| {
            r.covariance[(j, j)].max(0.0).sqrt() <= CONSTRAINED_RATIO * sigma_prior[j]
        });
    }
    Ok(BatchResult {
        shape: r.shape,
        covariance: r.covariance,
        constrained,
        left_out: r.used.iter().filter(|u| !**u).count(),
        iterations: r.iterations,
        poses: r.poses,
        last: job.last,
    })
}

/// A hand too far from the model to be followed, fitted from one frame: the scale and palm,
/// then every parameter, with the pose, from `pose` (the search's best) against `belief`.
/// Returns the pose and the belief after the frame (its two-sided information at the result)
/// when the fitted hand then agrees with the silhouettes; None when it does not, or when the
/// frame shows neither the whole hand (`evidence::shows_whole_hand`) nor the hand cut from
/// its arm (`evidence::shows_hand_cut_from_arm`: the palm's length then held).
pub fn bootstrap(
    template: &FitContext,
    sil: &Silhouettes,
    pose: &HandPose,
    belief: &ShapeBelief,
) -> Option<(HandPose, ShapeBelief)> {
    let armed = !shows_whole_hand(sil);
    if armed && !shows_hand_cut_from_arm(sil) {
        return None;
    }
    let frames = [JointFrame {
        silhouettes: sil,
        pose: *pose,
        reference: *pose,
    }];
    let mut coarse = [false; N_SHAPE];
    for j in [SCALE, PALM_LENGTH, PALM_WIDTH] {
        coarse[j] = true;
    }
    let mut every = [true; N_SHAPE];
    if armed {
        coarse[PALM_LENGTH] = false;
        every[PALM_LENGTH] = false;
    }
    let r = solve(
        template,
        &frames,
        belief.mean,
        belief,
        &JointOptions {
            iterations: 15,
            free: coarse,
            settings: Settings::FINE,
        },
    );
    let frames = [JointFrame {
        pose: r.poses[0],
        ..frames[0].clone()
    }];
    let r = solve(
        template,
        &frames,
        r.shape,
        belief,
        &JointOptions {
            iterations: 20,
            free: every,
            settings: Settings::SHAPE,
        },
    );
    let ctx = context_at(template, &r.shape);
    if crate::judge::agreement(&ctx, sil, &r.poses[0]).mismatch() {
        return None;
    }
    let mut data_info = r.data_info;
    if armed {
        // The cut, not the hand, ends the palm there: the frame says nothing of its length.
        data_info.row_mut(PALM_LENGTH).fill(0.0);
        data_info.column_mut(PALM_LENGTH).fill(0.0);
    }
    let info = &belief.info + &data_info;
    Some((
        r.poses[0],
        ShapeBelief {
            mean: r.shape,
            info: (&info + info.transpose()) * 0.5,
        },
    ))
}

/// The information matrix as a flat row-major array (for messages).
pub fn info_to_array(info: &DMatrix<f64>) -> Vec<f64> {
    (0..N_SHAPE)
        .flat_map(|i| (0..N_SHAPE).map(move |j| (i, j)))
        .map(|(i, j)| info[(i, j)])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(scale: f64) -> BatchResult {
        let mut shape = Shape::default();
        shape.0[SCALE] = scale.ln();
        BatchResult {
            shape,
            covariance: DMatrix::identity(N_SHAPE, N_SHAPE) * 1e-4,
            constrained: [true; N_SHAPE],
            poses: Vec::new(),
            left_out: 0,
            iterations: 0,
            last: false,
        }
    }

    /// A bootstrap is due until the first batch is in; one that ends after it (a search
    /// started before) is not adopted: the batches' keyframes outweigh its one frame.
    #[test]
    fn no_bootstrap_after_the_first_batch() {
        let mut c = OnlineCalibration::new(&HandSpec::default_adult());
        assert!(c.bootstrap_due());
        let mut early = ShapeBelief::prior();
        early.mean.0[SCALE] = 0.91f64.ln();
        assert!(c.adopt(early.clone()));
        assert_eq!(c.version, 1);
        c.adopt_batch(batch(0.88));
        assert!(!c.bootstrap_due(), "a bootstrap due after a batch");
        assert!(!c.adopt(early), "a bootstrap adopted over a batch");
        assert_eq!(c.version, 2);
        assert!(
            (c.model.scale() - 0.88).abs() < 1e-12,
            "{}",
            c.model.scale()
        );
    }
}
