//! The voxel model: the octree plus dense bit grids of the inner (BLACK) and outer
//! (BLACK + GRAY) model over their bounding box at the finest level, for O(1) point queries.

use crate::field::{DistanceField, Nearest};
use crate::octree::{Color, Octree};
use crate::CarveError;
use handclay_geometry::Point;

/// Largest grid built by default (cells of the bounding box): 2^28 cells = 2 × 32 MiB of bits.
pub const DEFAULT_MAX_GRID_CELLS: u64 = 1 << 28;

/// Octree + dense grids. All buffers are flat and pointer-free.
#[derive(Clone, Debug, Default)]
pub struct VoxelModel {
    pub octree: Octree,
    /// Minimum finest-level cell of the outer model's bounding box.
    pub lo: [u32; 3],
    /// Bounding box size in cells (all 0 for an empty model).
    pub dims: [u32; 3],
    words_per_row: usize,
    /// Bit (x mod 64) of word ((z·dims.y + y)·words_per_row + x/64), x, y, z relative to `lo`.
    outer: Vec<u64>,
    inner: Vec<u64>,
    /// Built on demand by [`VoxelModel::build_field`].
    field: DistanceField,
    has_field: bool,
}

#[inline]
fn set_bits(row: &mut [u64], x0: usize, x1: usize) {
    // Sets bits x0..x1 (exclusive) of a row of words.
    let (w0, w1) = (x0 / 64, (x1 - 1) / 64);
    let m0 = !0u64 << (x0 % 64);
    let m1 = !0u64 >> (63 - (x1 - 1) % 64);
    if w0 == w1 {
        row[w0] |= m0 & m1;
    } else {
        row[w0] |= m0;
        for w in &mut row[w0 + 1..w1] {
            *w = !0;
        }
        row[w1] |= m1;
    }
}

impl VoxelModel {
    /// Builds the grids (bounding box at most [`DEFAULT_MAX_GRID_CELLS`] cells).
    pub fn new(octree: Octree) -> Result<Self, CarveError> {
        let mut m = VoxelModel::default();
        m.update(octree, DEFAULT_MAX_GRID_CELLS)?;
        Ok(m)
    }

    /// Replaces the octree and rebuilds the grids, reusing buffers.
    pub fn update(&mut self, octree: Octree, max_cells: u64) -> Result<(), CarveError> {
        let lv = octree.level as u32;
        let (mut lo, mut hi) = ([u32::MAX; 3], [0u32; 3]);
        for l in &octree.leaves {
            let s = lv - l.level as u32;
            let c = [l.x as u32, l.y as u32, l.z as u32];
            for a in 0..3 {
                lo[a] = lo[a].min(c[a] << s);
                hi[a] = hi[a].max((c[a] + 1) << s);
            }
        }
        self.octree = octree;
        self.has_field = false;
        self.outer.clear();
        self.inner.clear();
        if self.octree.leaves.is_empty() {
            self.lo = [0; 3];
            self.dims = [0; 3];
            self.words_per_row = 0;
            return Ok(());
        }
        let dims = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let cells = dims.iter().map(|&d| d as u64).product::<u64>();
        if cells > max_cells {
            return Err(CarveError::GridTooLarge {
                cells,
                limit: max_cells,
            });
        }
        self.lo = lo;
        self.dims = dims;
        let wpr = (dims[0] as usize).div_ceil(64);
        self.words_per_row = wpr;
        let words = wpr * dims[1] as usize * dims[2] as usize;
        self.outer.resize(words, 0);
        self.inner.resize(words, 0);
        for l in &self.octree.leaves {
            let s = lv - l.level as u32;
            let n = 1usize << s;
            let x0 = ((l.x as u32) << s) - lo[0];
            let y0 = ((l.y as u32) << s) - lo[1];
            let z0 = ((l.z as u32) << s) - lo[2];
            let black = l.color == Color::Black as u8;
            for z in z0 as usize..z0 as usize + n {
                for y in y0 as usize..y0 as usize + n {
                    let r = (z * dims[1] as usize + y) * wpr;
                    set_bits(&mut self.outer[r..r + wpr], x0 as usize, x0 as usize + n);
                    if black {
                        set_bits(&mut self.inner[r..r + wpr], x0 as usize, x0 as usize + n);
                    }
                }
            }
        }
        Ok(())
    }

    pub fn is_empty(&self) -> bool {
        self.dims[0] == 0
    }

    /// Side of a finest cell (mm).
    pub fn cell_size(&self) -> f64 {
        self.octree.cell()
    }

    /// Finest-level cell (absolute integer coordinates, may be outside the root cube).
    #[inline]
    pub fn cell_of(&self, p: &Point) -> [i64; 3] {
        let c = self.cell_size();
        let o = self.octree.origin;
        [
            ((p.x - o[0]) / c).floor() as i64,
            ((p.y - o[1]) / c).floor() as i64,
            ((p.z - o[2]) / c).floor() as i64,
        ]
    }

