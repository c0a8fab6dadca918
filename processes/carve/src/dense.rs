//! The baseline a user would write instead of an octree: a dense grid over the root cube at the
//! finest level, each voxel's centre projected once into every view and kept in a per-view
//! look-up table of pixel indices; a carve is then one gather per voxel and view (the numpy
//! "voxel → pixel table" carve, in Rust). `handclay bench carve` times it beside the octree.
//!
//! Its model is the voxels whose centre lies inside every silhouette. That set lies between
//! the octree's inner and outer models (a BLACK cell's whole projection is inside, so its centre
//! is; a centre inside every view puts a silhouette pixel in every rectangle, so the cell is not
//! WHITE), which [`DenseCarver::check_between`] asserts per voxel.

use crate::{CarveConfig, CarveError, Color, Octree};
use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use nalgebra::Vector3;

/// Pixel index of a voxel outside a view (or behind its camera): never inside.
const NOWHERE: u32 = u32::MAX;

pub struct DenseCarver {
    /// Voxels per side (2^level).
    pub n: usize,
    /// Per view, the pixel index of each voxel's centre, x fastest, then y, then z.
    tables: Vec<Vec<u32>>,
    sizes: Vec<(u32, u32)>,
}

impl DenseCarver {
    /// Bytes the tables take for `views` cameras at `level`.
    pub fn table_bytes(views: usize, level: u8) -> u64 {
        views as u64 * (1u64 << (3 * level as u64)) * 4
    }

    /// Projects every voxel centre into every view (the table is the baseline's precomputation,
    /// not part of its carve). Refuses tables above `max_bytes`.
    pub fn new(cameras: &[Camera], cfg: &CarveConfig, max_bytes: u64) -> Result<Self, CarveError> {
        if cameras.is_empty() {
            return Err(CarveError::EmptyRig);
        }
        let bytes = Self::table_bytes(cameras.len(), cfg.level);
        if bytes > max_bytes {
            return Err(CarveError::GridTooLarge {
                cells: bytes,
                limit: max_bytes,
            });
        }
        let n = 1usize << cfg.level;
        let cell = cfg.side / n as f64;
        let o = cfg.origin();
        let tables = cameras
            .iter()
            .map(|c| {
                let mut t = Vec::with_capacity(n * n * n);
                let (w, h) = (c.width as f64, c.height as f64);
                for z in 0..n {
                    for y in 0..n {
                        for x in 0..n {
                            let p = Vector3::new(
                                o[0] + (x as f64 + 0.5) * cell,
                                o[1] + (y as f64 + 0.5) * cell,
                                o[2] + (z as f64 + 0.5) * cell,
                            );
                            t.push(match c.project(&p) {
                                Some((u, v, _)) if u >= 0.0 && v >= 0.0 && u < w && v < h => {
                                    v as u32 * c.width + u as u32
                                }
                                _ => NOWHERE,
                            });
                        }
                    }
                }
                t
            })
            .collect();
        Ok(DenseCarver {
            n,
            tables,
            sizes: cameras.iter().map(|c| (c.width, c.height)).collect(),
        })
    }

    /// Carves: `out[i]` is 1 where voxel i's centre is inside every silhouette. Returns the
    /// number of such voxels. A voxel is dropped at the first view that rejects it.
    pub fn carve(&self, masks: &[Mask], out: &mut Vec<u8>) -> Result<usize, CarveError> {
        if masks.len() != self.tables.len() {
            return Err(CarveError::MaskCount {
                expected: self.tables.len(),
                got: masks.len(),
            });
        }
        for (index, (m, &(w, h))) in masks.iter().zip(&self.sizes).enumerate() {
            if (m.width, m.height) != (w, h) || m.data.len() != (w * h) as usize {
                return Err(CarveError::MaskData {
                    index,
                    width: w,
                    height: h,
                    got: m.data.len(),
                    want: (w * h) as usize,
                });
            }
        }
        let len = self.n * self.n * self.n;
        out.clear();
        out.resize(len, 1);
        for (t, m) in self.tables.iter().zip(masks) {
            for (o, &px) in out.iter_mut().zip(t) {
                if *o != 0 {
                    *o = (px != NOWHERE && m.data[px as usize] != 0) as u8;
                }
            }
        }
        Ok(out.iter().filter(|&&v| v != 0).count())
    }

    /// Checks that the dense model lies between `octree`'s inner and outer models (same root
    /// cube and level): returns the voxels violating it (0 when the two carvers agree).
    pub fn check_between(&self, dense: &[u8], octree: &Octree) -> usize {
        let n = self.n;
        let mut class = vec![Color::White as u8; n * n * n];
        let fine = octree.level as u32;
        for leaf in &octree.leaves {
            let k = 1usize << (fine - leaf.level as u32);
            let (x0, y0, z0) = (
                leaf.x as usize * k,
                leaf.y as usize * k,
                leaf.z as usize * k,
            );
            for z in z0..z0 + k {
                for y in y0..y0 + k {
                    let row = (z * n + y) * n;
                    class[row + x0..row + x0 + k].fill(leaf.color);
                }
            }
        }
        dense
            .iter()
            .zip(&class)
            .filter(|(&d, &c)| {
                (c == Color::Black as u8 && d == 0) || (c == Color::White as u8 && d != 0)
            })
            .count()
    }
}
