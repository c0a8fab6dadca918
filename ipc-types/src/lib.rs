//! Message layouts for the rig's processes (issue 5): what capture, carve, fit, clay and the
//! supervisor pass to each other through iceoryx2 shared memory.
//!
//! Every type is `#[repr(C)]`, pointer- and heap-free, derives iceoryx2's `ZeroCopySend` and
//! carries an explicit `type_name` ending in a layout version (`…v1`). iceoryx2 refuses to
//! connect ports whose type names or sizes differ, so a changed layout must get a new version:
//! a stale process then fails to attach instead of misreading bytes. Fixed-size types have their
//! size checked at compile time.
//!
//! Bulk data travels as slice payloads behind a fixed user header:
//! - frames: [`FrameSetHeader`] + `[u8]` (camera-major, row-major, one byte per pixel),
//! - voxels: [`OctreeHeader`] + `[LeafRecord]` (the carver's leaf list: inner = BLACK leaves,
//!   outer = BLACK + GRAY leaves),
//! - clay: [`ClaySurfaceHeader`] + `[Vertex]` (positions only); its fixed topology is
//!   [`ClayTopologyHeader`] + `[Quad]`, published once with history so late subscribers get it.
//!
//! Fixed messages: [`HandPoseMsg`] (31 DOF, 25 keypoints, wrist pose, convergence, tracking
//! state, stage stamps), [`NodeStats`] (per-process counters) and the control event ids.

pub mod ports;
pub mod running;

use iceoryx2::prelude::ZeroCopySend;

/// DOF of the hand model (25 finger/thumb joint angles + 6 wrist DOF), degrees and mm.
pub const N_DOF: usize = 31;
/// Keypoints of the skeleton (wrist, thumb 4, fingers 4 × 5).
pub const N_KEYPOINTS: usize = 25;
/// Cameras a frame set can hold (the largest shipped rig, poly20).
pub const MAX_CAMERAS: usize = 20;
// `missing_views` has one bit per camera.
const _: () = assert!(MAX_CAMERAS <= 32);

/// Pixel formats of a frame set's images.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// One byte per pixel, 0 = background, 255 = silhouette (what carving takes).
    Mask8 = 1,
    /// One byte per pixel, grey levels (a future camera source, thresholded before carving).
    Gray8 = 2,
}

impl PixelFormat {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(PixelFormat::Mask8),
            2 => Some(PixelFormat::Gray8),
            _ => None,
        }
    }
}

/// User header of a frame set; the payload is `cameras × height × width` bytes, camera-major.
/// v2: `missing_views` (was reserved, always 0 in v1).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("handclay.FrameSetHeader.v2")]
pub struct FrameSetHeader {
    /// Frame number from capture start (gaps seen by a subscriber are dropped frames).
    pub sequence: u64,
    /// When the images were taken, CLOCK_MONOTONIC ns (system-wide, comparable across processes).
    pub capture_ns: u64,
    /// When capture sent the sample (after filling it), CLOCK_MONOTONIC ns.
    pub published_ns: u64,
    pub cameras: u32,
    pub width: u32,
    pub height: u32,
    /// [`PixelFormat`] as u32.
    pub pixel_format: u32,
    /// 1 when `truth_dof` holds the simulator's true pose of this frame, else 0.
    pub truth_valid: u32,
    /// Bit c set: camera c has no image in this set (unplugged under `on_unplug = "continue"`);
    /// its bytes are zero and mean "unknown", not "nothing there": carve and fit use only the
    /// other views.
    pub missing_views: u32,
    /// Ground truth (simulated source only), DOF_NAMES order: degrees, wrist translation mm.
    pub truth_dof: [f64; N_DOF],
}
const _: () = assert!(core::mem::size_of::<FrameSetHeader>() == 296);

impl FrameSetHeader {
    /// Camera `c` has no image in this set.
    pub fn is_missing(&self, c: usize) -> bool {
        view_missing(self.missing_views, c)
    }
}

/// Bit `c` of a `missing_views` mask (cameras beyond 32 cannot be marked: never missing).
pub fn view_missing(missing_views: u32, c: usize) -> bool {
    u32::try_from(c)
        .ok()
        .and_then(|c| missing_views.checked_shr(c))
        .is_some_and(|b| b & 1 != 0)
}

