//! Tracking one hand: each frame fitted from a prediction, and on a loss recovered within the
//! frame by searching harder — never an untrusted pose handed out as if it were good.
//!
//! Per frame, stopping at the first fit the judge trusts: (1) a local fit from the constant-
//! velocity prediction; (2) from the last pose; (3) the finger search with the last wrist
//! (a finger went astray, the hand is near); (4) the full search from nothing.

use crate::fitter::Fitter;
use crate::shape::evidence::ShapeBelief;
use crate::shape::joint::context_at;
use crate::shape::online::{bootstrap, run_batch, BatchJob, BatchResult, OnlineCalibration};
use crate::{FitError, FitResult, Lost, Method, Observation};
use handclay_geometry::hand::{HandPose, N_DOF};

/// Tracking state of one hand.
#[derive(Clone, Debug, PartialEq)]
pub enum TrackState {
    /// No trusted pose yet (start, or after a loss that re-initialisation could not fix).
    Searching,
    Tracking,
}

/// How far the prediction extrapolates the last change (1 = constant velocity): a little less
/// than all of it, since hands slow down as often as they keep going.
pub const PREDICTION_GAIN: f64 = 0.7;

pub struct Tracker<'m> {
    pub fitter: Fitter<'m>,
    /// The last trusted pose, and the one before it (for the prediction).
    pub last: Option<HandPose>,
    pub previous: Option<HandPose>,
    pub state: TrackState,
    /// Trusted → lost transitions, and lost → trusted ones.
    pub losses: usize,
    pub recoveries: usize,
    /// Which stage produced the last result (1–4 as in the module's doc; 0 none).
    pub last_stage: u8,
    /// The last pose came from a search on an older frame: the next fit catches up with a
    /// larger budget (`CATCH_UP_ITERATIONS`).
    catch_up: bool,
    /// Frames left in which a pose found by a search is kept through a `Lost::Mismatch`
    /// ([`FOUND_HOLD_FRAMES`]).
    hold: u8,
    /// Near misses the track may still follow ([`NEAR_MISS_FRAMES`]).
    near_miss: u8,
    /// The hand's shape refined from the frames followed (None: the model's hand is kept).
    pub calibration: Option<OnlineCalibration>,
    /// Frames stepped, and the last shape test's shift (`Lost::ModelMismatch`): the test runs
    /// on every `SHAPE_CHECK_EVERY`-th frame of a track and on every search; the frames between
    /// keep its verdict.
    frames: u64,
    last_shift: Option<f64>,
    /// The last test alone found the hand's shape wrong, on a track whose test before was
    /// fine: the frames stay trusted until a second test confirms it (`end_frame`).
    unconfirmed: bool,
}

/// How often a tracked frame runs the shape test (its evaluation costs ~1.5 ms with 4 cameras:
/// every third frame keeps the tracker's cost of it near half a millisecond)…
pub const SHAPE_CHECK_EVERY: u64 = 3;
/// …and once the online calibration has settled (the model fits; the test guards against
/// what the keyframes never showed), every ninth.
pub const SETTLED_CHECK_EVERY: u64 = 9;

/// LM budget (coarse, exact) of the first fit after a pose found on an older frame: the hand
/// has moved on by several frames meanwhile.
pub const CATCH_UP_ITERATIONS: (usize, usize) = (12, 12);

/// Frames after a pose found by a search (on a worker, of an older frame) in which a
/// `Lost::Mismatch` does not forget it. The frames in flight when it was found were prepared
/// without it — in a rig whose cameras see the forearm, cut at the hull's guess of the wrist
/// rather than at the found one — and one of them disagreeing says little about the pose. Up
/// to this many are fitted from it (each published untrusted) until frames prepared with it
/// arrive; on a loaded machine the pipeline held 4–6 frames in flight, and without the hold a
/// static armed hand was found again and again (every search "found = true") but never
/// tracked.
pub const FOUND_HOLD_FRAMES: u8 = 10;

