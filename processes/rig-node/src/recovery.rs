//! The search for a lost hand, on a worker: no pose waits for it.
//!
//! When the tracker's local fits fail, the fit stage hands the frame (its voxel model and
//! silhouettes) to this worker and goes on publishing a pose per frame, marked searching. The
//! worker runs the search from nothing (`Fitter::fit_from_scratch`, 70–90 ms on two cores) on
//! its own threads, allowed on every core and at the pipeline's priority: while the hand is
//! lost the search is the rig's most urgent work (niced, it starved on a loaded machine — one
//! busy process beside the rig, or CI's slower cores — and a static armed hand was never found
//! in 5 s, 0 of 141 poses tracked). Meanwhile the stage offers it each new frame's silhouettes; once the hand is found,
//! the worker catches up with the newest of them (a larger LM budget: the hand has moved on
//! during the search), so that catch-up is off the pose path too, and hands back the pose of a
//! frame at most a few frames old; the tracker resumes from it on the next frame.

use crate::views::{self, Carvers};
use anyhow::Result;
use handclay_carve::forearm::{ArmPixels, WristPlane};
use handclay_carve::{CarveConfig, VoxelModel};
use handclay_fit::fitter::Fitter;
use handclay_fit::forearm::{carve_voxels, fit_cutting_arm_at, voxels_of, CutFit, Pass};
use handclay_fit::shape::armed::{cut_into_palm, BOOTSTRAP_CUT_INTO_PALM_MM};
use handclay_fit::shape::evidence::{shows_whole_hand, ShapeBelief};
use handclay_fit::shape::joint::context_at;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Observation};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::shape::Shape;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_ipc_types::SilhouetteSetHeader;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

pub struct Job {
    pub sequence: u64,
    pub voxels: VoxelModel,
    pub silhouettes: Option<Silhouettes>,
    /// The tracker's hand (its shape relative to the rig's hand file) and shape-test belief.
    pub shape: Shape,
    pub belief: ShapeBelief,
    /// While the online calibration has not settled: a hand no fit agrees with is
    /// bootstrapped from the frame (`handclay_fit::tracking::search`).
    pub bootstrap: bool,
    /// The frame's whole views when they may show a forearm: the search cuts it off itself
    /// and fits again at the found wrist (handclay_fit::forearm, as `handclay fit` does),
    /// rather than searching the views carve cut at the hull's guess.
    pub whole: Option<WholeViews>,
}

/// A set's whole views (its silhouettes before any cut, one mask per camera present) when
/// they may show a forearm (some view leaves its image): the search then cuts it itself, as
/// the offline fit does (handclay_fit::forearm). None otherwise, or for a malformed set.
pub fn whole_views(
    cams: &[handclay_geometry::camera::Camera],
    g: &SilhouetteSetHeader,
    px: &[u8],
) -> Option<WholeViews> {
    let (crops, present) = crate::fit::present_crops(cams, g, px)?;
    let masks: Vec<Mask> = crops.iter().map(|c| crate::fit::unmark(c).0).collect();
    handclay_carve::forearm::may_show_arm(&present, &masks).then_some(WholeViews {
        missing: g.missing_views,
        masks,
        plane: crate::forearm::plane_of(&g.wrist_cut),
    })
}

/// A frame's silhouettes before any cut: one mask per camera present under `missing`, and
/// where carve cut them (a recent pose's wrist, or the hull's guess; None: not cut).
pub struct WholeViews {
    pub missing: u32,
    pub masks: Vec<Mask>,
    pub plane: Option<WristPlane>,
}

pub struct Found {
    /// The frame the result is of: the search's, or a newer one it caught up with.
    pub sequence: u64,
    pub result: FitResult,
    pub ms: f64,
    /// The result was caught up with a newer frame than the search's.
    pub caught_up: bool,
    /// A hand shape bootstrapped from the search's frame (the tracker adopts it first).
    pub shape: Option<ShapeBelief>,
    /// The search was given the belief to bootstrap against (`Job::bootstrap`).
    pub bootstrapped: bool,
}

/// LM budget (coarse, exact) of the worker's catch-up from the search's frame to the newest
/// offered, and of each further step to a frame that came during it.
pub const CATCH_UP: (usize, usize) = (12, 12);
pub const FOLLOW_UP: (usize, usize) = (0, 6);
/// Catch-up passes at most (a frame keeps coming while the worker fits).
const MAX_PASSES: usize = 3;

/// The newest frame offered to the worker while it is busy.
type Latest = Arc<Mutex<Option<(u64, Silhouettes)>>>;

pub struct Recovery {
    jobs: Option<SyncSender<Box<Job>>>,
    latest: Latest,
    done: Receiver<Result<Found, String>>,
    handle: Option<JoinHandle<()>>,
    /// A job is running.
    pub busy: bool,
    /// Searches started and finished (for the stats).
    pub started: u64,
    pub finished: u64,
}