/// One carved leaf, byte-identical to `handclay_carve::Leaf` (8 bytes, no padding).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("handclay.LeafRecord.v1")]
pub struct LeafRecord {
    pub x: u16,
    pub y: u16,
    pub z: u16,
    /// Level of the leaf (≤ the octree's level).
    pub level: u8,
    /// 2 = BLACK (inner and outer model), 1 = GRAY (outer model only).
    pub color: u8,
}
const _: () = assert!(core::mem::size_of::<LeafRecord>() == 8);

/// User header of a carved octree; the payload is its `leaves` leaf records.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("handclay.OctreeHeader.v2")]
pub struct OctreeHeader {
    /// Sequence of the frame set it was carved from.
    pub sequence: u64,
    pub capture_ns: u64,
    pub frame_published_ns: u64,
    /// Carve took the frame set / sent this sample (CLOCK_MONOTONIC ns).
    pub carve_start_ns: u64,
    pub carve_done_ns: u64,
    /// Minimum corner and side of the root cube (mm).
    pub origin: [f64; 3],
    pub side: f64,
    pub level: u32,
    /// Bit 0: space outside an image is unknown rather than empty.
    pub flags: u32,
    pub leaves: u64,
    pub black_leaves: u64,
    /// Hand-over cost of the frame set: carve took it this long after it was both sent and
    /// carve was free (wake-up + receive; queueing behind carve's previous frame excluded).
    pub frames_handover_ns: u64,
    pub truth_valid: u32,
    pub _reserved: u32,
    pub truth_dof: [f64; N_DOF],
    /// v2: the wrist plane a seen forearm was cut at before carving ([`WristCut`]; none: the
    /// views were carved whole).
    pub wrist_cut: WristCut,
}
const _: () = assert!(core::mem::size_of::<OctreeHeader>() == 408);

/// The plane a frame's seen forearm was cut off at (mm, world frame; `normal` points into the
/// arm). Carve cuts when a silhouette leaves its image; what it cut is carried with the
/// silhouettes, the octree and the pose, so a replay cuts the same. All zero: no cut.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("handclay.WristCut.v1")]
pub struct WristCut {
    pub point: [f64; 3],
    pub normal: [f64; 3],
}

impl WristCut {
    /// Whether a cut was made (a non-zero normal).
    pub fn is_cut(&self) -> bool {
        self.normal.iter().any(|&v| v != 0.0)
    }
}

/// `SilhouetteSetHeader::flags` bits.
pub mod silhouette_flags {
    /// The forearm was cut (`wrist_cut`): inside pixels of value [`UNKNOWN_PX`] are unknown
    /// (arm, or hand seen over the arm), the others (255) surely hand.
    pub const UNKNOWN_MARKED: u32 = 1;
    /// An inside pixel that is unknown, under [`UNKNOWN_MARKED`].
    pub const UNKNOWN_PX: u8 = 128;
}

/// User header of a frame set's silhouettes as fit reads them: per camera the silhouette's
/// bounding box; the payload holds each box's pixels in turn (row-major, one byte each, 1
/// inside). A hand's boxes are ~50–100 kB for 4 cameras instead of 1.2 MB of images. Carve
/// sends it as soon as the silhouettes are prepared, before carving the octree: fit tracks
/// from it without waiting for the octree, so it carries the frame's stamps and truth too.
/// v3: `missing_views`, as in the frame set. v4: `flags` and `wrist_cut`, the forearm cut.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("handclay.SilhouetteSetHeader.v4")]
pub struct SilhouetteSetHeader {
    /// Sequence of the frame set (the octree of the same frame has the same sequence).
    pub sequence: u64,
    /// As in [`OctreeHeader`]; `sent_ns`: carve sent this sample (before carving).
    pub capture_ns: u64,
    pub frame_published_ns: u64,
    pub carve_start_ns: u64,
    pub sent_ns: u64,
    pub frames_handover_ns: u64,
    pub cameras: u32,
    /// Image size.
    pub width: u32,
    pub height: u32,
    pub truth_valid: u32,
    /// The frame set's `missing_views`: these cameras had no image (their boxes are empty and
    /// mean "unknown", not "nothing seen").
    pub missing_views: u32,
    /// [`silhouette_flags`] bits.
    pub flags: u32,
    pub truth_dof: [f64; N_DOF],
    /// Per camera (x0, y0, x1, y1), inclusive; x1 < x0 when the camera sees nothing.
    pub boxes: [[u32; 4]; MAX_CAMERAS],
    /// Where a seen forearm was cut off (none: the silhouettes are whole).
    pub wrist_cut: WristCut,
}
const _: () =
    assert!(core::mem::size_of::<SilhouetteSetHeader>() == 72 + 8 * N_DOF + 16 * MAX_CAMERAS + 48);

