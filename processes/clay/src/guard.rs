//! What may touch the clay. A sculpt must never be dragged by a glitch, so a step's tools are
//! kept only when the hand they come from is believable: no contact from an untrusted pose
//! (the caller does not step on one), from a finger no camera saw, or across a jump larger
//! than a hand can move between two frames.

use crate::journal::Step;
use crate::tools::{Primitive, ToolKind};

/// A hand moves at most this fast (mm/s); faster between two poses is a tracking jump.
pub const MAX_HAND_SPEED_MM_S: f64 = 3000.0;
/// Allowed on top of the speed limit (mm): fit noise, frame timing.
pub const JUMP_SLACK_MM: f64 = 15.0;

/// Chain (0 thumb … 4 little) of the finger tools' `i`-th primitive (`hand_tools` order:
/// the thumb's 2 links, then 3 per finger), None for other kinds.
pub fn tool_chain(kind: ToolKind, i: usize) -> Option<usize> {
    match kind {
        ToolKind::Fingers if i < 2 => Some(0),
        ToolKind::Fingers if i < 14 => Some(1 + (i - 2) / 3),
        _ => None,
    }
}

/// The largest keypoint displacement between two poses when it is more than the hand could
/// have moved in `dt_s` seconds (None: a believable move).
pub fn jump(prev: &[[f64; 3]], cur: &[[f64; 3]], dt_s: f64) -> Option<f64> {
    let d = prev
        .iter()
        .zip(cur)
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        // A non-finite distance counts as infinite (f64::max would skip a NaN).
        .map(|d| if d.is_finite() { d } else { f64::INFINITY })
        .fold(0.0, f64::max);
    let limit = MAX_HAND_SPEED_MM_S * dt_s.max(0.0) + JUMP_SLACK_MM;
    (d > limit).then_some(d)
}

/// The tool pairs whose finger was seen in both poses (`observed`: bit c = chain c).
pub fn observed_tools(
    kind: ToolKind,
    prev: &[Primitive],
    cur: &[Primitive],
    observed_prev: u32,
    observed_cur: u32,
) -> (Vec<Primitive>, Vec<Primitive>) {
    let seen = observed_prev & observed_cur;
    prev.iter()
        .zip(cur)
        .enumerate()
        .filter(|(i, _)| tool_chain(kind, *i).is_none_or(|c| seen & (1 << c) != 0))
        .map(|(_, (a, b))| (*a, *b))
        .unzip()
}

/// One pose as the clay sees it.
#[derive(Clone, Copy, Debug)]
pub struct PoseIn {
    pub trusted: bool,
    pub dof: [f64; handclay_geometry::hand::N_DOF],
    pub keypoints: [[f64; 3]; 25],
    /// Bit c: chain c seen by some camera.
    pub observed: u32,
    pub capture_ns: u64,
    /// The hand's shape the pose was fitted with (relative to the clay's hand file).
    pub shape: [f64; handclay_geometry::hand::shape::N_SHAPE],
    /// The pose's frame sequence: a step names the two poses it swept between.
    pub sequence: u64,
}

/// Why a pose gave no step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoContact {
    Untrusted,
    /// The first trusted pose after a start or a loss: contact sweeps from it to the next.
    Start,
    Jump,
}

/// Turns the pose stream into clay steps: each step sweeps from the last trusted pose to this
/// one, unless this one is untrusted or jumped.
#[derive(Default)]
pub struct Contact {
    last: Option<PoseIn>,
    /// The steps' tool (`journal::KIND_FINGERS` or `KIND_PALM`) and the wheel's turn per step
    /// (degrees).
    pub kind: u8,
    pub wheel_deg: f64,
    /// The sequence of the pose the last step swept from (a replay steps between the same two).
    pub swept_from: u64,
}

impl Contact {
    /// Steps with the tool `kind` (`journal::KIND_*`) and the wheel turning `wheel_deg` a
    /// step; `default()` is the fingers, no wheel.
    pub fn with_kind(kind: u8, wheel_deg: f64) -> Self {
        Contact {
            last: None,
            kind,
            wheel_deg,
            swept_from: 0,
        }
    }