    /// Minimum corner (mm) of absolute cell `c`.
    #[inline]
    pub fn cell_min(&self, c: [i64; 3]) -> Point {
        let s = self.cell_size();
        let o = self.octree.origin;
        Point::new(
            o[0] + c[0] as f64 * s,
            o[1] + c[1] as f64 * s,
            o[2] + c[2] as f64 * s,
        )
    }

    #[inline]
    fn bit(&self, bits: &[u64], c: [i64; 3]) -> bool {
        let x = c[0] - self.lo[0] as i64;
        let y = c[1] - self.lo[1] as i64;
        let z = c[2] - self.lo[2] as i64;
        if x < 0
            || y < 0
            || z < 0
            || x >= self.dims[0] as i64
            || y >= self.dims[1] as i64
            || z >= self.dims[2] as i64
        {
            return false;
        }
        let w = (z as usize * self.dims[1] as usize + y as usize) * self.words_per_row
            + x as usize / 64;
        bits[w] >> (x as usize % 64) & 1 != 0
    }

    /// Whether absolute cell `c` is in the outer model (BLACK or GRAY).
    #[inline]
    pub fn cell_outer(&self, c: [i64; 3]) -> bool {
        self.bit(&self.outer, c)
    }

    /// Whether absolute cell `c` is in the inner model (BLACK).
    #[inline]
    pub fn cell_inner(&self, c: [i64; 3]) -> bool {
        self.bit(&self.inner, c)
    }

    /// Whether the point (mm) lies in the outer model. Cells are half-open [x, x+1).
    #[inline]
    pub fn is_outer(&self, p: &Point) -> bool {
        self.cell_outer(self.cell_of(p))
    }

    /// Whether the point (mm) lies in the inner model.
    #[inline]
    pub fn is_inner(&self, p: &Point) -> bool {
        self.cell_inner(self.cell_of(p))
    }

    /// Color of absolute cell `c` at the finest level.
    pub fn cell_color(&self, c: [i64; 3]) -> Color {
        if self.cell_inner(c) {
            Color::Black
        } else if self.cell_outer(c) {
            Color::Gray
        } else {
            Color::White
        }
    }

    /// Cells in the outer and inner model.
    pub fn counts(&self) -> (u64, u64) {
        let pop = |b: &[u64]| b.iter().map(|w| w.count_ones() as u64).sum();
        (pop(&self.outer), pop(&self.inner))
    }

    /// One byte per cell of the sub-box `lo .. lo + dims` (absolute finest cells): 0 WHITE,
    /// 1 GRAY, 2 BLACK; x fastest, then y, then z.
    pub fn dense_bytes(&self, lo: [i64; 3], dims: [u32; 3]) -> Vec<u8> {
        let mut out = Vec::with_capacity(dims.iter().map(|&d| d as usize).product());
        for z in 0..dims[2] as i64 {
            for y in 0..dims[1] as i64 {
                for x in 0..dims[0] as i64 {
                    out.push(self.cell_color([lo[0] + x, lo[1] + y, lo[2] + z]) as u8);
                }
            }
        }
        out
    }

    /// Raw bit words of the outer and inner grid (layout on the field comment), e.g. to send.
    pub fn grid_words(&self) -> (&[u64], &[u64], usize) {
        (&self.outer, &self.inner, self.words_per_row)
    }

    /// Builds the distance field (exact within `band` cells of the outer model's bounding box);
    /// needed by [`VoxelModel::outer_distance`] and [`VoxelModel::inner_depth`].
    pub fn build_field(&mut self, band: u32) {
        let mut f = std::mem::take(&mut self.field);
        f.rebuild(self, band);
        self.field = f;
        self.has_field = true;
    }

    pub fn field(&self) -> Option<&DistanceField> {
        self.has_field.then_some(&self.field)
    }

    /// Distance (mm) from `p` to the outer model, 0 inside it, with the unit direction towards
    /// it; None when the model is empty or the field has not been built.
    #[inline]
    pub fn outer_distance(&self, p: &Point) -> Option<Nearest> {
        if !self.has_field {
            return None;
        }
        self.field.outer_distance(self, p)
    }

    /// Depth (mm) of `p` inside the inner model, 0 outside it, with the unit outward direction;
    /// zero if the field has not been built.
    #[inline]
    pub fn inner_depth(&self, p: &Point) -> Nearest {
        if !self.has_field {
            return Nearest {
                distance: 0.0,
                direction: nalgebra::Vector3::zeros(),
            };
        }
        self.field.inner_depth(self, p)
    }
}
