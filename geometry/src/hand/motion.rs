//! Scripted hand motion: keyframe poses played with a bounded change per frame.
//!
//! A motion is a pose file whose poses are keyframes in order. Between keyframes every DOF moves
//! linearly; the number of frames is chosen so that no joint turns by more than `max_step_deg`
//! and the wrist moves by at most `max_step_mm` per frame (the thesis's tracking targets are
//! 15° and 40° of joint change between frames, §2.3).

use super::{HandModel, HandPose, N_DOF, WRIST_DOF};
use handclay_config::pose::PoseFile;

#[derive(Clone, Debug)]
pub struct Motion {
    pub names: Vec<String>,
    pub keys: Vec<HandPose>,
}

impl Motion {
    pub fn from_file(model: &HandModel, file: &PoseFile) -> Self {
        Motion {
            names: file.pose.iter().map(|p| p.name.clone()).collect(),
            keys: file
                .pose
                .iter()
                .map(|e| HandPose::from_entry(&model.spec, e, model.coupled))
                .collect(),
        }
    }

    /// The shipped manipulative sequence (grasp, pinch, press).
    pub fn manipulation(model: &HandModel) -> Self {
        let file = PoseFile::parse(
            handclay_config::embedded::MANIPULATION,
            "embedded:sequences/manipulation.toml",
        )
        .expect("the embedded sequence is valid");
        Self::from_file(model, &file)
    }

    /// All frames, keyframes included, with (frame pose, index of the keyframe segment).
    pub fn frames(&self, max_step_deg: f64, max_step_mm: f64) -> Vec<(HandPose, usize)> {
        let mut out = Vec::new();
        let Some(first) = self.keys.first() else {
            return out;
        };
        out.push((*first, 0));
        for (seg, w) in self.keys.windows(2).enumerate() {
            let (a, b) = (&w[0], &w[1]);
            let mut n = 1usize;
            for d in 0..N_DOF {
                let cap = if d >= WRIST_DOF + 3 {
                    max_step_mm
                } else {
                    max_step_deg
                };
                n = n.max(((b.dof[d] - a.dof[d]).abs() / cap.max(1e-6)).ceil() as usize);
            }
            for k in 1..=n {
                let t = k as f64 / n as f64;
                let mut p = *a;
                for d in 0..N_DOF {
                    p.dof[d] = a.dof[d] + (b.dof[d] - a.dof[d]) * t;
                }
                out.push((p, seg + 1));
            }
        }
        out
    }
}
