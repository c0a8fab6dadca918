//! N cameras read into frame sets: each read bounded by the timeout, each frame converted to
//! colour as it arrives (a frame that cannot be converted is counted, not fatal), grouped by
//! driver timestamp, and the unplug policy applied.

use super::formats::to_rgb;
use super::grouping::{GroupCounts, Grouper, Stamp};
use super::{CameraDevice, DeviceError};
use handclay_geometry::image::Rgb;
use std::time::Duration;

/// What a camera unplugged mid-run does to the rig.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnUnplug {
    /// The source fails, naming the camera (the capture stage exits; the supervisor's restart
    /// policy decides what follows).
    Stop,
    /// The camera is left out: from then on its image is None (the frame sets mark its view
    /// missing, so carve and fit use the other views), and this is reported.
    Continue,
}

#[derive(Clone, Debug)]
pub struct RigSettings {
    /// The size every camera's frames must have (the rig's calibrated image size).
    pub width: u32,
    pub height: u32,
    /// Frames of one set lie within this of each other.
    pub tolerance_ns: u64,
    /// The longest a read waits for a frame.
    pub timeout: Duration,
    pub on_unplug: OnUnplug,
}

/// One camera of the rig: its name (the rig file's), its device (for messages) and the device.
pub struct RigCamera<D> {
    pub name: String,
    pub device: String,
    pub dev: D,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RigError {
    #[error("camera '{camera}' ({device}): {err}")]
    Device {
        camera: String,
        device: String,
        err: DeviceError,
    },
    #[error("every camera is gone (the last, '{camera}' ({device}), unplugged)")]
    AllGone { camera: String, device: String },
}

impl RigError {
    /// A stall: the next read may succeed (a frame set is skipped, not the run).
    pub fn is_timeout(&self) -> bool {
        matches!(
            self,
            RigError::Device {
                err: DeviceError::Timeout { .. },
                ..
            }
        )
    }
}

/// A frame set of colour images, one per camera (None: the camera is gone).
#[derive(Clone, Debug)]
pub struct CameraSet {
    /// The earliest driver timestamp of the set, and the latest minus it.
    pub timestamp_ns: u64,
    pub spread_ns: u64,
    pub images: Vec<Option<Rgb>>,
}

pub struct CameraRig<D> {
    cameras: Vec<RigCamera<D>>,
    settings: RigSettings,
    grouper: Grouper<Rgb>,
    /// Things to report once (an unplug, the first bad frame of a camera).
    events: Vec<String>,
    reported_bad: Vec<bool>,
}

impl<D: CameraDevice> CameraRig<D> {
    pub fn new(cameras: Vec<RigCamera<D>>, settings: RigSettings) -> Self {
        let n = cameras.len();
        CameraRig {
            grouper: Grouper::new(n, settings.tolerance_ns),
            cameras,
            settings,
            events: Vec::new(),
            reported_bad: vec![false; n],
        }
    }

    pub fn names(&self) -> Vec<String> {
        self.cameras.iter().map(|c| c.name.clone()).collect()
    }

    pub fn counts(&self) -> &GroupCounts {
        self.grouper.counts()
    }

    /// What happened since the last call that deserves a log line.
    pub fn take_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }

    /// Reads until a frame set is complete. Ok(None): none formed within a bounded number of
    /// reads (frames keep missing); Err: a camera stalled past the timeout (`is_timeout`),
    /// failed, or was unplugged under `on_unplug = "stop"`, or every camera is gone.
    pub fn next_set(&mut self) -> Result<Option<CameraSet>, RigError> {
        let n = self.cameras.len();
        // Enough rounds to get past a few dropped sets, few enough to return within a tick or
        // two of the cameras' rate.
        for _ in 0..4 * n.max(1) + 4 {
            if let Some(g) = self.grouper.next_set() {
                return Ok(Some(CameraSet {
                    timestamp_ns: g.timestamp_ns,
                    spread_ns: g.spread_ns,
                    images: g
                        .frames
                        .into_iter()
                        .map(|f| f.map(|(_, img)| img))
                        .collect(),
                }));
            }
            for i in 0..n {
                if self.grouper.is_waiting_for(i) {
                    self.read(i)?;
                }
            }
        }
        Ok(None)
    }

    fn read(&mut self, i: usize) -> Result<(), RigError> {
        let cam = &mut self.cameras[i];
        let err = |err: DeviceError| RigError::Device {
            camera: cam.name.clone(),
            device: cam.device.clone(),
            err,
        };
        match cam.dev.next_frame(self.settings.timeout) {
            Ok(frame) => {
                let stamp = Stamp {
                    timestamp_ns: frame.timestamp_ns,
                    sequence: frame.sequence,
                };
                let (w, h) = (self.settings.width, self.settings.height);
                let img = if (frame.width, frame.height) != (w, h) {
                    Err(format!(
                        "a frame of {}x{} pixels, the rig's camera is {w}x{h}",
                        frame.width, frame.height
                    ))
                } else {
                    to_rgb(&frame).map_err(|e| e.to_string())
                };
                match img {
                    Ok(img) => {
                        self.grouper.push(i, stamp, img);
                    }
                    Err(msg) => {
                        self.grouper.counts_mut().cameras[i].bad_frames += 1;
                        if !std::mem::replace(&mut self.reported_bad[i], true) {
                            self.events.push(format!(
                                "camera '{}' ({}): frame {} dropped: {msg} (further bad frames are counted only)",
                                cam.name, cam.device, frame.sequence
                            ));
                        }
                    }
                }
                Ok(())
            }
            Err(e @ DeviceError::Timeout { .. }) => {
                self.grouper.counts_mut().cameras[i].timeouts += 1;
                Err(err(e))
            }
            Err(e @ DeviceError::Unplugged { .. }) => match self.settings.on_unplug {
                OnUnplug::Stop => Err(err(e)),
                OnUnplug::Continue => {
                    self.grouper.mark_gone(i);
                    self.events.push(format!(
                        "camera '{}' ({}) {e}: carrying on without it (its view is marked missing from now on)",
                        cam.name, cam.device
                    ));
                    if self.grouper.active() == 0 {
                        return Err(RigError::AllGone {
                            camera: cam.name.clone(),
                            device: cam.device.clone(),
                        });
                    }
                    Ok(())
                }
            },
            Err(e) => Err(err(e)),
        }
    }
}
