//! handclay's geometry floor: cameras and calibration, closed quad meshes, Catmull–Clark
//! subdivision as sparse matrices, the skeletal hand with its skin, and silhouette rendering.
//! Pure computation: no IPC, no threads of its own.

pub mod calibration;
pub mod camera;
pub mod camera_image;
pub mod forearm;
pub mod hand;
pub mod image;
pub mod mesh;
pub mod raster;
pub mod rigs;
pub mod rng;
pub mod sim;
pub mod solid;
pub mod sparse;
pub mod subdivision;

pub use mesh::{Point, QuadMesh};
