//! The V4L2 side, kept thin: open a node and check that it is a streaming capture device,
//! negotiate format, size and frame rate, fix the exposure, and stream memory-mapped buffers
//! (`v4l::io::mmap::Stream`) with a timeout on every dequeue. Everything else is above the
//! [`CameraDevice`] trait.

use super::{fourcc_text, CameraDevice, DeviceError, PixelFormat, RawFrame};
use std::path::{Path, PathBuf};
use std::time::Duration;
use v4l::buffer::Type;
use v4l::capability::Flags;
use v4l::framesize::FrameSizeEnum;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, FourCC};

/// The `/dev/video*` nodes of `dev_dir` (normally /dev), in number order.
pub fn list_devices(dev_dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dev_dir) else {
        return Vec::new();
    };
    let mut v: Vec<(u64, PathBuf)> = rd
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name.strip_prefix("video")?.parse::<u64>().ok()?;
            Some((n, e.path()))
        })
        .collect();
    v.sort();
    v.into_iter().map(|(_, p)| p).collect()
}

/// What `handclay cameras` shows of a device.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    pub path: String,
    pub driver: String,
    pub card: String,
    pub bus: String,
    pub version: String,
    pub formats: Vec<FormatInfo>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FormatInfo {
    pub fourcc: String,
    pub description: String,
    /// Converted by the capture stage.
    pub supported: bool,
    /// "640x480", or "160x120..1920x1080 step 8x8" for a stepwise range.
    pub sizes: Vec<String>,
}

fn io_error(op: &'static str, e: std::io::Error) -> DeviceError {
    match e.raw_os_error() {
        // ENODEV, ENXIO, EIO, ESHUTDOWN: the device went away (USB unplug, bus reset).
        Some(libc_errno) if [19, 6, 5, 108].contains(&libc_errno) => DeviceError::Unplugged {
            detail: format!("{op}: {e}"),
        },
        _ if e.kind() == std::io::ErrorKind::TimedOut => DeviceError::Timeout { waited_ms: 0 },
        _ => DeviceError::Io {
            op,
            detail: e.to_string(),
        },
    }
}

/// Opens `path` and checks it is a V4L2 device with VIDEO_CAPTURE and STREAMING: the v4l
/// crate opens any file (even /dev/null) without error, VIDIOC_QUERYCAP tells.
fn open_checked(path: &Path) -> Result<(Device, v4l::Capabilities), DeviceError> {
    if !path.exists() {
        return Err(DeviceError::Io {
            op: "open",
            detail: "no such device".into(),
        });
    }
    let dev = Device::with_path(path).map_err(|e| io_error("open", e))?;
    // The crate decodes the card's name as UTF-8 and panics otherwise: a broken driver must
    // not take the process with it.
    let caps = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| dev.query_caps()))
        .map_err(|_| DeviceError::NotV4l2 {
            detail: "the driver's names are not UTF-8".into(),
        })?
        .map_err(|e| DeviceError::NotV4l2 {
            detail: e.to_string(),
        })?;
    let missing: Vec<&str> = [
        (Flags::VIDEO_CAPTURE, "VIDEO_CAPTURE"),
        (Flags::STREAMING, "STREAMING"),
    ]
    .into_iter()
    .filter(|(f, _)| !caps.capabilities.contains(*f))
    .map(|(_, n)| n)
    .collect();
    if !missing.is_empty() {
        return Err(DeviceError::Missing {
            card: caps.card.clone(),
            missing: missing.join(" and "),
        });
    }
    Ok((dev, caps))
}