impl Default for SilhouetteSetHeader {
    fn default() -> Self {
        SilhouetteSetHeader {
            sequence: 0,
            capture_ns: 0,
            frame_published_ns: 0,
            carve_start_ns: 0,
            sent_ns: 0,
            frames_handover_ns: 0,
            cameras: 0,
            width: 0,
            height: 0,
            truth_valid: 0,
            missing_views: 0,
            flags: 0,
            truth_dof: [0.0; N_DOF],
            boxes: [[0; 4]; MAX_CAMERAS],
            wrist_cut: WristCut::default(),
        }
    }
}

impl SilhouetteSetHeader {
    /// Camera `c` had no image in the frame set.
    pub fn is_missing(&self, c: usize) -> bool {
        view_missing(self.missing_views, c)
    }

    /// Cameras of the set that had an image.
    pub fn present_views(&self) -> usize {
        (0..(self.cameras as usize).min(MAX_CAMERAS))
            .filter(|&c| !self.is_missing(c))
            .count()
    }

    /// Bytes of camera c's box in the payload.
    pub fn box_len(&self, c: usize) -> usize {
        let [x0, y0, x1, y1] = self.boxes[c];
        if x1 < x0 || y1 < y0 {
            0
        } else {
            ((x1 - x0 + 1) * (y1 - y0 + 1)) as usize
        }
    }

    /// The payload's length for this header.
    pub fn payload_len(&self) -> usize {
        (0..(self.cameras as usize).min(MAX_CAMERAS))
            .map(|c| self.box_len(c))
            .sum()
    }
}

/// Tracking state in a [`HandPoseMsg`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackingState {
    /// No trusted pose: the pose fields must not be used.
    Searching = 0,
    Tracking = 1,
    /// The hand is followed, but the hand model does not fit it yet (`MODEL_MISMATCH`: the
    /// shape is being calibrated, `HandShapeMsg`): the pose fields must not be trusted.
    Following = 2,
}

/// Why a pose is not trusted (`lost_reason`).
pub mod lost_reason {
    pub const NONE: u32 = 0;
    pub const EMPTY_MODEL: u32 = 1;
    /// The voxel methods' judgement: the model lies outside the voxels, or leaves them
    /// unexplained.
    pub const POOR_FIT: u32 = 2;
    pub const NOT_FINITE: u32 = 3;
    /// The fitted hand disagrees with the silhouettes (`unexplained`, `spurious`).
    pub const MISMATCH: u32 = 4;
    /// No trusted pose yet: a search for the hand is running (the pose fields are stale).
    pub const SEARCHING: u32 = 5;
    /// The hand is too far out of the views to be placed (one camera sees most of it).
    pub const OUT_OF_VIEW: u32 = 6;
    /// The fitted hand's centre lies outside the carving cube: it has left the workspace.
    pub const OUTSIDE_WORKSPACE: u32 = 7;
    /// A silhouette fills its whole image: no hand can match it (an inverted mask, a
    /// camera facing a lamp).
    pub const WHOLE_VIEW: u32 = 8;
    /// Fewer than two cameras have an image (the others are unplugged): one view cannot
    /// place a hand in depth.
    pub const TOO_FEW_VIEWS: u32 = 9;
    /// The pose agrees with the silhouettes, but the hand model does not fit this hand (a
    /// plausible other shape would move the joints more than the test allows): followed,
    /// not trusted, until the shape is calibrated.
    pub const MODEL_MISMATCH: u32 = 10;

    /// A short name for logs and reports ("unknown" for a value this build does not know).
    pub fn name(reason: u32) -> &'static str {
        match reason {
            NONE => "none",
            EMPTY_MODEL => "empty_model",
            POOR_FIT => "poor_fit",
            NOT_FINITE => "not_finite",
            MISMATCH => "mismatch",
            SEARCHING => "searching",
            OUT_OF_VIEW => "out_of_view",
            OUTSIDE_WORKSPACE => "outside_workspace",
            WHOLE_VIEW => "whole_view",
            TOO_FEW_VIEWS => "too_few_views",
            MODEL_MISMATCH => "model_mismatch",
            _ => "unknown",
        }
    }
}

