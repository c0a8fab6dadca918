//! N cameras' frames → frame sets by driver timestamp. Each camera has a queue in timestamp
//! order; a set is formed when every camera's oldest frame lies within `tolerance` of the
//! oldest of them. A camera whose oldest frame is already later than that window can never
//! supply a frame for it (its queue is in order), so the set is dropped — counted as a frame
//! *missing* from that camera — and the others' frames of that instant are discarded.
//! Duplicates (a timestamp or sequence number seen twice) and frames older than the last one
//! are discarded on arrival and counted. A camera marked gone (unplugged, `on_unplug =
//! "continue"`) is left out of the sets that follow.

use std::collections::VecDeque;

/// When and which frame the driver says this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    pub timestamp_ns: u64,
    pub sequence: u32,
}

/// Per camera: what happened to its frames.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CameraCounts {
    /// Frames queued.
    pub frames: u64,
    /// Frames published in a set.
    pub grouped: u64,
    /// Sets dropped because this camera had no frame within the tolerance.
    pub missing: u64,
    /// This camera's frames discarded because another camera's frame of that instant was
    /// missing (or the queue overflowed).
    pub discarded: u64,
    /// A timestamp or sequence number seen again.
    pub duplicates: u64,
    /// Earlier than the camera's last frame.
    pub out_of_order: u64,
    /// Reads that timed out (the camera stalled).
    pub timeouts: u64,
    /// Frames that could not be converted (torn buffers, corrupt JPEGs, a wrong size).
    pub bad_frames: u64,
    /// Unplugged and left out of the sets since.
    pub gone: bool,
}

/// Every camera's counts and the sets'.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GroupCounts {
    /// Sets formed.
    pub sets: u64,
    /// Sets dropped for a missing frame.
    pub dropped: u64,
    /// Sets formed without a gone camera (its silhouette empty).
    pub partial: u64,
    pub cameras: Vec<CameraCounts>,
}

impl GroupCounts {
    /// One line for the log: sets, drops and each camera's losses.
    pub fn summary(&self, names: &[String]) -> String {
        let mut s = format!(
            "{} sets, {} dropped, {} without a gone camera",
            self.sets, self.dropped, self.partial
        );
        for (i, c) in self.cameras.iter().enumerate() {
            let name = names.get(i).map(String::as_str).unwrap_or("?");
            s.push_str(&format!(
                "; {name}: {} frames, {} missing, {} discarded, {} duplicates, {} out of order, {} timeouts, {} bad{}",
                c.frames,
                c.missing,
                c.discarded,
                c.duplicates,
                c.out_of_order,
                c.timeouts,
                c.bad_frames,
                if c.gone { ", gone" } else { "" }
            ));
        }
        s
    }
}

/// What `push` did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Admission {
    Queued,
    Duplicate,
    OutOfOrder,
    /// The camera is gone: its frames are not used.
    Gone,
}

/// One frame set: per camera its frame (None: the camera is gone).
#[derive(Clone, Debug, PartialEq)]
pub struct Group<T> {
    /// The earliest timestamp of the set.
    pub timestamp_ns: u64,
    /// Latest minus earliest.
    pub spread_ns: u64,
    pub frames: Vec<Option<(Stamp, T)>>,
}

pub struct Grouper<T> {
    tolerance_ns: u64,
    /// Frames held per camera before the oldest is discarded (a camera far ahead of the others).
    max_queue: usize,
    queues: Vec<VecDeque<(Stamp, T)>>,
    last: Vec<Option<Stamp>>,
    counts: GroupCounts,
}

impl<T> Grouper<T> {
    pub fn new(cameras: usize, tolerance_ns: u64) -> Self {
        Grouper {
            tolerance_ns,
            max_queue: 8,
            queues: (0..cameras).map(|_| VecDeque::new()).collect(),
            last: vec![None; cameras],
            counts: GroupCounts {
                cameras: vec![CameraCounts::default(); cameras],
                ..GroupCounts::default()
            },
        }
    }

    pub fn counts(&self) -> &GroupCounts {
        &self.counts
    }

    /// For the camera rig's own counters (timeouts, bad frames).
    pub fn counts_mut(&mut self) -> &mut GroupCounts {
        &mut self.counts
    }

    pub fn is_gone(&self, camera: usize) -> bool {
        self.counts.cameras[camera].gone
    }

    /// Cameras not gone.
    pub fn active(&self) -> usize {
        self.counts.cameras.iter().filter(|c| !c.gone).count()
    }

    /// No frame is waiting from this camera.
    pub fn is_waiting_for(&self, camera: usize) -> bool {
        !self.is_gone(camera) && self.queues[camera].is_empty()
    }

    pub fn push(&mut self, camera: usize, stamp: Stamp, frame: T) -> Admission {
        let c = &mut self.counts.cameras[camera];
        if c.gone {
            return Admission::Gone;
        }
        if let Some(last) = self.last[camera] {
            if stamp.timestamp_ns == last.timestamp_ns || stamp.sequence == last.sequence {
                c.duplicates += 1;
                return Admission::Duplicate;
            }
            if stamp.timestamp_ns < last.timestamp_ns {
                c.out_of_order += 1;
                return Admission::OutOfOrder;
            }
        }
        self.last[camera] = Some(stamp);
        c.frames += 1;
        let q = &mut self.queues[camera];
        q.push_back((stamp, frame));
        if q.len() > self.max_queue {
            q.pop_front();
            c.discarded += 1;
        }
        Admission::Queued
    }

    /// The camera is left out from now on; its waiting frames are discarded.
    pub fn mark_gone(&mut self, camera: usize) {
        let c = &mut self.counts.cameras[camera];
        c.gone = true;
        c.discarded += self.queues[camera].len() as u64;
        self.queues[camera].clear();
    }

    /// The next complete set, if the queues hold one (None: some camera has to deliver first,
    /// or every camera is gone).
    pub fn next_set(&mut self) -> Option<Group<T>> {
        loop {
            let active: Vec<usize> = (0..self.queues.len())
                .filter(|&i| !self.is_gone(i))
                .collect();
            if active.is_empty() || active.iter().any(|&i| self.queues[i].is_empty()) {
                return None;
            }
            let head = |i: usize| self.queues[i].front().map_or(0, |f| f.0.timestamp_ns);
            let t_min = active.iter().map(|&i| head(i)).min().unwrap_or(0);
            let window = t_min.saturating_add(self.tolerance_ns);
            let late: Vec<usize> = active
                .iter()
                .copied()
                .filter(|&i| head(i) > window)
                .collect();
            if late.is_empty() {
                let t_max = active.iter().map(|&i| head(i)).max().unwrap_or(t_min);
                let partial = active.len() < self.queues.len();
                let frames = (0..self.queues.len())
                    .map(|i| {
                        let f = self.queues[i].pop_front();
                        if f.is_some() {
                            self.counts.cameras[i].grouped += 1;
                        }
                        f
                    })
                    .collect();
                self.counts.sets += 1;
                self.counts.partial += u64::from(partial);
                return Some(Group {
                    timestamp_ns: t_min,
                    spread_ns: t_max - t_min,
                    frames,
                });
            }
            // The instant t_min can never be complete: discard it and look again.
            for &i in &active {
                if late.contains(&i) {
                    self.counts.cameras[i].missing += 1;
                } else {
                    self.queues[i].pop_front();
                    self.counts.cameras[i].discarded += 1;
                }
            }
            self.counts.dropped += 1;
        }
    }
}
