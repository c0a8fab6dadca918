//! What the supervisor measures from the poses and the stages' stats: rates, latency per stage
//! and end to end, drops, ground-truth error, clay step time.

use handclay_ipc_types::{lost_reason, HandPoseMsg, NodeStats, Stage, STAGES};
use serde::Serialize;
use std::collections::BTreeMap;

/// One received pose, its stage times (ms).
#[derive(Clone, Copy, Debug)]
pub struct PoseRecord {
    pub received_ns: u64,
    pub sequence: u64,
    pub tracking: bool,
    pub lost_reason: u32,
    /// The frame carried the simulator's truth (the hand was in sight).
    pub truth_valid: bool,
    pub capture_ns: u64,
    pub truth_mean_mm: Option<f64>,
    /// capture stamp → pose published.
    pub e2e_ms: f64,
    /// capture stamp → frame set sent (filling shared memory).
    pub fill_ms: f64,
    /// frame set sent → carve took it (IPC wake-up and queueing).
    pub frames_ipc_ms: f64,
    pub carve_ms: f64,
    /// octree sent → fit took it.
    pub octree_ipc_ms: f64,
    pub fit_ms: f64,
    /// pose sent → supervisor received it.
    pub pose_ipc_ms: f64,
    /// Wake-up + receive of the frame set and of the octree, queueing excluded.
    pub frames_handover_ms: f64,
    pub octree_handover_ms: f64,
}

/// The trusted poses of frames with the simulator's truth by their error (the mean keypoint
/// distance): what `eval random`'s confidence table counts, for the rig.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct TrustedByError {
    pub within_3mm: u64,
    pub from_3_to_8mm: u64,
    pub over_8mm: u64,
}

impl TrustedByError {
    pub fn add(&mut self, mm: f64) {
        match mm {
            e if e <= 3.0 => self.within_3mm += 1,
            e if e <= 8.0 => self.from_3_to_8mm += 1,
            _ => self.over_8mm += 1,
        }
    }
}

impl PoseRecord {
    pub fn from_msg(m: &HandPoseMsg, received_ns: u64) -> Self {
        let ms = |a: u64, b: u64| b.saturating_sub(a) as f64 / 1e6;
        PoseRecord {
            received_ns,
            sequence: m.sequence,
            tracking: m.is_tracking(),
            lost_reason: m.lost_reason,
            truth_valid: m.truth_valid != 0,
            capture_ns: m.capture_ns,
            truth_mean_mm: (m.truth_valid != 0).then_some(m.truth_mean_error_mm),
            e2e_ms: ms(m.capture_ns, m.fit_done_ns),
            fill_ms: ms(m.capture_ns, m.frame_published_ns),
            frames_ipc_ms: ms(m.frame_published_ns, m.carve_start_ns),
            carve_ms: ms(m.carve_start_ns, m.carve_done_ns),
            octree_ipc_ms: ms(m.carve_done_ns, m.fit_start_ns),
            fit_ms: ms(m.fit_start_ns, m.fit_done_ns),
            pose_ipc_ms: ms(m.fit_done_ns, received_ns),
            frames_handover_ms: m.frames_handover_ns as f64 / 1e6,
            octree_handover_ms: m.octree_handover_ns as f64 / 1e6,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Quantiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    pub mean: f64,
}

pub fn quantiles(v: impl IntoIterator<Item = f64>) -> Quantiles {
    let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Quantiles::default();
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Quantiles {
        p50: at(0.5),
        p99: at(0.99),
        max: v[v.len() - 1],
        mean: v.iter().sum::<f64>() / v.len() as f64,
    }
}

/// Latest cumulative stats of every (stage, pid): a restarted process starts from zero, so the
/// totals over a run add up the pids.
#[derive(Default)]
pub struct StageCounters {
    latest: BTreeMap<(u32, u32), NodeStats>,
}

#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StageTotals {
    pub received: u64,
    pub sent: u64,
    pub dropped: u64,
    pub busy_s: f64,
    pub last_step_ms: f64,
    /// Capture from colour images: segmentation time per view (ms) and views segmented, and
    /// the lowest view confidence of the last frame set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_ms_per_view: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_views: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_min_confidence: Option<f64>,
}

impl StageCounters {
    pub fn update(&mut self, s: NodeStats) {
        self.latest.insert((s.stage, s.pid), s);
    }

    pub fn totals(&self, stage: Stage) -> StageTotals {
        let mut t = StageTotals::default();
        let mut last_stamp = 0;
        for ((st, _), s) in &self.latest {
            if *st != stage as u32 {
                continue;
            }
            t.received += s.received;
            t.sent += s.sent;
            t.dropped += s.dropped;
            t.busy_s += s.busy_ns as f64 / 1e9;
            if s.stamp_ns >= last_stamp {
                last_stamp = s.stamp_ns;
                t.last_step_ms = s.last_step_ns as f64 / 1e6;
                if s.segment_views > 0 {
                    t.segment_ms_per_view =
                        Some(s.segment_ns as f64 / s.segment_views as f64 / 1e6);
                    t.segment_views = Some(s.segment_views);
                    t.segment_min_confidence =
                        Some(s.segment_min_confidence_permille as f64 / 1000.0);
                }
            }
        }
        t
    }

    pub fn all(&self) -> BTreeMap<&'static str, StageTotals> {
        STAGES.iter().map(|s| (s.name(), self.totals(*s))).collect()
    }
}

/// Latency per stage over a set of poses (ms).
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageLatency {
    pub end_to_end: Quantiles,
    pub fill: Quantiles,
    pub frames_ipc: Quantiles,
    pub carve: Quantiles,
    pub octree_ipc: Quantiles,
    pub fit: Quantiles,
    pub pose_ipc: Quantiles,
    pub frames_handover: Quantiles,
    pub octree_handover: Quantiles,
}