/// Chains in `observed` bit order: bit c is chain c.
pub const CHAINS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];

/// Bits of [`HandPoseMsg::start_flags`].
pub mod start_flags {
    /// `start_last` holds the tracker's last trusted pose.
    pub const LAST: u32 = 1;
    /// `start_previous` holds the one before it (the prediction extrapolates the change).
    pub const PREVIOUS: u32 = 2;
    /// The fit caught up with a pose found by a search on an older frame (larger budget).
    pub const CATCH_UP: u32 = 4;
    /// The pose was fitted on the frame's octree (voxel path), not its silhouettes alone.
    pub const ON_VOXELS: u32 = 8;
    /// `start_last` was found by a search and not yet confirmed by a trusted fit
    /// (`handclay_fit::tracking::FOUND_HOLD_FRAMES`): carve cuts a seen forearm at its wrist.
    pub const FOUND: u32 = 16;
    /// The tracker's last shape test found a mismatch not yet confirmed by a second one
    /// (`handclay_fit::tracking::StartState::unconfirmed`).
    pub const SHAPE_UNCONFIRMED: u32 = 32;
}

/// The fitted hand of one frame, with the stamps of every stage for latency per stage, and
/// the tracker's state the fit started from: with the frame set, all a replay needs to refit
/// this frame to the same pose (searches run beside the tracker, so the live state cannot be
/// re-derived from the poses alone).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("handclay.HandPoseMsg.v5")]
pub struct HandPoseMsg {
    pub sequence: u64,
    /// Stage stamps, CLOCK_MONOTONIC ns: capture took the images / sent them; carve took them /
    /// sent what fit fitted (the silhouettes, or the octree when fit ran on voxels); fit took
    /// that / sent this pose.
    pub capture_ns: u64,
    pub frame_published_ns: u64,
    pub carve_start_ns: u64,
    pub carve_done_ns: u64,
    pub fit_start_ns: u64,
    pub fit_done_ns: u64,
    /// Hand-over costs (wake-up + receive, queueing excluded) of the frame set and the octree.
    pub frames_handover_ns: u64,
    pub octree_handover_ns: u64,
    /// DOF_NAMES order: 25 joint angles (degrees), wrist rotation (degrees), translation (mm).
    pub dof: [f64; N_DOF],
    /// Joint positions (mm, world frame), KEYPOINT_NAMES order.
    pub keypoints: [[f64; 3]; N_KEYPOINTS],
    /// Wrist frame: rotation (row-major 3×3) and translation (mm).
    pub wrist_rotation: [f64; 9],
    pub wrist_translation: [f64; 3],
    /// Per DOF: % of the surface points of the links it moves inside the outer model.
    pub convergence: [f64; N_DOF],
    pub outside_fraction: f64,
    /// Ground truth error when the source is simulated: mean and max keypoint error (mm).
    pub truth_mean_error_mm: f64,
    pub truth_max_error_mm: f64,
    /// [`TrackingState`] as u32.
    pub tracking_state: u32,
    /// [`lost_reason`] constant.
    pub lost_reason: u32,
    pub iterations: u32,
    pub truth_valid: u32,
    /// Bit c set: chain c (`CHAINS`) is seen by some camera. A clear bit means no silhouette
    /// says where that finger is: its angles are the prediction's, not measured.
    pub observed: u32,
    /// v5: the hand model this pose was fitted with: 0 the rig's hand file, n the n-th shape
    /// the online calibration published ([`HandShapeMsg::version`]); keypoints are that hand's.
    pub shape_version: u32,
    /// Worst view's share of silhouette pixels the fitted hand leaves unexplained, and of the
    /// drawn hand's pixels outside the silhouette (the confidence; 0 without silhouettes).
    pub unexplained: f64,
    pub spurious: f64,
    /// The tracker before this fit: [`start_flags`] bits, its last pose and the one before.
    pub start_flags: u32,
    pub _reserved2: u32,
    pub start_last: [f64; N_DOF],
    pub start_previous: [f64; N_DOF],
    /// v4: where carve cut the frame's seen forearm off before this fit (none: not cut).
    pub wrist_cut: WristCut,
    /// v5: the tracker's frame count before this fit and the shape test's last shift (mm;
    /// NaN: none yet): which frames run the test and what the others inherit (replay).
    pub start_frames: u64,
    pub start_shift_mm: f64,
}
const _: () = assert!(core::mem::size_of::<HandPoseMsg>() == 1336 + 16 * N_DOF + 48 + 16);