    pub fn next(&mut self, p: &PoseIn) -> Result<Step, NoContact> {
        if !p.trusted {
            self.last = None;
            return Err(NoContact::Untrusted);
        }
        let Some(q) = self.last.replace(*p) else {
            return Err(NoContact::Start);
        };
        self.swept_from = q.sequence;
        let dt = p.capture_ns.saturating_sub(q.capture_ns) as f64 * 1e-9;
        if jump(&q.keypoints, &p.keypoints, dt).is_some() {
            return Err(NoContact::Jump);
        }
        Ok(Step {
            prev: q.dof,
            cur: p.dof,
            observed_prev: q.observed,
            observed_cur: p.observed,
            kind: self.kind,
            shape: p.shape,
            wheel_deg: self.wheel_deg,
            sequence: [q.sequence, p.sequence],
            capture_ns: p.capture_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jumps_and_unseen_fingers_are_kept_off_the_clay() {
        let a = vec![[0.0, 0.0, 0.0]; 25];
        let mut b = a.clone();
        b[9] = [80.0, 0.0, 0.0];
        // 80 mm in a 30 Hz frame is 2.4 m/s: believable; in 5 ms it is not.
        assert_eq!(jump(&a, &b, 1.0 / 30.0), None);
        assert_eq!(jump(&a, &b, 0.005), Some(80.0));
        b[0] = [f64::NAN, 0.0, 0.0];
        assert!(jump(&a, &b, 1.0).is_some());
        assert_eq!(tool_chain(ToolKind::Fingers, 1), Some(0));
        assert_eq!(tool_chain(ToolKind::Fingers, 2), Some(1));
        assert_eq!(tool_chain(ToolKind::Fingers, 13), Some(4));
        assert_eq!(tool_chain(ToolKind::Palm, 0), None);
        let t: Vec<Primitive> = (0..14)
            .map(|i| Primitive::Sphere {
                c: handclay_geometry::mesh::Point::new(i as f64, 0.0, 0.0),
                r: 1.0,
            })
            .collect();
        // Index (chain 1) unseen in the current pose: its 3 links are left out.
        let (p, c) = observed_tools(ToolKind::Fingers, &t, &t, 0b11111, 0b11101);
        assert_eq!((p.len(), c.len()), (11, 11));
    }

    #[test]
    fn a_stream_that_jumps_and_loses_the_hand_never_drags_the_clay() {
        use crate::journal::apply_step;
        use crate::{ClayConfig, ClayKind, Workpiece};
        use handclay_geometry::hand::HandModel;
        let model = HandModel::default_adult();
        let flat = model.flat_pose().dof;
        // Fingers resting in the clay's top (z ≈ −90 mm), pressing 10 mm, at 30 Hz.
        let pose = |k: u64, x: f64, trusted: bool| {
            let mut dof = flat;
            dof[28] = x;
            dof[30] = -100.0;
            let sk = model.skeleton.pose(&dof);
            let mut keypoints = [[0.0; 3]; 25];
            for (d, k) in keypoints.iter_mut().zip(sk.keypoints.iter()) {
                *d = [k.x, k.y, k.z];
            }
            PoseIn {
                trusted,
                dof,
                keypoints,
                observed: 0b11111,
                capture_ns: k * 33_333_333,
                shape: [0.0; 31],
                sequence: k,
            }
        };
        let new = || Workpiece::new(ClayKind::Surface, ClayConfig::default()).unwrap();
        let fresh = new().to_bytes();
        let mut clay = new();
        let mut contact = Contact::default();
        let mut run = |p: PoseIn, clay: &mut Workpiece| match contact.next(&p) {
            Ok(s) => {
                apply_step(&mut crate::journal::Hands::new(model.clone()), clay, &s).unwrap();
                None
            }
            Err(why) => Some(why),
        };
        // A glitch: the hand "jumps" 300 mm sideways into the clay for one frame and back.
        assert_eq!(
            run(pose(0, -300.0, true), &mut clay),
            Some(NoContact::Start)
        );
        assert_eq!(run(pose(1, 0.0, true), &mut clay), Some(NoContact::Jump));
        assert_eq!(run(pose(2, -300.0, true), &mut clay), Some(NoContact::Jump));
        // Lost inside the clay, found again elsewhere: nothing swept between.
        assert_eq!(
            run(pose(3, 0.0, false), &mut clay),
            Some(NoContact::Untrusted)
        );
        assert_eq!(
            run(pose(4, -300.0, true), &mut clay),
            Some(NoContact::Start)
        );
        assert!(clay.to_bytes() == fresh, "a glitch touched the clay");
        // A believable move into the clay does sculpt it.
        for k in 5..40 {
            let x = -300.0 + 10.0 * (k - 4) as f64;
            assert_eq!(run(pose(k, x.min(0.0), true), &mut clay), None);
        }
        assert!(clay.to_bytes() != fresh, "a real stroke sculpts");
    }
}
