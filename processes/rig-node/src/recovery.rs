//! The search for a lost hand, on a worker: no pose waits for it.
//!
//! When the tracker's local fits fail, the fit stage hands the frame (its voxel model and
//! silhouettes) to this worker and goes on publishing a pose per frame, marked searching. The
//! worker runs the search from nothing (`Fitter::fit_from_scratch`, 70–90 ms on two cores) on
//! its own threads — niced, and allowed on every core, so they take what the pipeline leaves
//! idle — and hands the found pose back; the tracker resumes from it on the next frame.

use anyhow::Result;
use handclay_carve::VoxelModel;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Observation};
use handclay_geometry::hand::HandModel;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Instant;

/// Niceness of the worker's threads: the pipeline's threads run first.
pub const NICE: i32 = 10;

pub struct Job {
    pub sequence: u64,
    pub voxels: VoxelModel,
    pub silhouettes: Option<Silhouettes>,
}

pub struct Found {
    /// The frame the search ran on.
    pub sequence: u64,
    pub result: FitResult,
    pub ms: f64,
}

pub struct Recovery {
    jobs: Option<SyncSender<Box<Job>>>,
    done: Receiver<Result<Found, String>>,
    handle: Option<JoinHandle<()>>,
    /// A job is running.
    pub busy: bool,
    /// Searches started and finished (for the stats).
    pub started: u64,
    pub finished: u64,
}

/// Lowers the calling thread's priority and lets it run on every CPU (the fit stage itself is
/// pinned to one).
fn background_thread() {
    // SAFETY: plain syscalls on the calling thread; failures only leave the defaults.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, NICE);
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).clamp(1, libc::CPU_SETSIZE as i64);
        for c in 0..n as usize {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

impl Recovery {
    /// Starts the worker with the fit stage's options.
    pub fn start(options: FitOptions) -> Result<Self> {
        let (jobs, rx) = mpsc::sync_channel::<Box<Job>>(1);
        let (tx, done) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("fit-recovery".into())
            .spawn(move || {
                background_thread();
                let pool = match rayon::ThreadPoolBuilder::new()
                    .num_threads(2)
                    .start_handler(|_| background_thread())
                    .build()
                {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = tx.send(Err(format!("recovery threads: {e}")));
                        return;
                    }
                };
                let model = HandModel::default_adult();
                let fitter = match Fitter::new(&model, options) {
                    Ok(f) => f,
                    Err(e) => {
                        let _ = tx.send(Err(e.to_string()));
                        return;
                    }
                };
                while let Ok(job) = rx.recv() {
                    let t = Instant::now();
                    let field = CarvedField::new(&job.voxels);
                    let obs = Observation {
                        field: &field,
                        silhouettes: job.silhouettes.as_ref(),
                    };
                    let r = pool
                        .install(|| fitter.fit_from_scratch(&obs))
                        .map_err(|e| e.to_string())
                        .map(|result| Found {
                            sequence: job.sequence,
                            result,
                            ms: t.elapsed().as_secs_f64() * 1e3,
                        });
                    if tx.send(r).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Recovery {
            jobs: Some(jobs),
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

impl Drop for Recovery {
    fn drop(&mut self) {
        // Closing the queue ends the worker after its current search.
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
