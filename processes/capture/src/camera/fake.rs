//! A scripted camera for tests: frames with chosen timestamps and sequence numbers, stalls
//! (a read that waits out its timeout, really sleeping, so a caller that would hang shows
//! it) and an unplug after which every read fails as a removed V4L2 device does.

use super::{CameraDevice, DeviceError, RawFrame};
use std::collections::VecDeque;
use std::time::Duration;

#[derive(Clone, Debug)]
pub enum FakeEvent {
    Frame(RawFrame),
    /// One read that delivers nothing: it sleeps its timeout and times out.
    Stall,
    /// The camera is unplugged: this read and every later one fail.
    Unplug,
    /// One read failing with this error.
    Error(DeviceError),
}

pub struct FakeDevice {
    script: VecDeque<FakeEvent>,
    unplugged: bool,
    /// Reads made (for tests: how often the rig asked).
    pub reads: usize,
}

impl FakeDevice {
    /// Plays `script`; once it is played out every read stalls (a camera that stopped sending).
    pub fn new(script: impl IntoIterator<Item = FakeEvent>) -> Self {
        FakeDevice {
            script: script.into_iter().collect(),
            unplugged: false,
            reads: 0,
        }
    }

    /// `n` copies of `frame`, the k-th stamped `start_ns + k·period_ns`, sequence k.
    pub fn steady(frame: &RawFrame, n: usize, start_ns: u64, period_ns: u64) -> Vec<FakeEvent> {
        (0..n)
            .map(|k| {
                FakeEvent::Frame(RawFrame {
                    timestamp_ns: start_ns + k as u64 * period_ns,
                    sequence: k as u32,
                    ..frame.clone()
                })
            })
            .collect()
    }
}

impl CameraDevice for FakeDevice {
    fn next_frame(&mut self, timeout: Duration) -> Result<RawFrame, DeviceError> {
        self.reads += 1;
        let unplugged = || DeviceError::Unplugged {
            detail: "No such device (os error 19)".into(),
        };
        if self.unplugged {
            return Err(unplugged());
        }
        match self.script.pop_front() {
            Some(FakeEvent::Frame(f)) => Ok(f),
            Some(FakeEvent::Unplug) => {
                self.unplugged = true;
                Err(unplugged())
            }
            Some(FakeEvent::Error(e)) => Err(e),
            Some(FakeEvent::Stall) | None => {
                std::thread::sleep(timeout);
                Err(DeviceError::Timeout {
                    waited_ms: timeout.as_millis() as u64,
                })
            }
        }
    }
}