impl HandPoseMsg {
    pub fn zeroed() -> Self {
        HandPoseMsg {
            sequence: 0,
            capture_ns: 0,
            frame_published_ns: 0,
            carve_start_ns: 0,
            carve_done_ns: 0,
            fit_start_ns: 0,
            fit_done_ns: 0,
            frames_handover_ns: 0,
            octree_handover_ns: 0,
            dof: [0.0; N_DOF],
            keypoints: [[0.0; 3]; N_KEYPOINTS],
            wrist_rotation: [0.0; 9],
            wrist_translation: [0.0; 3],
            convergence: [0.0; N_DOF],
            outside_fraction: 0.0,
            truth_mean_error_mm: 0.0,
            truth_max_error_mm: 0.0,
            tracking_state: TrackingState::Searching as u32,
            lost_reason: lost_reason::NONE,
            iterations: 0,
            truth_valid: 0,
            observed: 0,
            shape_version: 0,
            unexplained: 0.0,
            spurious: 0.0,
            start_flags: 0,
            _reserved2: 0,
            start_last: [0.0; N_DOF],
            start_previous: [0.0; N_DOF],
            wrist_cut: WristCut::default(),
            start_frames: 0,
            start_shift_mm: f64::NAN,
        }
    }

    /// Whether chain c (`CHAINS`) is seen by some camera.
    pub fn chain_observed(&self, c: usize) -> bool {
        c < 5 && self.observed & (1 << c) != 0
    }

    pub fn is_tracking(&self) -> bool {
        self.tracking_state == TrackingState::Tracking as u32
    }
}

/// Shape parameters of the hand model (`handclay_geometry::hand::shape`): scale, palm, bones,
/// sections, thumb CM.
pub const N_SHAPE: usize = 31;

/// The hand's shape as the fit's online calibration has it: published by fit when its model
/// changes (history 1: a consumer that comes later gets the current one). Consumers that
/// build a hand (the clay's tools) build `shape` on the rig's hand file; the pose messages
/// name the version they were fitted with; a replay restores the belief from `info`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("handclay.HandShapeMsg.v1")]
pub struct HandShapeMsg {
    /// The model's version (1, 2, …; the poses' `shape_version`).
    pub version: u32,
    /// 1 once the shape has settled (the last calibration batch is in).
    pub settled: u32,
    /// The first frame set (sequence) fitted with this version.
    pub sequence: u64,
    /// Frames the calibration was offered so far, and the count when it settled (0: not yet).
    pub frames: u64,
    pub settled_at: u64,
    /// Bit j: shape parameter j is constrained by the frames (after the last batch; the others
    /// keep the starting hand's proportion).
    pub constrained: u64,
    pub keyframes: u32,
    pub batches: u32,
    /// The shape relative to the rig's hand file (log factors; the thumb CM's offsets in mm).
    pub shape: [f64; N_SHAPE],
    /// What each parameter stands for, measured (the scale as a factor, the rest mm), and its
    /// standard deviation.
    pub dimensions: [f64; N_SHAPE],
    pub sigma: [f64; N_SHAPE],
    /// The belief's information matrix (row-major, N_SHAPE × N_SHAPE).
    pub info: [f64; N_SHAPE * N_SHAPE],
}
const _: () =
    assert!(core::mem::size_of::<HandShapeMsg>() == 48 + 8 * (3 * N_SHAPE + N_SHAPE * N_SHAPE));

impl HandShapeMsg {
    pub fn zeroed() -> Self {
        HandShapeMsg {
            version: 0,
            settled: 0,
            sequence: 0,
            frames: 0,
            settled_at: 0,
            constrained: 0,
            keyframes: 0,
            batches: 0,
            shape: [0.0; N_SHAPE],
            dimensions: [0.0; N_SHAPE],
            sigma: [0.0; N_SHAPE],
            info: [0.0; N_SHAPE * N_SHAPE],
        }
    }
}

/// One clay surface position (mm), f32 to halve the bandwidth: the clay is displayed, not
/// re-solved, from these.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("handclay.Vertex.v1")]
pub struct Vertex {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}
const _: () = assert!(core::mem::size_of::<Vertex>() == 12);

