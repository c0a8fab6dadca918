//! Native channels: the rig's messages byte for byte. A message is the fixed type's bytes (for
//! slice services: the user header's bytes, then the payload's). The schema names the type
//! with its layout version (`handclay.HandPoseMsg.v4`) and its sizes, so a reader refuses a
//! layout it does not know instead of misreading it.

use handclay_ipc_types::{
    ClaySettingsMsg, ClaySurfaceHeader, ClayTopologyHeader, FrameSetHeader, HandPoseMsg,
    HandShapeMsg, LeafRecord, NodeStats, OctreeHeader, Quad, SilhouetteSetHeader, Vertex,
};
use iceoryx2::prelude::ZeroCopySend;

/// Message encoding of the native channels.
pub const MESSAGE_ENCODING: &str = "handclay.repr-c";
/// Schema encoding: the schema's data is a small text naming the layout (see [`Layout::text`]).
pub const SCHEMA_ENCODING: &str = "handclay.layout";

/// A native message type: a fixed header (or the whole message) and, for slice services, the
/// payload's element type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub type_name: &'static str,
    pub size: usize,
    pub element: Option<(&'static str, usize)>,
}

fn name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: type_name only returns the string given to the derive.
    unsafe { <T as ZeroCopySend>::type_name() }
}

fn layout<T: ZeroCopySend>(element: Option<(&'static str, usize)>) -> Layout {
    Layout {
        type_name: name_of::<T>(),
        size: std::mem::size_of::<T>(),
        element,
    }
}

pub fn frames() -> Layout {
    layout::<FrameSetHeader>(Some(("u8", 1)))
}
pub fn silhouettes() -> Layout {
    layout::<SilhouetteSetHeader>(Some(("u8", 1)))
}
pub fn octree() -> Layout {
    layout::<OctreeHeader>(Some((name_of::<LeafRecord>(), 8)))
}
pub fn pose() -> Layout {
    layout::<HandPoseMsg>(None)
}
pub fn hand_shape() -> Layout {
    layout::<HandShapeMsg>(None)
}
pub fn clay_settings() -> Layout {
    layout::<ClaySettingsMsg>(None)
}
pub fn clay_surface() -> Layout {
    layout::<ClaySurfaceHeader>(Some((name_of::<Vertex>(), 12)))
}
/// A clay step's header without its surface (`/handclay/clay/steps`).
pub fn clay_step() -> Layout {
    layout::<ClaySurfaceHeader>(None)
}
pub fn clay_topology() -> Layout {
    layout::<ClayTopologyHeader>(Some((name_of::<Quad>(), 16)))
}
pub fn stats() -> Layout {
    layout::<NodeStats>(None)
}

impl Layout {
    /// The schema's data: `type=…`, `size=…` and, for slices, `element=… element_size=…`, one
    /// per line, little-endian `#[repr(C)]` as in `handclay-ipc-types`.
    pub fn text(&self) -> String {
        let mut s = format!(
            "type={}\nsize={}\nendian=little\nrepr=C\n",
            self.type_name, self.size
        );
        if let Some((e, n)) = self.element {
            s.push_str(&format!("element={e}\nelement_size={n}\n"));
        }
        s
    }
}

/// Why a native message could not be decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("schema '{found}' where '{expected}' was expected (another layout version?)")]
    Schema { expected: String, found: String },
    #[error("{what}: {len} bytes, expected {expected}")]
    Length {
        what: &'static str,
        len: usize,
        expected: String,
    },
}

/// The bytes of a padding-free `#[repr(C)]` message (every ipc type's size is asserted to be
/// the sum of its fields).
pub fn bytes_of<T: ZeroCopySend + Copy>(v: &T) -> &[u8] {
    // SAFETY: T is plain old data without padding (see ipc-types' size assertions).
    unsafe { std::slice::from_raw_parts(v as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// The bytes of a slice of padding-free `#[repr(C)]` records.
pub fn slice_bytes<T: ZeroCopySend + Copy>(v: &[T]) -> &[u8] {
    // SAFETY: as in bytes_of.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// A message type back from its bytes (`bytes` must be exactly its size).
pub fn read<T: ZeroCopySend + Copy>(bytes: &[u8], what: &'static str) -> Result<T, DecodeError> {
    if bytes.len() != std::mem::size_of::<T>() {
        return Err(DecodeError::Length {
            what,
            len: bytes.len(),
            expected: std::mem::size_of::<T>().to_string(),
        });
    }
    // SAFETY: the length matches, every bit pattern is a valid value of the ipc types (integers
    // and floats only), and read_unaligned needs no alignment.
    Ok(unsafe { std::ptr::read_unaligned(bytes.as_ptr() as *const T) })
}

/// Splits a slice message into its header and payload.
pub fn split<'a, T: ZeroCopySend + Copy>(
    bytes: &'a [u8],
    what: &'static str,
) -> Result<(T, &'a [u8]), DecodeError> {
    let n = std::mem::size_of::<T>();
    if bytes.len() < n {
        return Err(DecodeError::Length {
            what,
            len: bytes.len(),
            expected: format!("at least {n}"),
        });
    }
    Ok((read(&bytes[..n], what)?, &bytes[n..]))
}

/// Checks that a channel's schema is the layout this build reads.
pub fn check_schema(found: &str, expected: &Layout) -> Result<(), DecodeError> {
    if found != expected.type_name {
        return Err(DecodeError::Schema {
            expected: expected.type_name.to_string(),
            found: found.to_string(),
        });
    }
    Ok(())
}

/// A frame set back from its native message, checked for a payload of the stated size.
pub fn frame_set(bytes: &[u8]) -> Result<(FrameSetHeader, &[u8]), DecodeError> {
    let (h, px) = split::<FrameSetHeader>(bytes, "frame set")?;
    let want = h.cameras as usize * h.width as usize * h.height as usize;
    if px.len() != want {
        return Err(DecodeError::Length {
            what: "frame set images",
            len: px.len(),
            expected: want.to_string(),
        });
    }
    Ok((h, px))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_byte_for_byte() {
        let mut m = HandPoseMsg::zeroed();
        m.sequence = 42;
        m.dof[3] = -12.5;
        m.start_flags = 3;
        let b = bytes_of(&m).to_vec();
        let back: HandPoseMsg = read(&b, "pose").unwrap();
        assert_eq!(bytes_of(&back), &b[..]);
        assert!(read::<HandPoseMsg>(&b[1..], "pose").is_err());

        let h = FrameSetHeader {
            sequence: 9,
            cameras: 2,
            width: 3,
            height: 2,
            ..FrameSetHeader::default()
        };
        let mut msg = bytes_of(&h).to_vec();
        msg.extend_from_slice(&[7u8; 12]);
        let (h2, px) = frame_set(&msg).unwrap();
        assert_eq!((h2.sequence, px.len()), (9, 12));
        assert!(frame_set(&msg[..msg.len() - 1]).is_err());
        assert!(pose().text().contains("type=handclay.HandPoseMsg.v5"));
        assert!(check_schema("handclay.HandPoseMsg.v2", &pose()).is_err());
    }
}