/// The device's identity, formats and frame sizes (refused like [`V4lCamera::open`] if it is
/// not a streaming camera).
pub fn probe(path: &Path) -> Result<DeviceInfo, DeviceError> {
    let (dev, caps) = open_checked(path)?;
    let mut formats = Vec::new();
    for f in dev
        .enum_formats()
        .map_err(|e| io_error("VIDIOC_ENUM_FMT", e))?
    {
        let sizes = dev
            .enum_framesizes(f.fourcc)
            .unwrap_or_default()
            .into_iter()
            .map(|s| match s.size {
                FrameSizeEnum::Discrete(d) => format!("{}x{}", d.width, d.height),
                FrameSizeEnum::Stepwise(s) => format!(
                    "{}x{}..{}x{} step {}x{}",
                    s.min_width,
                    s.min_height,
                    s.max_width,
                    s.max_height,
                    s.step_width,
                    s.step_height
                ),
            })
            .collect();
        formats.push(FormatInfo {
            fourcc: fourcc_text(f.fourcc.repr),
            description: f.description,
            supported: PixelFormat::from_fourcc(f.fourcc.repr).is_some(),
            sizes,
        });
    }
    let (a, b, c) = caps.version;
    Ok(DeviceInfo {
        path: path.display().to_string(),
        driver: caps.driver,
        card: caps.card,
        bus: caps.bus,
        version: format!("{a}.{b}.{c}"),
        formats,
    })
}

/// What the rig asks of a camera.
#[derive(Clone, Debug)]
pub struct V4lSettings {
    pub width: u32,
    pub height: u32,
    /// None: the first the device offers of YUYV, MJPEG, RGB24, GREY (colour first; YUYV
    /// needs no decoding).
    pub format: Option<PixelFormat>,
    pub fps: Option<f64>,
    /// Fixed exposure (µs); None leaves the driver's automatic exposure.
    pub exposure_us: Option<u32>,
    /// Driver buffers (≥ 2): more absorb a late reader, fewer keep the frames fresh.
    pub buffers: u32,
}

/// A streaming V4L2 camera.
pub struct V4lCamera {
    path: String,
    /// Some until dropped (see Drop).
    stream: Option<v4l::io::mmap::Stream<'static>>,
    pub format: PixelFormat,
    pub width: u32,
    pub height: u32,
    pub stride: u32,
}