/// A tracked hand whose fit only just fails the silhouette test (`Lost::Mismatch`, both shares
/// within [`NEAR_MISS_FACTOR`] × the judge's limits) is followed from that fit, untrusted, for
/// up to this many frames in a row, rather than forgotten and searched for from nothing: with a
/// forearm in view the scripted motion passes through poses the cut leaves poorly constrained
/// (3–4 mm off, 3–4 % of the model outside a silhouette), where a search from nothing fails
/// too, and the track was lost for a second each time. Trust still comes only from the judge.
pub const NEAR_MISS_FRAMES: u8 = 15;
pub const NEAR_MISS_FACTOR: f64 = 2.0;

/// What the next fit starts from (a replay restores it to refit a frame exactly as live).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartState {
    pub last: Option<HandPose>,
    pub previous: Option<HandPose>,
    pub catch_up: bool,
    /// The start pose came from a search and has not yet been confirmed by a trusted fit
    /// ([`FOUND_HOLD_FRAMES`]): a stage preparing frames may use it as it would a trusted pose.
    pub found: bool,
    /// Frames stepped so far and the shape test's last shift (`SHAPE_CHECK_EVERY`).
    pub frames: u64,
    pub last_shift: Option<f64>,
    /// The last shape test's mismatch awaits confirmation (`end_frame`).
    pub unconfirmed: bool,
}

impl<'m> Tracker<'m> {
    /// The state the next `step_local` starts from.
    pub fn start_state(&self) -> StartState {
        StartState {
            last: self.last,
            previous: self.previous,
            catch_up: self.catch_up,
            found: self.hold > 0,
            frames: self.frames,
            last_shift: self.last_shift,
            unconfirmed: self.unconfirmed,
        }
    }

    /// Puts the tracker back in a recorded state (the loss counters are left alone).
    pub fn restore(&mut self, s: StartState) {
        self.last = s.last;
        self.previous = s.previous;
        self.catch_up = s.catch_up;
        self.hold = if s.found { FOUND_HOLD_FRAMES } else { 0 };
        self.frames = s.frames;
        self.last_shift = s.last_shift;
        self.unconfirmed = s.unconfirmed;
        self.state = if s.last.is_some() {
            TrackState::Tracking
        } else {
            TrackState::Searching
        };
    }

    pub fn new(fitter: Fitter<'m>) -> Self {
        Tracker {
            fitter,
            last: None,
            previous: None,
            state: TrackState::Searching,
            losses: 0,
            recoveries: 0,
            last_stage: 0,
            catch_up: false,
            hold: 0,
            near_miss: 0,
            calibration: None,
            frames: 0,
            last_shift: None,
            unconfirmed: false,
        }
    }

    /// Turns the online calibration on: the model's hand is the start, shapes are relative to
    /// it. Needs the fitter's shape test (`FitOptions::shape_check`, on by default).
    pub fn calibrate_online(&mut self) -> bool {
        let Some(sh) = &self.fitter.ctx.shape else {
            return false;
        };
        self.calibration = Some(OnlineCalibration::new(&sh.base));
        true
    }

    /// The belief to bootstrap a shape against when a search finds a hand no fit agrees with:
    /// only while the calibration has not settled (a settled hand that disagrees is a pose
    /// that was not found, not a hand that changed), and not right after one that failed
    /// (`shape::online::BOOTSTRAP_BACKOFF`).
    pub fn bootstrap_belief(&self) -> Option<ShapeBelief> {
        self.calibration
            .as_ref()
            .filter(|c| c.bootstrap_due())
            .map(|c| c.belief.clone())
    }

    /// A search ended (here or on a worker): `bootstrapped` if it was given the belief,
    /// `adopted` if it returned a shape. A bootstrap that found no hand backs off.
    pub fn searched(&mut self, bootstrapped: bool, result: &FitResult, adopted: bool) {
        let failed = bootstrapped && !adopted && !Lost::followable(&result.lost);
        if let Some(c) = &mut self.calibration {
            c.searched(bootstrapped, failed);
        }
    }

    /// Takes a shape bootstrapped elsewhere (`search`'s second result): the model follows it,
    /// unless a batch came in meanwhile (`OnlineCalibration::adopt`). Returns whether it did.
    pub fn adopt_shape(&mut self, belief: ShapeBelief) -> bool {
        let adopted = self.calibration.as_mut().is_some_and(|c| c.adopt(belief));
        if adopted {
            self.rebuild_model();
        }
        adopted
    }

