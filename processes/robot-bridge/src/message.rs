//! The bridge's command message, on its own service (`handclay/RUN/robot/command`).

use iceoryx2::prelude::ZeroCopySend;

use crate::mapping::{Command, Hold, MAX_JOINTS};

/// One command for the robot: each joint's value (the mapping's units), which joints are held.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("handclay.RobotCommand.v1")]
pub struct RobotCommandMsg {
    /// Sequence of the pose it follows.
    pub sequence: u64,
    /// Capture stamp of that pose's frame and when the command was sent (CLOCK_MONOTONIC ns).
    pub capture_ns: u64,
    pub sent_ns: u64,
    pub joints: u32,
    /// Bit i: joint i holds its last command (pose lost, finger unseen, value not finite).
    pub held: u32,
    pub values: [f64; MAX_JOINTS],
}
const _: () = assert!(core::mem::size_of::<RobotCommandMsg>() == 32 + 8 * MAX_JOINTS);

impl RobotCommandMsg {
    pub fn from_command(c: &Command, capture_ns: u64, sent_ns: u64) -> Self {
        let mut values = [0.0; MAX_JOINTS];
        values[..c.values.len()].copy_from_slice(&c.values);
        let held = c
            .holds
            .iter()
            .enumerate()
            .filter(|(_, h)| **h != Hold::Live)
            .fold(0, |b, (i, _)| b | 1 << i);
        RobotCommandMsg {
            sequence: c.sequence,
            capture_ns,
            sent_ns,
            joints: c.values.len() as u32,
            held,
            values,
        }
    }
}

pub fn service_name(run_id: &str) -> String {
    format!("handclay/{run_id}/robot/command")
}