/// One quad of the clay's fixed topology (indices into the surface positions).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("handclay.Quad.v1")]
pub struct Quad {
    pub v: [u32; 4],
}
const _: () = assert!(core::mem::size_of::<Quad>() == 16);

/// User header of the clay surface; payload: `vertices` [`Vertex`] records.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("handclay.ClaySurfaceHeader.v3")]
pub struct ClaySurfaceHeader {
    /// Pose sequence that drove this step.
    pub sequence: u64,
    pub capture_ns: u64,
    pub pose_received_ns: u64,
    pub step_done_ns: u64,
    /// Wall time of `Clay::step` (ns).
    pub step_ns: u64,
    /// The surface clay's: bumped whenever the topology changes (never, for now); matches
    /// [`ClayTopologyHeader`]. [`CLAY_TRIANGLE_SOUP`]: the volume clay's, whose surface
    /// changes its topology every step — every three vertices are one triangle (outward,
    /// counter-clockwise), no topology message; a step without a fresh surface (it is sent
    /// at most 5 times a second) comes with no vertices.
    pub topology_version: u32,
    pub vertices: u32,
    /// Data points the tools moved in this step.
    pub moved: u32,
    /// Steps applied to the clay so far, this one included (the journal's count): a restarted
    /// clay resumes at the step of its last published surface or later — nothing lost.
    pub step: u32,
    pub volume_mm3: f64,
    /// v3: the step's tool ([`clay_tool`]) and the wheel's turn in it (degrees): the settings
    /// `handclay clay set` changes while the rig runs, so that a replay steps the same way.
    pub tool: u32,
    pub _reserved: u32,
    pub wheel_deg: f64,
    /// v3: the pose the step swept from (to `sequence`): a replay steps between the same two.
    pub prev_sequence: u64,
    /// v3: [`vertices_fnv`] of the surface sent with it (the volume clay: its grid's
    /// fingerprint, sent or not): a replay compares its clay with the
    /// live one from the headers alone (recorded with the poses; the surfaces are large).
    pub surface_fnv: u64,
}
const _: () = assert!(core::mem::size_of::<ClaySurfaceHeader>() == 96);

/// [`ClaySurfaceHeader::topology_version`] of a volume clay's surface: triangles, three
/// vertices each (not 0, which a header left at its default would claim).
pub const CLAY_TRIANGLE_SOUP: u32 = u32::MAX;

/// FNV-1a over the vertices' little-endian bytes.
pub fn vertices_fnv(vertices: &[Vertex]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in vertices {
        for c in [v.x, v.y, v.z] {
            for b in c.to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// [`ClaySurfaceHeader::tool`] and [`ClaySettingsMsg::tool`].
pub mod clay_tool {
    pub const FINGERS: u32 = 0;
    pub const PALM: u32 = 1;
}

/// The clay's tool and wheel, changed while the rig runs (`handclay clay set`): the clay
/// publishes the config's at start and applies any newer version from its next step on, and
/// publishes it again with `from_sequence` (history 1: a setter reads the current settings
/// before changing one of them; the recorder keeps every version for replay).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("handclay.ClaySettingsMsg.v1")]
pub struct ClaySettingsMsg {
    /// Increases with every change (the clay's own start: 1).
    pub version: u64,
    pub tool: u32,
    /// 1: published by the clay as applied (from `from_sequence` on); 0: asked for by a setter.
    pub applied: u32,
    pub wheel_deg_per_s: f64,
    /// Set by the clay when it applies them: the first pose (sequence) it stepped with them
    /// (0 from a setter, or for the settings the clay started with); a replay applies each
    /// from there on.
    pub from_sequence: u64,
}
const _: () = assert!(core::mem::size_of::<ClaySettingsMsg>() == 32);

/// User header of the clay's topology; payload: `quads` [`Quad`] records.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("handclay.ClayTopologyHeader.v1")]
pub struct ClayTopologyHeader {
    pub topology_version: u32,
    pub vertices: u32,
    pub quads: u64,
}
const _: () = assert!(core::mem::size_of::<ClayTopologyHeader>() == 16);

/// Which process a [`NodeStats`] comes from.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Capture = 0,
    Carve = 1,
    Fit = 2,
    Clay = 3,
}

pub const STAGES: [Stage; 4] = [Stage::Capture, Stage::Carve, Stage::Fit, Stage::Clay];

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Capture => "capture",
            Stage::Carve => "carve",
            Stage::Fit => "fit",
            Stage::Clay => "clay",
        }
    }

    pub fn from_u32(v: u32) -> Option<Self> {
        STAGES.get(v as usize).copied()
    }
}