    /// The fit's model becomes the calibration's (its version changed).
    fn rebuild_model(&mut self) {
        let Some(c) = &self.calibration else { return };
        let ctx = context_at(&self.fitter.ctx, &c.model);
        self.fitter.ctx = ctx;
        self.fitter.set_belief(c.belief.clone());
    }

    /// A followed frame offered to the calibration (a keyframe if its pose is new).
    fn learn(&mut self, r: &FitResult, obs: &Observation) {
        let (Some(c), true, Some(sil)) = (
            &mut self.calibration,
            Lost::followable(&r.lost),
            obs.silhouettes,
        ) else {
            return;
        };
        c.offer(sil, &r.pose);
    }

    /// The calibration's batch due now, if one is (the rig runs it on a worker, then hands
    /// the result to `adopt_batch`; `step` runs it in the frame).
    pub fn take_batch_job(&mut self) -> Option<BatchJob> {
        self.calibration.as_mut()?.take_job()
    }

    /// Puts the tracker's hand back to a recorded shape (a replay: `version` of the shapes
    /// the live calibration published, its model `shape` and belief).
    pub fn set_shape(
        &mut self,
        version: u32,
        shape: handclay_geometry::hand::shape::Shape,
        belief: ShapeBelief,
    ) {
        if self.calibration.is_none() {
            self.calibrate_online();
        }
        if let Some(c) = &mut self.calibration {
            c.model = shape;
            c.version = version;
            c.belief = belief;
        }
        self.rebuild_model();
    }

    /// A batch taken (`take_batch_job`) that will not come back (its worker was busy or it
    /// failed): a later one is due with the next keyframes.
    pub fn abandon_batch(&mut self) {
        if let Some(c) = &mut self.calibration {
            c.abandon_job();
        }
    }

    /// A batch's result: the model and the shape test's belief follow it.
    pub fn adopt_batch(&mut self, r: BatchResult) {
        if let Some(c) = &mut self.calibration {
            c.adopt_batch(r);
            self.rebuild_model();
        }
    }

    /// Runs the batch due now in the caller's thread (offline tracking).
    fn run_due_batch(&mut self) -> Result<(), FitError> {
        let Some(job) = self.take_batch_job() else {
            return Ok(());
        };
        match run_batch(&self.fitter.ctx, &job) {
            Ok(r) => {
                self.adopt_batch(r);
                Ok(())
            }
            Err(e) => {
                if let Some(c) = &mut self.calibration {
                    c.abandon_job();
                }
                Err(e)
            }
        }
    }

    /// Starts from a known pose (e.g. the user's calibration pose).
    pub fn seed(&mut self, pose: HandPose) {
        self.last = Some(pose);
        self.previous = None;
        self.state = TrackState::Tracking;
    }

    /// The last pose moved on by `PREDICTION_GAIN` of its last change, within the ranges.
    pub fn prediction(&self) -> Option<HandPose> {
        let last = self.last?;
        let Some(prev) = self.previous else {
            return Some(last);
        };
        let mut p = last;
        for d in 0..N_DOF {
            p.dof[d] += PREDICTION_GAIN * (last.dof[d] - prev.dof[d]);
        }
        p.clamp(&self.fitter.ctx.model.ranges);
        if self.fitter.ctx.model.coupled {
            p.couple_dip();
        }
        Some(p)
    }

    /// One frame. Returns the result; `lost` set means the pose must not be used.
    pub fn step(&mut self, obs: &Observation) -> Result<FitResult, FitError> {
        let check = self.begin_frame();
        let r = if matches!(self.fitter.options.method, Method::Lm) && obs.silhouettes.is_some() {
            self.step_silhouettes(obs, true)
        } else {
            self.step_voxels(obs)
        };
        let r = self.end_frame(check, r?);
        self.update(&r);
        self.learn(&r, obs);
        self.run_due_batch()?;
        Ok(r)
    }

