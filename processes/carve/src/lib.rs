//! Octree shape-from-silhouette carving, as in the thesis (§3.3), made fast.
//!
//! From N binary silhouettes of calibrated cameras, [`Carver`] builds an octree over a root cube
//! (default 512 mm centred on the origin; level 6 = 8 mm … 9 = 1 mm, up to 10): an octant is
//! BLACK when it projects inside the silhouette in every view, WHITE when outside in any view,
//! GRAY otherwise; GRAY octants are split until the requested level, where they stay GRAY.
//! The inner model is the BLACK leaves, the outer model BLACK + GRAY.
//!
//! An octant's projection is replaced by the pixel rectangle bounding its 8 projected corners
//! (widened by a tiny epsilon so rounding never loses a pixel). The four variants of the
//! thesis's Table 3.4 ([`Variant`]) differ only in how that rectangle is obtained (projected on
//! the fly or read from a [`ProjectionTable`]) and how it is tested (pixel scan or O(1) look-ups
//! in a signed half distance map, [`HalfMap`]); ours tests it in a summed-area table. All give
//! identical octrees by construction. [`DenseCarver`] is the dense look-up-table baseline.
//!
//! Results are flat, pointer-free buffers: [`Octree`] (leaf records, with a documented byte
//! layout) and [`VoxelModel`] (dense bit grids of the inner and outer model over their bounding
//! box at the finest level), with point queries and a [`DistanceField`] for distances and
//! directions. [`boundary_mesh`] gives the voxels' boundary faces as quads for shaded views.
//! Pure computation: no IPC; single-threaded, except [`Carver::carve_into_parallel`] on rayon's
//! current pool.

pub mod arm;
mod boundary;
mod carver;
mod dense;
mod field;
pub mod forearm;
mod grid;
mod halfmap;
mod octree;
mod projection;
mod table;

pub use boundary::{boundary_mesh, mesh_centre};
pub use carver::{CarveConfig, CarveStats, Carver, Variant};
pub use dense::DenseCarver;
pub use field::{DistanceField, Nearest, Site, SiteQuery};
pub use grid::{VoxelModel, DEFAULT_MAX_GRID_CELLS};
pub use halfmap::{HalfMap, Prep};
pub use octree::{Color, Leaf, Octree, OCTREE_MAGIC};
pub use projection::{Projector, Rect};
pub use table::ProjectionTable;

/// Levels the carver accepts (root = level 0; level 10 = 0.5 mm cells in a 512 mm cube).
pub const MAX_LEVEL: u8 = 10;

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CarveError {
    #[error("the rig has no cameras")]
    EmptyRig,
    #[error("the rig has {0} cameras; at most {max} are supported", max = carver::MAX_VIEWS)]
    TooManyCameras(usize),
    #[error("camera {index} '{name}': its projection matrix is not finite (NaN or infinite)")]
    NotFiniteCamera { index: usize, name: String },
    #[error("camera {index} '{name}': image size {width}x{height} must be between 1 and 16000")]
    BadImageSize {
        index: usize,
        name: String,
        width: u32,
        height: u32,
    },
    #[error("got {got} silhouettes for a rig of {expected} cameras")]
    MaskCount { expected: usize, got: usize },
    #[error(
        "silhouette {index} ('{name}') is {got_w}x{got_h}, its camera's image is {want_w}x{want_h}"
    )]
    MaskSize {
        index: usize,
        name: String,
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error("silhouette {index} has {got} bytes of data, {width}x{height} needs {want}")]
    MaskData {
        index: usize,
        width: u32,
        height: u32,
        got: usize,
        want: usize,
    },
    #[error("level {0} out of range: 0..={max}", max = MAX_LEVEL)]
    Level(u8),
    #[error(
        "root cube: side {side} mm and centre {centre:?} must be finite and the side positive"
    )]
    BadRoot { side: f64, centre: [f64; 3] },
    #[error("no silhouettes set: call Carver::set_silhouettes first")]
    NoSilhouettes,
    #[error("dense grid of {cells} cells exceeds the limit of {limit}")]
    GridTooLarge { cells: u64, limit: u64 },
    #[error("octree bytes: {0}")]
    Format(String),
}
