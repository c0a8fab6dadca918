//! Walking a tool's box of grid points row by row: only the planes and rows within a margin
//! of the tool (`DistanceFn::plane_span`, `row_span`), and of each row only its part near the
//! clay (`RowExtents`), since air rows are most of a box. One walk serves the test whether a
//! tool cuts at all and the cut's distances.

use super::grid::Grid;
use crate::tools::DistanceFn;
use std::ops::ControlFlow;

/// Per grid row (j, k), the first and last of its points less than `near` outside the clay,
/// found when a walk first asks for the row and kept until [`RowExtents::begin`] (call it
/// after the grid changes: a step's walks all run before its writes).
#[derive(Clone, Debug, Default)]
pub struct RowExtents {
    /// Per row: the pass that found it, and its extent's x indices (first > last: none).
    rows: Vec<(u32, u32, u32)>,
    now: u32,
    near: f32,
}

impl RowExtents {
    /// Forgets every row's extent; rows are then found for points below `near`.
    pub fn begin(&mut self, grid: &Grid, near: f32) {
        let rows = grid.n[1] * grid.n[2];
        if self.rows.len() != rows {
            self.rows = vec![(0, 1, 0); rows];
            self.now = 0;
        }
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.rows.fill((0, 1, 0));
            self.now = 1;
        }
        self.near = near;
    }

    /// Row (j, k)'s extent within `lo..=hi`, None if none of it is near the clay.
    #[inline]
    fn within(
        &mut self,
        g: &Grid,
        j: usize,
        k: usize,
        lo: usize,
        hi: usize,
    ) -> Option<(usize, usize)> {
        let r = j + g.n[1] * k;
        if self.rows[r].0 != self.now {
            let row = &g.phi[g.index(0, j, k)..=g.index(g.n[0] - 1, j, k)];
            let near = self.near;
            let (a, b) = match row.iter().position(|&v| v < near) {
                None => (1, 0),
                Some(a) => (a, row.iter().rposition(|&v| v < near).unwrap_or(a)),
            };
            self.rows[r] = (self.now, a as u32, b as u32);
        }
        let (_, a, b) = self.rows[r];
        let (a, b) = ((a as usize).max(lo), (b as usize).min(hi));
        (a <= b).then_some((a, b))
    }
}

/// Calls `row(j, k, i0, i1)` for every row of the box `a..=b` whose points within `margin` of
/// the tool and near the clay lie in `i0..=i1` (a superset), until `row` breaks.
pub fn walk(
    g: &Grid,
    dist: &DistanceFn,
    (a, b): ([usize; 3], [usize; 3]),
    margin: f64,
    extents: &mut RowExtents,
    mut row: impl FnMut(usize, usize, usize, usize) -> ControlFlow<()>,
) -> ControlFlow<()> {
    for k in a[2]..=b[2] {
        let z = g.point(0, 0, k).z;
        let (j0, j1) = axis_range(g, 1, dist.plane_span(z, margin), a[1], b[1]);
        for j in j0..=j1 {
            let Some((e0, e1)) = extents.within(g, j, k, a[0], b[0]) else {
                continue;
            };
            let p = g.point(0, j, k);
            let (i0, i1) = row_range(g, dist.row_span(p.y, p.z, margin), e0, e1);
            if i0 <= i1 {
                row(j, k, i0, i1)?;
            }
        }
    }
    ControlFlow::Continue(())
}

/// The grid indices within `lo..=hi` whose points' x lies in `span` (an empty range, lo > hi,
/// if none do).
pub fn row_range(g: &Grid, span: Option<(f64, f64)>, lo: usize, hi: usize) -> (usize, usize) {
    axis_range(g, 0, span, lo, hi)
}

/// `row_range` along axis `ax`.
fn axis_range(
    g: &Grid,
    ax: usize,
    span: Option<(f64, f64)>,
    lo: usize,
    hi: usize,
) -> (usize, usize) {
    let Some((x0, x1)) = span else {
        return (1, 0);
    };
    let a = ((x0 - g.origin[ax]) / g.h).ceil().max(lo as f64);
    let b = ((x1 - g.origin[ax]) / g.h).floor().min(hi as f64);
    if a.is_nan() || b.is_nan() || a > b {
        (1, 0)
    } else {
        (a as usize, b as usize)
    }
}

/// A box of grid points (inclusive) and its own x-fastest indexing (the scratch buffers').
#[derive(Clone, Copy, Debug)]
pub struct Region {
    lo: [usize; 3],
    dims: [usize; 3],
}

impl Region {
    pub fn new(lo: [usize; 3], hi: [usize; 3]) -> Self {
        Region {
            lo,
            dims: [0, 1, 2].map(|a| hi[a] - lo[a] + 1),
        }
    }

    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// `at`, or None outside the box.
    #[inline]
    pub fn try_at(&self, i: usize, j: usize, k: usize) -> Option<usize> {
        let inside = [i, j, k]
            .iter()
            .zip(self.lo.iter().zip(&self.dims))
            .all(|(&x, (&l, &n))| x >= l && x < l + n);
        inside.then(|| self.at(i, j, k))
    }

    #[inline]
    pub fn at(&self, i: usize, j: usize, k: usize) -> usize {
        (i - self.lo[0]) + self.dims[0] * ((j - self.lo[1]) + self.dims[1] * (k - self.lo[2]))
    }
}