    /// Whether this frame runs the shape test (see `SHAPE_CHECK_EVERY`); the fitter's option
    /// is switched for the frame and restored by `end_frame`.
    fn begin_frame(&mut self) -> bool {
        self.frames += 1;
        let wanted = self.fitter.options.shape_check;
        let every = match &self.calibration {
            Some(c) if c.is_settled() => SETTLED_CHECK_EVERY,
            _ => SHAPE_CHECK_EVERY,
        };
        let now = self.last.is_none() || self.frames.is_multiple_of(every);
        self.fitter.options.shape_check = wanted && now;
        wanted
    }

    /// Restores the shape test's option and gives an untested frame the last test's verdict.
    /// On a track whose previous test was fine, one test over the bound is not yet a verdict:
    /// a single test's shift is noisy where few views constrain the shape (a camera gone, a
    /// pose that hides the fingers), and flagged 3–6 of 30 tracked frames 1.0–1.5 mm off as
    /// `model_mismatch` (tests/rig_missing_view.rs). A hand that is really another keeps
    /// shifting, and the second test, `SHAPE_CHECK_EVERY` frames on, loses it; a search's
    /// test, and one with no fine test before it, decide alone.
    fn end_frame(&mut self, wanted: bool, mut r: FitResult) -> FitResult {
        use crate::shape::evidence::MISMATCH_SHIFT_MM;
        let tested = self.fitter.options.shape_check;
        self.fitter.options.shape_check = wanted;
        if !wanted {
            return r;
        }
        if tested {
            let was_fine = self.last.is_some()
                && !self.unconfirmed
                && self.last_shift.is_some_and(|s| s <= MISMATCH_SHIFT_MM);
            match (&r.lost, &r.shape) {
                (Some(Lost::ModelMismatch { shift_mm }), _) => {
                    self.last_shift = Some(*shift_mm);
                    self.unconfirmed = was_fine;
                    if was_fine {
                        r.lost = None;
                    }
                }
                (None, Some(e)) => {
                    self.last_shift = Some(e.shift_mm);
                    self.unconfirmed = false;
                }
                _ => {}
            }
        } else if let (None, Some(shift_mm), false) = (&r.lost, self.last_shift, self.unconfirmed) {
            if shift_mm > MISMATCH_SHIFT_MM {
                r.lost = Some(Lost::ModelMismatch { shift_mm });
            }
        }
        r
    }

    /// One frame with bounded work: only the local fits (from the prediction, then from the
    /// last pose). When they are not trusted — or there is no last pose — the result is lost
    /// and the caller runs the search elsewhere (`Fitter::fit_from_scratch`, e.g. on a worker)
    /// and hands its pose back with [`Tracker::found`]. The rig's fit stage uses this, so no
    /// frame waits for a search.
    pub fn step_local(&mut self, obs: &Observation) -> Result<FitResult, FitError> {
        let check = self.begin_frame();
        let r = self.step_local_fits(obs);
        let r = self.end_frame(check, r?);
        self.update(&r);
        self.learn(&r, obs);
        Ok(r)
    }

    fn step_local_fits(&mut self, obs: &Observation) -> Result<FitResult, FitError> {
        Ok(if self.last.is_none() {
            self.last_stage = 0;
            // An empty scene is reported as such: there is nothing to search for.
            let why = self.fitter.empty(obs).unwrap_or(Lost::Searching);
            self.fitter
                .lost_result(self.fitter.ctx.model.flat_pose(), why)
        } else if matches!(self.fitter.options.method, Method::Lm) && obs.silhouettes.is_some() {
            self.step_silhouettes(obs, false)?
        } else {
            self.step_voxels(obs)?
        })
    }

    /// A frame that is not fitted at all (e.g. too few cameras have an image): lost for `why`
    /// at the flat pose, and the tracker searches from the next frame on, as after any loss.
    pub fn lose(&mut self, why: Lost) -> FitResult {
        self.last_stage = 0;
        let r = self
            .fitter
            .lost_result(self.fitter.ctx.model.flat_pose(), why);
        self.update(&r);
        r
    }

    /// A trusted pose of the previous frame or so (a search caught up with the newest frame
    /// elsewhere): tracking resumes from it with the ordinary budget.
    pub fn resume(&mut self, pose: HandPose) {
        self.found(pose);
        self.catch_up = false;
    }