/// Counters a process publishes a few times a second (cumulative since it started).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("handclay.NodeStats.v2")]
pub struct NodeStats {
    /// [`Stage`] as u32.
    pub stage: u32,
    pub pid: u32,
    pub stamp_ns: u64,
    /// Samples taken from the input / sent on the output.
    pub received: u64,
    pub sent: u64,
    /// Inputs never processed: sequence gaps (overwritten in the buffer) plus samples skipped
    /// to take the newest.
    pub dropped: u64,
    /// Time spent working (not waiting), and in the last step (ns).
    pub busy_ns: u64,
    pub last_step_ns: u64,
    /// Capture from colour images: time spent segmenting them (ns) and views segmented, both
    /// cumulative; 0 for the other stages and sources.
    pub segment_ns: u64,
    pub segment_views: u64,
    /// …and the lowest view confidence of the last frame set, in ‰ (1000: every pixel told
    /// apart; see handclay_capture::segment::adaptive::ViewReport).
    pub segment_min_confidence_permille: u32,
    pub reserved: u32,
}
const _: () = assert!(core::mem::size_of::<NodeStats>() == 80);

/// Event ids on a rig's control event service.
pub mod control {
    /// Every process finishes its current step, cleans up and exits 0.
    pub const STOP: usize = 1;
    /// The capture stage learns its background again from the next frame sets (the hand out
    /// of view; `[capture.segment] relearn_frames` of them).
    pub const RELEARN_BACKGROUND: usize = 2;
}

/// Event ids on a data service's "ready" event: a new sample was sent.
pub const EVENT_SAMPLE_SENT: usize = 1;
/// Carve is ready for a frame set (paces an unthrottled capture: it renders one on request).
pub const EVENT_FRAME_WANTED: usize = 2;
/// Fit took a frame's silhouettes or octree (carve then takes the next frame set: one frame
/// in flight per stage).
pub const EVENT_OCTREE_TAKEN: usize = 3;
/// On the octree's "ready" event: carve sent a frame's silhouettes (its octree follows).
pub const EVENT_SILHOUETTES_SENT: usize = 4;

/// Service names of one rig run; `prefix` keeps concurrent rigs (tests, bench) apart.
pub mod service {
    pub fn frames(prefix: &str) -> String {
        format!("handclay/{prefix}/frames")
    }
    pub fn frames_ready(prefix: &str) -> String {
        format!("handclay/{prefix}/frames/ready")
    }
    pub fn frames_wanted(prefix: &str) -> String {
        format!("handclay/{prefix}/frames/wanted")
    }
    pub fn octree(prefix: &str) -> String {
        format!("handclay/{prefix}/octree")
    }
    pub fn octree_ready(prefix: &str) -> String {
        format!("handclay/{prefix}/octree/ready")
    }
    pub fn octree_taken(prefix: &str) -> String {
        format!("handclay/{prefix}/octree/taken")
    }
    pub fn silhouettes(prefix: &str) -> String {
        format!("handclay/{prefix}/silhouettes")
    }
    pub fn pose(prefix: &str) -> String {
        format!("handclay/{prefix}/pose")
    }
    pub fn pose_ready(prefix: &str) -> String {
        format!("handclay/{prefix}/pose/ready")
    }
    pub fn hand_shape(prefix: &str) -> String {
        format!("handclay/{prefix}/hand/shape")
    }
    pub fn clay_surface(prefix: &str) -> String {
        format!("handclay/{prefix}/clay/surface")
    }
    pub fn clay_topology(prefix: &str) -> String {
        format!("handclay/{prefix}/clay/topology")
    }
    pub fn stats(prefix: &str) -> String {
        format!("handclay/{prefix}/stats")
    }
    pub fn control(prefix: &str) -> String {
        format!("handclay/{prefix}/control")
    }
    pub fn clay_settings(prefix: &str) -> String {
        format!("handclay/{prefix}/clay/settings")
    }
}

#[cfg(test)]
mod tests;