impl V4lCamera {
    /// Opens and configures the camera. Returns warnings for what the driver would not do
    /// (frame rate, exposure): those are not errors; a format or size it cannot give is.
    pub fn open(path: &Path, s: &V4lSettings) -> Result<(Self, Vec<String>), DeviceError> {
        let (dev, _caps) = open_checked(path)?;
        let name = path.display().to_string();
        let offered: Vec<[u8; 4]> = dev
            .enum_formats()
            .map_err(|e| io_error("VIDIOC_ENUM_FMT", e))?
            .into_iter()
            .map(|f| f.fourcc.repr)
            .collect();
        let wanted: Vec<PixelFormat> = match s.format {
            Some(f) => vec![f],
            None => [
                PixelFormat::Yuyv,
                PixelFormat::Mjpeg,
                PixelFormat::Rgb24,
                PixelFormat::Grey,
            ]
            .into_iter()
            .filter(|f| offered.contains(&f.fourcc()))
            .collect(),
        };
        let offered_text = offered
            .iter()
            .map(|f| fourcc_text(*f))
            .collect::<Vec<_>>()
            .join(", ");
        let mut chosen = None;
        let mut tried = Vec::new();
        for f in &wanted {
            let want = v4l::Format::new(s.width, s.height, FourCC::new(&f.fourcc()));
            match dev.set_format(&want) {
                Ok(got)
                    if got.fourcc.repr == f.fourcc()
                        && (got.width, got.height) == (s.width, s.height) =>
                {
                    chosen = Some((*f, got));
                    break;
                }
                Ok(got) => tried.push(format!(
                    "{} {}x{} gave {} {}x{}",
                    f.name(),
                    s.width,
                    s.height,
                    fourcc_text(got.fourcc.repr),
                    got.width,
                    got.height
                )),
                Err(e) => tried.push(format!("{}: {e}", f.name())),
            }
        }
        let Some((format, got)) = chosen else {
            return Err(DeviceError::Format(format!(
                "cannot capture {}x{} in {} (the device offers {}{}{})",
                s.width,
                s.height,
                match s.format {
                    Some(f) => f.name().to_string(),
                    None => "yuyv, mjpeg, rgb24 or grey".into(),
                },
                if offered_text.is_empty() {
                    "no formats"
                } else {
                    &offered_text
                },
                if tried.is_empty() { "" } else { "; " },
                tried.join("; ")
            )));
        };
        let mut warnings = Vec::new();
        if let Some(fps) = s.fps {
            let interval = v4l::Fraction::new(1000, (fps * 1000.0).round() as u32);
            match dev.set_params(&v4l::video::capture::Parameters::new(interval)) {
                Ok(p) if p.interval.numerator > 0 && p.interval.denominator > 0 => {
                    let got = p.interval.denominator as f64 / p.interval.numerator as f64;
                    if (got - fps).abs() > 0.01 * fps {
                        warnings.push(format!(
                            "{name}: asked for {fps} fps, the driver runs {got:.2}"
                        ));
                    }
                }
                Ok(_) => {}
                Err(e) => warnings.push(format!("{name}: cannot set {fps} fps: {e}")),
            }
        }
        if let Some(us) = s.exposure_us {
            // V4L2_EXPOSURE_MANUAL = 1; V4L2_CID_EXPOSURE_ABSOLUTE counts 100 µs.
            let manual = v4l::Control {
                id: v4l::v4l_sys::V4L2_CID_EXPOSURE_AUTO,
                value: v4l::control::Value::Integer(1),
            };
            let absolute = v4l::Control {
                id: v4l::v4l_sys::V4L2_CID_EXPOSURE_ABSOLUTE,
                value: v4l::control::Value::Integer((us as i64 / 100).max(1)),
            };
            if let Err(e) = dev.set_control(manual) {
                warnings.push(format!(
                    "{name}: cannot switch the exposure to manual ({e}): it stays automatic"
                ));
            } else if let Err(e) = dev.set_control(absolute) {
                warnings.push(format!("{name}: cannot set the exposure to {us} µs ({e})"));
            }
        }
        let mut stream =
            v4l::io::mmap::Stream::with_buffers(&dev, Type::VideoCapture, s.buffers.max(2))
                .map_err(|e| io_error("VIDIOC_REQBUFS/mmap", e))?;
        stream.set_timeout(Duration::from_secs(1));
        Ok((
            V4lCamera {
                path: name,
                stream: Some(stream),
                format,
                width: got.width,
                height: got.height,
                stride: got.stride,
            },
            warnings,
        ))
    }

    pub fn path(&self) -> &str {
        &self.path
    }
}

impl CameraDevice for V4lCamera {
    fn next_frame(&mut self, timeout: Duration) -> Result<RawFrame, DeviceError> {
        let Some(stream) = self.stream.as_mut() else {
            return Err(DeviceError::Io {
                op: "read",
                detail: "the stream is closed".into(),
            });
        };
        // poll(2) takes milliseconds as an i32 (the crate unwraps the conversion).
        let timeout = timeout.clamp(Duration::from_millis(1), Duration::from_secs(600));
        stream.set_timeout(timeout);
        let (buf, meta) =
            CaptureStream::next(stream).map_err(|e| match io_error("VIDIOC_DQBUF", e) {
                DeviceError::Timeout { .. } => DeviceError::Timeout {
                    waited_ms: timeout.as_millis() as u64,
                },
                e => e,
            })?;
        let used = (meta.bytesused as usize).min(buf.len());
        let ts = meta.timestamp;
        Ok(RawFrame {
            fourcc: self.format.fourcc(),
            width: self.width,
            height: self.height,
            stride: if self.format == PixelFormat::Mjpeg {
                0
            } else {
                self.stride
            },
            bytes: buf[..used].to_vec(),
            timestamp_ns: (ts.sec.max(0) as u64) * 1_000_000_000 + (ts.usec.max(0) as u64) * 1000,
            sequence: meta.sequence,
        })
    }
}

impl Drop for V4lCamera {
    fn drop(&mut self) {
        // The crate's Stream panics when VIDIOC_STREAMOFF fails with anything but ENODEV (a
        // device half gone): contained here, so closing a broken camera never aborts the stage.
        if let Some(stream) = self.stream.take() {
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || drop(stream)));
        }
    }
}