    /// A trusted pose found by a search (of an earlier frame): tracking resumes from it.
    pub fn found(&mut self, pose: HandPose) {
        if self.state == TrackState::Searching && self.losses > 0 {
            self.recoveries += 1;
        }
        self.last = Some(pose);
        self.previous = None;
        self.state = TrackState::Tracking;
        self.catch_up = true;
        self.hold = FOUND_HOLD_FRAMES;
    }

    fn update(&mut self, r: &FitResult) {
        let was = self.state.clone();
        // A found pose not yet confirmed is kept through a disagreeing frame (FOUND_HOLD_FRAMES).
        if self.hold > 0 && self.last.is_some() && matches!(r.lost, Some(Lost::Mismatch { .. })) {
            self.hold -= 1;
            return;
        }
        self.hold = 0;
        let near = matches!(r.lost, Some(Lost::Mismatch { unexplained, spurious })
            if unexplained <= NEAR_MISS_FACTOR * crate::judge::MISMATCH_UNEXPLAINED
                && spurious <= NEAR_MISS_FACTOR * crate::judge::MISMATCH_SPURIOUS);
        if near && self.near_miss > 0 && self.last.is_some() {
            self.near_miss -= 1;
            self.previous = self.last;
            self.last = Some(r.pose);
            return;
        }
        if r.lost.is_none() {
            self.near_miss = NEAR_MISS_FRAMES;
        }
        // A pose lost only for the hand's model (`ModelMismatch`) still follows the hand.
        if !Lost::followable(&r.lost) {
            self.near_miss = 0;
            if was == TrackState::Tracking {
                self.losses += 1;
            }
            self.state = TrackState::Searching;
            // Nothing seen (the hand hidden, or out of every view for a moment): the last pose
            // is kept, so that when the hand shows again its first frame is fitted locally
            // from where it vanished before anything is searched. Any other loss forgets it.
            if !matches!(r.lost, Some(Lost::EmptyModel)) {
                self.last = None;
            }
            self.previous = None;
        } else {
            if was == TrackState::Searching && self.last_stage > 0 && self.losses > 0 {
                self.recoveries += 1;
            }
            self.state = TrackState::Tracking;
            self.previous = self.last;
            self.last = Some(r.pose);
        }
    }

    /// Stages 1–2, and with `search` 3–4 (module doc).
    fn step_silhouettes(&mut self, obs: &Observation, search: bool) -> Result<FitResult, FitError> {
        let f = &self.fitter;
        let mut best: Option<FitResult> = None;
        let ok = |r: &FitResult| Lost::followable(&r.lost);
        let better = |a: &FitResult, b: &Option<FitResult>| match b {
            None => true,
            Some(b) => ok(a) && !ok(b) || (ok(a) == ok(b) && a.cost < b.cost),
        };
        if let (Some(last), Some(pred)) = (self.last, self.prediction()) {
            let r = if std::mem::take(&mut self.catch_up) {
                let (c, e) = CATCH_UP_ITERATIONS;
                f.fit_local(obs, &pred, c, e)?
            } else {
                f.fit(obs, &pred)?
            };
            self.last_stage = 1;
            if ok(&r) {
                return Ok(r);
            }
            best = Some(r);
            if pred != last {
                let r = f.fit(obs, &last)?;
                if ok(&r) {
                    self.last_stage = 2;
                    return Ok(r);
                }
                if better(&r, &best) {
                    best = Some(r);
                }
            }
            if !search {
                return Ok(best.expect("stage 1 ran"));
            }
            let r = f.fit_at_wrist(obs, &last)?;
            if ok(&r) {
                self.last_stage = 3;
                return Ok(r);
            }
            if better(&r, &best) {
                best = Some(r);
            }
        }
        let belief = self.bootstrap_belief();
        let (r, shape) = self::search(f, obs, belief.as_ref())?;
        self.searched(belief.is_some(), &r, shape.is_some());
        self.last_stage = 4;
        if let Some(b) = shape {
            self.adopt_shape(b);
            return Ok(r);
        }
        if better(&r, &best) {
            best = Some(r);
        }
        Ok(best.expect("at least the search ran"))
    }

