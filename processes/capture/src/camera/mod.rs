//! Colour cameras: V4L2 devices (thin, in [`v4l_device`]) behind the [`CameraDevice`] trait, so
//! that everything above them — pixel-format conversion ([`formats`]), grouping the cameras'
//! frames into frame sets by driver timestamp ([`grouping`]), the rig of N cameras with its
//! unplug policy ([`rig`]) and the segmentation into silhouettes ([`source`]) — is tested with
//! recorded buffers and a scripted [`fake::FakeDevice`] on machines without cameras.
//!
//! Every blocking call here is bounded: a device read waits at most its timeout.

pub mod fake;
pub mod formats;
pub mod grouping;
pub mod images;
pub mod rig;
pub mod settings;
pub mod source;
pub mod v4l_device;

use std::time::Duration;

/// The pixel formats converted to colour images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// 8-bit luminance (FourCC `GREY`).
    Grey,
    /// 4:2:2 packed Y0 U Y1 V (`YUYV`).
    Yuyv,
    /// Motion JPEG: a JPEG per frame, Huffman tables possibly omitted (`MJPG`).
    Mjpeg,
    /// 8-bit R, G, B (`RGB3`).
    Rgb24,
}

impl PixelFormat {
    pub const ALL: [PixelFormat; 4] = [
        PixelFormat::Grey,
        PixelFormat::Yuyv,
        PixelFormat::Mjpeg,
        PixelFormat::Rgb24,
    ];

    pub fn fourcc(self) -> [u8; 4] {
        match self {
            PixelFormat::Grey => *b"GREY",
            PixelFormat::Yuyv => *b"YUYV",
            PixelFormat::Mjpeg => *b"MJPG",
            PixelFormat::Rgb24 => *b"RGB3",
        }
    }

    pub fn from_fourcc(fourcc: [u8; 4]) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.fourcc() == fourcc)
    }

    /// The name used in configs (`grey`, `yuyv`, `mjpeg`, `rgb24`).
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Grey => "grey",
            PixelFormat::Yuyv => "yuyv",
            PixelFormat::Mjpeg => "mjpeg",
            PixelFormat::Rgb24 => "rgb24",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Bytes of one row of `width` pixels (None: compressed).
    pub fn row_bytes(self, width: u32) -> Option<usize> {
        let w = width as usize;
        match self {
            PixelFormat::Grey => Some(w),
            PixelFormat::Yuyv => Some(2 * w),
            PixelFormat::Rgb24 => Some(3 * w),
            PixelFormat::Mjpeg => None,
        }
    }
}

/// A FourCC for messages: its four characters, or its bytes when they are not printable.
pub fn fourcc_text(fourcc: [u8; 4]) -> String {
    if fourcc.iter().all(|b| b.is_ascii_graphic() || *b == b' ') {
        String::from_utf8_lossy(&fourcc).into_owned()
    } else {
        format!("{fourcc:02x?}")
    }
}

/// One frame as the driver delivered it.
#[derive(Clone, Debug, PartialEq)]
pub struct RawFrame {
    pub fourcc: [u8; 4],
    pub width: u32,
    pub height: u32,
    /// Bytes per line of uncompressed formats (≥ the row's pixels; 0 = rows packed).
    pub stride: u32,
    /// The bytes the driver filled (`bytesused`).
    pub bytes: Vec<u8>,
    /// The driver's timestamp (ns; uvcvideo: CLOCK_MONOTONIC at the start of the frame).
    pub timestamp_ns: u64,
    /// The driver's frame counter (gaps: frames the driver dropped).
    pub sequence: u32,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DeviceError {
    /// No frame within the timeout: the camera stalled (or its frame rate is far lower).
    #[error("no frame within {waited_ms} ms")]
    Timeout { waited_ms: u64 },
    /// The device is gone (ENODEV / EIO / ENXIO: unplugged or its bus failed).
    #[error("unplugged ({detail})")]
    Unplugged { detail: String },
    /// The node exists but VIDIOC_QUERYCAP fails: not a V4L2 device at all.
    #[error("not a V4L2 device (VIDIOC_QUERYCAP failed: {detail})")]
    NotV4l2 { detail: String },
    /// A V4L2 device that cannot be captured from by streaming.
    #[error("a V4L2 device ({card}) without the {missing} capability: not a streaming camera")]
    Missing { card: String, missing: String },
    #[error("{op}: {detail}")]
    Io { op: &'static str, detail: String },
    /// The format or size the rig needs cannot be had.
    #[error("{0}")]
    Format(String),
}

/// A camera delivering frames. `next_frame` blocks at most `timeout`.
pub trait CameraDevice {
    fn next_frame(&mut self, timeout: Duration) -> Result<RawFrame, DeviceError>;
}

impl<D: CameraDevice + ?Sized> CameraDevice for Box<D> {
    fn next_frame(&mut self, timeout: Duration) -> Result<RawFrame, DeviceError> {
        (**self).next_frame(timeout)
    }
}
