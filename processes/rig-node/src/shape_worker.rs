//! The online calibration's batches on a worker: no pose waits for them.
//!
//! The tracker keeps keyframes of the poses it follows (`handclay_fit::shape::online`); when a
//! batch is due the fit stage hands its job here and goes on tracking with the hand it has.
//! The worker refits the shape and the keyframes' poses together (~0.3–1 s of CPU) and hands
//! the result back; the stage adopts it at the next frame, publishes the new shape and fits
//! with it from then on. Its threads run under SCHED_IDLE on every core: only on what the
//! pipeline and the search leave idle (niced, its second of CPU had put the fit's p99 at
//! 40–70 ms while it ran).

use crate::recovery::any_core_thread;

/// `any_core_thread`, then SCHED_IDLE: a batch is never urgent.
fn idle_thread() {
    any_core_thread();
    let p = libc::sched_param { sched_priority: 0 };
    // SAFETY: a plain syscall on the calling thread; a failure leaves it niced.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &p);
    }
}
use crate::views::{self, Carvers};
use anyhow::Result;
use handclay_carve::CarveConfig;
use handclay_fit::context::FitContext;
use handclay_fit::shape::armed::recut_into_palm;
use handclay_fit::shape::online::{
    info_to_array, run_batch, BatchJob, BatchResult, OnlineCalibration,
};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::shape::{self, Shape};
use handclay_geometry::hand::HandModel;
use handclay_ipc_types::HandShapeMsg;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;

pub struct ShapeWorker {
    jobs: Option<SyncSender<Box<BatchJob>>>,
    done: Receiver<Result<BatchResult, String>>,
    handle: Option<JoinHandle<()>>,
    /// A batch is running.
    pub busy: bool,
    pub finished: u64,
}

impl ShapeWorker {
    /// Starts the worker for shapes relative to the rig's hand `hand`, on the rig's cameras
    /// and carve settings (to cut armed keyframes into the palm).
    pub fn start(hand: HandModel, cams: Vec<Camera>, carve: CarveConfig) -> Result<Self> {
        let (jobs, rx) = mpsc::sync_channel::<Box<BatchJob>>(1);
        let (tx, done) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("fit-shape".into())
            .spawn(move || {
                idle_thread();
                let pool = match rayon::ThreadPoolBuilder::new()
                    .num_threads(2)
                    .start_handler(|_| idle_thread())
                    .build()
                {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = tx.send(Err(format!("shape worker threads: {e}")));
                        return;
                    }
                };
                let mut template = FitContext::new(&hand);
                template.enable_shape(&hand.spec, Shape::default());
                // Built on the first batch with an armed keyframe (tables of every camera).
                let mut carvers: Option<Carvers> = None;
                while let Ok(mut job) = rx.recv() {
                    if let Err(e) = pool.install(|| {
                        recut_armed_keyframes(&hand, &cams, &carve, &mut carvers, &mut job)
                    }) {
                        tracing::warn!("armed keyframes kept as carve cut them: {e}");
                    }
                    let r = pool
                        .install(|| run_batch(&template, &job))
                        .map_err(|e| e.to_string());
                    if let Ok(b) = &r {
                        tracing::info!(
                            keyframes = job.keyframes.len(),
                            armed = job.keyframes.iter().filter(|k| k.armed).count(),
                            left_out = b.left_out,
                            iterations = b.iterations,
                            last = job.last,
                            from = job.start.scale(),
                            to = b.shape.scale(),
                            "hand shape batch"
                        );
                    }
                    if tx.send(r).is_err() {
                        break;
                    }
                }
            })?;
        Ok(ShapeWorker {
            jobs: Some(jobs),
            done,
            handle: Some(handle),
            busy: false,
            finished: 0,
        })
    }

    /// Hands a batch to the worker unless it is busy; returns whether it took it.
    pub fn submit(&mut self, job: BatchJob) -> bool {
        if self.busy {
            return false;
        }
        match self.jobs.as_ref().map(|j| j.try_send(Box::new(job))) {
            Some(Ok(())) => {
                self.busy = true;
                true
            }
            _ => false,
        }
    }

    /// A finished batch, if one is ready (never waits): Ok(Err) is a batch that failed (the
    /// calibration tries again with later keyframes).
    pub fn poll(&mut self) -> Result<Option<Result<BatchResult, String>>> {
        match self.done.try_recv() {
            Ok(r) => {
                self.busy = false;
                self.finished += 1;
                Ok(Some(r))
            }
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(anyhow::anyhow!("the shape worker ended")),
        }
    }
}

/// Each armed keyframe of `job` cut again `KEYFRAME_CUT_INTO_PALM_MM` into the palm of its pose on
/// the job's hand (`handclay_fit::shape::armed::recut_into_palm`): the rig's carve cut it at
/// the hand's proximal end, from a pose extrapolated from earlier frames. One that cannot be
/// recut (its views match no cameras, its pose places no plane) stays as it came.
fn recut_armed_keyframes(
    base: &HandModel,
    cams: &[Camera],
    carve: &CarveConfig,
    carvers: &mut Option<Carvers>,
    job: &mut BatchJob,
) -> Result<()> {
    if !job.keyframes.iter().any(|k| k.armed) {
        return Ok(());
    }
    if carvers.is_none() {
        *carvers = Some(Carvers::new(cams, carve.clone())?);
    }
    let carvers = carvers.as_mut().expect("built above");
    let hand = base.with_spec(shape::apply(&base.spec, &job.start));
    for k in job.keyframes.iter_mut().filter(|k| k.armed) {
        let Some(missing) = views::missing_of(cams, &k.silhouettes) else {
            continue;
        };
        let present = views::present_cameras(cams, missing);
        let Some(carver) = carvers.carver(missing)? else {
            continue;
        };
        if let Some(s) = recut_into_palm(&hand, carver, &present, &k.silhouettes, &k.pose)? {
            k.silhouettes = s;
        }
    }
    Ok(())
}

impl Drop for ShapeWorker {
    fn drop(&mut self) {
        // Closing the queue ends the worker after its current batch.
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The shape service's message of the calibration's current model (first used on frame set
/// `sequence`).
pub fn shape_message(c: &OnlineCalibration, sequence: u64) -> HandShapeMsg {
    let mut m = HandShapeMsg::zeroed();
    m.version = c.version;
    m.settled = c.settled as u32;
    m.sequence = sequence;
    m.frames = c.frames;
    m.settled_at = c.settled_at.unwrap_or(0);
    m.constrained = (0..m.shape.len())
        .filter(|&j| c.constrained[j])
        .fold(0u64, |b, j| b | 1 << j);
    m.keyframes = c.keyframes() as u32;
    m.batches = c.batches as u32;
    m.shape = c.model.0;
    m.dimensions = handclay_geometry::hand::shape::dimensions(&c.base, &c.spec());
    m.sigma = c.dimension_sigma();
    m.info.copy_from_slice(&info_to_array(&c.belief.info));
    m
}