    /// The voxel methods' tracking: fit from the last pose; if that is lost, the per-chain
    /// search from there; then the flat hand placed on the voxels.
    fn step_voxels(&mut self, obs: &Observation) -> Result<FitResult, FitError> {
        let f = &self.fitter;
        let mut best: Option<FitResult> = None;
        if let Some(last) = self.last {
            let r = f.fit(obs, &last)?;
            self.last_stage = 1;
            if r.lost.is_some() && !matches!(f.options.method, Method::Thesis | Method::ThesisFine)
            {
                let again = f.fit_searching(obs, &last)?;
                self.last_stage = 3;
                best = Some(if again.lost.is_none() || again.cost < r.cost {
                    again
                } else {
                    r
                });
            } else {
                best = Some(r);
            }
        }
        if best.as_ref().is_none_or(|r| r.lost.is_some()) {
            let r = f.fit_from_scratch(obs)?;
            let take = match &best {
                None => true,
                Some(b) => r.lost.is_none() || r.outside_fraction < b.outside_fraction,
            };
            if take {
                self.last_stage = 4;
                best = Some(r);
            }
        }
        Ok(best.unwrap_or_else(|| f.lost_result(f.ctx.model.flat_pose(), Lost::EmptyModel)))
    }
}

/// The search from nothing; and when it finds a hand that no fit of the model agrees with
/// (`Lost::Mismatch`) and a calibration's `belief` is given, the hand's shape bootstrapped
/// from this frame (`shape::online::bootstrap`), the pose refitted and judged with it.
/// Returns the result and, when a shape was bootstrapped, its belief (the caller's tracker
/// adopts it: `Tracker::adopt_shape`). The rig's search worker and `Tracker::step` share it.
pub fn search(
    fitter: &Fitter,
    obs: &Observation,
    belief: Option<&ShapeBelief>,
) -> Result<(FitResult, Option<ShapeBelief>), FitError> {
    let r = fitter.fit_from_scratch(obs)?;
    match belief {
        Some(b) => bootstrap_from(fitter, obs, r, b),
        None => Ok((r, None)),
    }
}

