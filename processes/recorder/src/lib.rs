//! The recorder and the live view (issue 10): a consumer of a running rig, a process of its own
//! that attaches to the rig's services (never the other way round) and logs what it receives
//! to Foxglove's sinks — an MCAP file, the Foxglove WebSocket server, or both.
//!
//! Two kinds of channel ([`channels`]):
//! - native (`/handclay/…`): the rig's messages byte for byte, the schema naming the type and
//!   its layout version — what `handclay replay` reads back;
//! - Foxglove (`/camera/N`, `/voxels`, `/hand/…`, `/clay`): the schemas Foxglove shows without
//!   configuration ([`scene`]).
//!
//! The `foxglove` crate does the encoding, the MCAP writing (chunked, lz4 by default) and the
//! server, so a recording and the live view carry the same channels; the `mcap` crate reads
//! recordings back ([`reader`]), damaged ones too.

pub mod channels;
pub mod native;
pub mod paced;
pub mod reader;
pub mod record;
pub mod scene;
pub mod shape;
pub mod topics;