/// Lets the calling thread run on every CPU (the fit stage itself is pinned to one).
pub fn any_core_thread() {
    // SAFETY: a plain syscall on the calling thread; a failure only leaves the default.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).clamp(1, libc::CPU_SETSIZE as i64);
        for c in 0..n as usize {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

impl Recovery {
    /// Starts the worker with the fit stage's options and the rig's hand.
    pub fn start(
        options: FitOptions,
        hand: HandModel,
        cameras: Vec<Camera>,
        carve: CarveConfig,
    ) -> Result<Self> {
        let (jobs, rx) = mpsc::sync_channel::<Box<Job>>(1);
        let (tx, done) = mpsc::channel();
        let latest: Latest = Arc::new(Mutex::new(None));
        let offered = latest.clone();
        let handle = std::thread::Builder::new()
            .name("fit-recovery".into())
            .spawn(move || {
                any_core_thread();
                let pool = match rayon::ThreadPoolBuilder::new()
                    .num_threads(2)
                    .start_handler(|_| any_core_thread())
                    .build()
                {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = tx.send(Err(format!("recovery threads: {e}")));
                        return;
                    }
                };
                let mut fitter = match Fitter::new(&hand, options) {
                    Ok(f) => f,
                    Err(e) => {
                        let _ = tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let mut shape = Shape::default();
                // Built on the first search that needs it (tables of every camera).
                let mut carvers: Option<Carvers> = None;
                while let Ok(job) = rx.recv() {
                    let t = Instant::now();
                    // The tracker's hand, as the online calibration has it now.
                    if job.shape != shape && fitter.ctx.shape.is_some() {
                        fitter.ctx = context_at(&fitter.ctx, &job.shape);
                        shape = job.shape;
                    }
                    fitter.set_belief(job.belief.clone());
                    let field = CarvedField::new(&job.voxels);
                    let obs = Observation {
                        field: &field,
                        silhouettes: job.silhouettes.as_ref(),
                    };
                    let belief = job.bootstrap.then_some(&job.belief);
                    let r = pool
                        .install(|| {
                            search_cutting_arm(
                                &fitter,
                                &obs,
                                belief,
                                job.whole.as_ref(),
                                &cameras,
                                &carve,
                                &mut carvers,
                            )
                        })
                        .map_err(|e| e.to_string())
                        .map(|(result, found)| {
                            // Catch up with the bootstrapped hand, as the tracker will fit.
                            if let Some(b) = &found {
                                fitter.ctx = context_at(&fitter.ctx, &b.mean);
                                fitter.set_belief(b.clone());
                                shape = b.mean;
                            }
                            Found {
                                sequence: job.sequence,
                                result,
                                ms: 0.0,
                                caught_up: false,
                                shape: found,
                                bootstrapped: job.bootstrap,
                            }
                        })
                        .and_then(|f| catch_up(&fitter, &field, &offered, f));
                    let r = r.map(|f| Found {
                        ms: t.elapsed().as_secs_f64() * 1e3,
                        ..f
                    });
                    if let Ok(mut l) = offered.lock() {
                        *l = None;
                    }
                    if tx.send(r).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Recovery {
            jobs: Some(jobs),
            latest,
            done,
            handle: Some(handle),
            busy: false,
            started: 0,
            finished: 0,
        })
    }

    /// Hands a frame to the worker unless it is busy; returns whether it took it.
    pub fn submit(&mut self, job: Job) -> bool {
        if self.busy {
            return false;
        }
        match self.jobs.as_ref().map(|j| j.try_send(Box::new(job))) {
            Some(Ok(())) => {
                self.busy = true;
                self.started += 1;
                true
            }
            _ => false,
        }
    }

    /// While a search runs, the stage offers each new frame's silhouettes (the worker catches
    /// up with the newest once it has found the hand). Cheap when idle: nothing is kept.
    pub fn offer(&self, sequence: u64, silhouettes: &Silhouettes) {
        if self.busy {
            if let Ok(mut l) = self.latest.lock() {
                *l = Some((sequence, silhouettes.clone()));
            }
        }
    }

    /// A finished search, if one is ready (never waits).
    pub fn poll(&mut self) -> Result<Option<Found>> {
        match self.done.try_recv() {
            Ok(r) => {
                self.busy = false;
                self.finished += 1;
                r.map(Some).map_err(|e| anyhow::anyhow!("recovery: {e}"))
            }
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(anyhow::anyhow!("the recovery worker ended")),
        }
    }
}

/// The search of one frame: from nothing on the frame as fit received it, or — when its whole
/// views may show a forearm — through the offline fit's cut (handclay_fit::forearm): whether an
/// arm is there, the cut at the hull's wrist, the search, the cut at the found wrist, a local
/// refit.
fn search_cutting_arm(
    fitter: &Fitter<'_>,
    obs: &Observation,
    belief: Option<&ShapeBelief>,
    whole: Option<&WholeViews>,
    cameras: &[Camera],
    carve: &CarveConfig,
    carvers: &mut Option<Carvers>,
) -> Result<(FitResult, Option<ShapeBelief>)> {
    let Some(w) = whole else {
        return Ok(handclay_fit::tracking::search(fitter, obs, belief)?);
    };
    if carvers.is_none() {
        *carvers = Some(Carvers::new(cameras, carve.clone())?);
    }
    let carvers = carvers.as_mut().expect("built above");
    let present = views::present_cameras(cameras, w.missing);
    let Some(carver) = carvers.carver(w.missing)? else {
        return Ok(handclay_fit::tracking::search(fitter, obs, belief)?);
    };
    let voxels = carve_voxels(carver, &w.masks)?;
    let mut shape = None;
    // Carve's plane first: through a short loss it is the last pose's wrist, which places
    // the cut better than the hull's guess; with nothing recent it is that guess. A shape is
    // bootstrapped from views cut at the found wrist, not at a guess (what a guess keeps of
    // the arm would be read as hand).
    let cut = fit_cutting_arm_at(
        &fitter.ctx.model,
        &present,
        &w.masks,
        &voxels,
        w.plane,
        // The hull's pixels, not the offline search's tube: with the tube here the armed
        // online calibration (rig_hand's test) trusted more poses 3–8 mm off — 28, 40, 45, 49
        // of ~450–590 (4.7–10 %, the bound 8 %) against 26 and 37 with the hull, same sitting.
        ArmPixels::Hull,
        |o, pass| match pass {
            Pass::First => {
                let whole = o.silhouettes.is_some_and(shows_whole_hand);
                let (r, s) = handclay_fit::tracking::search(fitter, o, belief.filter(|_| whole))?;
                shape = s;
                Ok(r)
            }
            Pass::From(p) => fitter.fit(o, p),
        },
    )?;
    let (cut, shape) = match (belief.filter(|_| shape.is_none()), cut.arm.is_some()) {
        (Some(b), true) => bootstrap_cut_into_palm(fitter, &present, w, &voxels, cut, b)?,
        _ => (cut, shape),
    };
    tracing::debug!(
        arm = cut.arm.is_some(),
        unknown_px = cut.unknown_px,
        lost = ?cut.fit.lost,
        "search with the whole views"
    );
    Ok((cut.fit, shape))
}

/// A hand found with an arm whose fit no model agrees with: the shape bootstrapped from the
/// views cut `BOOTSTRAP_CUT_INTO_PALM_MM` into the palm at the found wrist
/// (`shape::armed::cut_into_palm`; the online calibration's keyframes are cut likewise); the
/// fit kept when no bootstrapped hand agrees.
fn bootstrap_cut_into_palm(
    fitter: &Fitter<'_>,
    present: &[Camera],
    w: &WholeViews,
    voxels: &VoxelModel,
    found: CutFit,
    belief: &ShapeBelief,
) -> Result<(CutFit, Option<ShapeBelief>)> {
    let Some(c) = cut_into_palm(
        &fitter.ctx.model,
        &voxels.octree,
        present,
        &w.masks,
        &found.fit.pose,
        BOOTSTRAP_CUT_INTO_PALM_MM,
    ) else {
        return Ok((found, None));
    };
    let kept = voxels_of(c.clipped.unwrap_or_else(|| voxels.octree.clone()))?;
    let field = CarvedField::new(&kept);
    let sil = Silhouettes::with_unknown(present, &w.masks, &c.known);
    let obs = Observation {
        field: &field,
        silhouettes: Some(&sil),
    };
    let (r, shape) =
        handclay_fit::tracking::bootstrap_from(fitter, &obs, found.fit.clone(), belief)?;
    Ok(match shape {
        Some(s) => (
            CutFit {
                fit: r,
                known: c.known,
                unknown_px: Some(c.stats.unknown_px),
                ..found
            },
            Some(s),
        ),
        None => (found, None),
    })
}

/// From a trusted search result, local fits to the newest frames offered meanwhile: the
/// pose handed back is as recent as the worker can make it. An untrusted step keeps the last
/// trusted result.
fn catch_up(
    fitter: &Fitter<'_>,
    field: &CarvedField<'_>,
    latest: &Latest,
    mut found: Found,
) -> Result<Found, String> {
    for pass in 0..MAX_PASSES {
        if !Lost::followable(&found.result.lost) {
            break;
        }
        let next = latest.lock().ok().and_then(|mut l| l.take());
        let Some((sequence, sil)) = next.filter(|(s, _)| *s > found.sequence) else {
            break;
        };
        let (c, e) = if pass == 0 { CATCH_UP } else { FOLLOW_UP };
        let obs = Observation {
            field,
            silhouettes: Some(&sil),
        };
        let r = fitter
            .fit_local(&obs, &found.result.pose, c, e)
            .map_err(|e| e.to_string())?;
        if !Lost::followable(&r.lost) {
            break;
        }
        found = Found {
            sequence,
            result: r,
            ms: 0.0,
            caught_up: true,
            shape: found.shape,
            bootstrapped: found.bootstrapped,
        };
    }
    Ok(found)
}

impl Drop for Recovery {
    fn drop(&mut self) {
        // Closing the queue ends the worker after its current search.
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