/// `r`, a fit of `obs` no fit of the model agrees with (`Lost::Mismatch`), again with the
/// hand's shape bootstrapped from the frame (`shape::online::bootstrap`), judged with it.
/// Returns `r` and None when it is not such a fit or no bootstrapped hand agrees.
pub fn bootstrap_from(
    fitter: &Fitter,
    obs: &Observation,
    r: FitResult,
    belief: &ShapeBelief,
) -> Result<(FitResult, Option<ShapeBelief>), FitError> {
    let (Some(Lost::Mismatch { .. }), Some(sil), Some(_)) =
        (&r.lost, obs.silhouettes, &fitter.ctx.shape)
    else {
        return Ok((r, None));
    };
    let Some((pose, found)) = bootstrap(&fitter.ctx, sil, &r.pose, belief) else {
        return Ok((r, None));
    };
    let mut f = Fitter::from_context(context_at(&fitter.ctx, &found.mean), fitter.options.clone())?;
    f.set_belief(found.clone());
    let judged = f.fit(obs, &pose)?;
    Ok(if Lost::followable(&judged.lost) {
        (judged, Some(found))
    } else {
        (r, None)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FitOptions;
    use handclay_geometry::hand::HandModel;

    fn result(t: &Tracker, x: f64, lost: Option<Lost>) -> FitResult {
        let mut p = t.fitter.ctx.model.flat_pose();
        p.dof[0] = x;
        FitResult {
            lost,
            ..t.fitter.lost_result(p, Lost::Searching)
        }
    }

    fn mismatch(share: f64) -> Option<Lost> {
        Some(Lost::Mismatch {
            unexplained: share,
            spurious: share,
        })
    }

    #[test]
    fn a_found_pose_is_held_through_frames_prepared_without_it() {
        let model = HandModel::default_adult();
        let mut t = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
        let found = result(&t, 7.0, None).pose;
        t.found(found);
        assert!(t.start_state().found);
        // Far-off disagreements (a frame cut at the hull's guess) keep the found pose…
        for _ in 0..FOUND_HOLD_FRAMES {
            t.update(&result(&t, 50.0, mismatch(0.4)));
            assert_eq!(t.last, Some(found));
        }
        // …for so many frames only: then it is forgotten and searched for.
        t.update(&result(&t, 50.0, mismatch(0.4)));
        assert_eq!(t.last, None);
        assert!(!t.start_state().found);
        // A trusted frame confirms a found pose: the hold ends.
        t.found(found);
        t.update(&result(&t, 8.0, None));
        assert!(!t.start_state().found);
        // Any other loss forgets it at once.
        t.found(found);
        t.update(&result(&t, 8.0, Some(Lost::NotFinite)));
        assert_eq!(t.last, None);
    }

    #[test]
    fn a_near_miss_is_followed_a_while_and_a_far_one_forgotten() {
        let model = HandModel::default_adult();
        let mut t = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
        // Before anything was trusted there is no track to follow.
        t.update(&result(&t, 1.0, mismatch(0.03)));
        assert_eq!(t.last, None);
        t.update(&result(&t, 1.0, None));
        for k in 0..NEAR_MISS_FRAMES {
            let r = result(&t, 2.0 + k as f64, mismatch(0.03));
            t.update(&r);
            assert_eq!(t.last, Some(r.pose), "near miss {k} followed");
        }
        t.update(&result(&t, 100.0, mismatch(0.03)));
        assert_eq!(t.last, None, "too many near misses in a row");
        // A trusted frame renews the allowance; a clear mismatch is never followed.
        t.update(&result(&t, 1.0, None));
        t.update(&result(&t, 1.0, mismatch(0.03)));
        assert!(t.last.is_some());
        t.update(&result(&t, 1.0, mismatch(0.2)));
        assert_eq!(t.last, None);
    }

    /// Drives `end_frame` with tests' verdicts (`tested`: the frame ran the shape test).
    fn judged(t: &mut Tracker, tested: bool, shift: Option<f64>) -> Option<Lost> {
        let mut r = result(t, 1.0, None);
        if let Some(shift_mm) = shift.filter(|s| *s > crate::shape::evidence::MISMATCH_SHIFT_MM) {
            r.lost = Some(Lost::ModelMismatch { shift_mm });
        }
        // The evidence itself is not read by `end_frame`, only its shift via `r.lost`; a
        // passing test's shift is carried through `last_shift` below.
        if let (Some(s), None) = (shift, &r.lost) {
            t.last_shift = Some(s);
        }
        t.fitter.options.shape_check = tested;
        let r = t.end_frame(true, r);
        t.update(&r);
        r.lost
    }

    #[test]
    fn one_shape_test_over_the_bound_on_a_fine_track_waits_for_a_second() {
        let model = HandModel::default_adult();
        let mut t = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
        let mm = |l: &Option<Lost>| matches!(l, Some(Lost::ModelMismatch { .. }));
        // The first test of a track decides alone: no fine test before it.
        t.update(&result(&t, 1.0, None));
        assert!(mm(&judged(&mut t, true, Some(2.0))));
        assert!(mm(&judged(&mut t, false, None)), "untested frames keep it");
        // A fine test, then one over the bound: trusted, and so the frames after it…
        assert_eq!(judged(&mut t, true, Some(0.5)), None);
        assert_eq!(judged(&mut t, true, Some(2.0)), None);
        assert!(t.start_state().unconfirmed);
        assert_eq!(judged(&mut t, false, None), None);
        // …until a second test over the bound confirms it: lost, and the frames after it.
        assert!(mm(&judged(&mut t, true, Some(2.0))));
        assert!(mm(&judged(&mut t, false, None)));
        assert!(mm(&judged(&mut t, true, Some(2.0))), "a streak stays lost");
        // A fine test ends it; one over the bound after it waits again.
        assert_eq!(judged(&mut t, true, Some(0.5)), None);
        assert_eq!(judged(&mut t, true, Some(1.5)), None);
        // The state goes through a replay's record.
        let s = t.start_state();
        let mut u = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
        u.restore(s);
        assert_eq!(u.start_state(), s);
    }
}