/// Untrusted poses, and how quickly tracking came back.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Losses {
    /// Poses not trusted, by reason (`lost_reason` names).
    pub by_reason: BTreeMap<&'static str, u64>,
    /// Runs of untrusted poses while the hand was in sight (simulated source: the frame
    /// carried its truth); an empty scene is not a loss.
    pub episodes: u64,
    /// Episodes that ended with a trusted pose before the run did.
    pub recovered: u64,
    /// Longest episode: poses, and capture time from its first pose to the trusted one after
    /// it (ms; to the last pose for an episode the run ended in).
    pub longest_poses: u64,
    pub longest_ms: f64,
    /// Episode lengths (ms, as `longest_ms`).
    pub recovery_ms: Quantiles,
    /// Untrusted poses before the first trusted one (the hand found from nothing; None:
    /// never trusted). Counted from any source, truth or not.
    pub before_first_trusted: Option<u64>,
}

#[cfg(test)]
pub fn losses(poses: &[PoseRecord]) -> Losses {
    let mut t = LossTracker::default();
    for p in poses {
        t.add(p);
    }
    t.report()
}

/// [`Losses`] followed one pose at a time (memory: one span per episode).
#[derive(Clone, Debug, Default)]
pub struct LossTracker {
    l: Losses,
    spans: Vec<f64>,
    /// (first pose's capture stamp, poses) of the episode under way.
    open: Option<(u64, u64)>,
    last_capture_ns: u64,
    /// Untrusted poses so far while none was trusted yet.
    before_first: u64,
}

impl LossTracker {
    pub fn add(&mut self, p: &PoseRecord) {
        let l = &mut self.l;
        self.last_capture_ns = p.capture_ns;
        if !p.tracking {
            *l.by_reason
                .entry(lost_reason::name(p.lost_reason))
                .or_default() += 1;
        }
        if p.tracking && l.before_first_trusted.is_none() {
            l.before_first_trusted = Some(self.before_first);
        } else if !p.tracking && l.before_first_trusted.is_none() {
            self.before_first += 1;
        }
        if p.tracking {
            if let Some((t0, n)) = self.open.take() {
                l.recovered += 1;
                l.longest_poses = l.longest_poses.max(n);
                self.spans
                    .push(p.capture_ns.saturating_sub(t0) as f64 / 1e6);
            }
        } else if p.truth_valid {
            match &mut self.open {
                Some((_, n)) => *n += 1,
                None => {
                    l.episodes += 1;
                    self.open = Some((p.capture_ns, 1));
                }
            }
        }
    }

    /// The losses so far; an episode under way counts up to the last pose.
    pub fn report(&self) -> Losses {
        let mut l = self.l.clone();
        let mut spans = self.spans.clone();
        if let Some((t0, n)) = self.open {
            l.longest_poses = l.longest_poses.max(n);
            spans.push(self.last_capture_ns.saturating_sub(t0) as f64 / 1e6);
        }
        l.longest_ms = spans.iter().copied().fold(0.0, f64::max);
        l.recovery_ms = quantiles(spans);
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_count_episodes_in_sight_only() {
        // T = tracking, S = searching with the hand in sight, E = empty scene (no truth).
        let seq = "TTEEESSTTSSSS";
        let poses: Vec<PoseRecord> = seq
            .chars()
            .enumerate()
            .map(|(i, c)| PoseRecord {
                received_ns: 0,
                sequence: i as u64,
                tracking: c == 'T',
                lost_reason: match c {
                    'E' => lost_reason::EMPTY_MODEL,
                    'S' => lost_reason::SEARCHING,
                    _ => lost_reason::NONE,
                },
                truth_valid: c != 'E',
                capture_ns: i as u64 * 10_000_000,
                truth_mean_mm: None,
                e2e_ms: 0.0,
                fill_ms: 0.0,
                frames_ipc_ms: 0.0,
                carve_ms: 0.0,
                octree_ipc_ms: 0.0,
                fit_ms: 0.0,
                pose_ipc_ms: 0.0,
                frames_handover_ms: 0.0,
                octree_handover_ms: 0.0,
            })
            .collect();
        let l = losses(&poses);
        assert_eq!(l.episodes, 2);
        assert_eq!(l.recovered, 1);
        assert_eq!(l.longest_poses, 4);
        assert_eq!(l.by_reason["empty_model"], 3);
        assert_eq!(l.by_reason["searching"], 6);
        // SS from pose 5 to the trusted pose 7: 20 ms; the open SSSS from 9 to 12: 30 ms.
        assert_eq!(l.recovery_ms.mean, 25.0);
        assert_eq!(l.longest_ms, 30.0);
    }

    #[test]
    fn quantiles_of_a_ramp() {
        let q = quantiles((1..=100).map(|v| v as f64));
        assert_eq!(q.p50, 51.0);
        assert_eq!(q.p99, 99.0);
        assert_eq!(q.max, 100.0);
        assert_eq!(quantiles(Vec::new()).max, 0.0);
    }

    #[test]
    fn restarted_stages_add_up() {
        let mut c = StageCounters::default();
        let s = |pid, sent| NodeStats {
            stage: Stage::Carve as u32,
            pid,
            sent,
            stamp_ns: pid as u64,
            ..NodeStats::default()
        };
        c.update(s(10, 5));
        c.update(s(10, 7));
        c.update(s(11, 3));
        assert_eq!(c.totals(Stage::Carve).sent, 10);
        assert_eq!(c.totals(Stage::Fit).sent, 0);
    }
}
