//! The cells a sub-step's changes touch, each once: the clay's volume changes only there, so
//! a step measures what it cut and put back over those cells alone rather than over every
//! cell of the tools' region (three such passes were most of a step's time).

use super::grid::Grid;
use super::tets;

#[derive(Clone, Debug, Default)]
pub struct ChangedCells {
    /// Per grid point, the pass that last took the cell whose lowest corner it is.
    stamp: Vec<u32>,
    now: u32,
    /// The cells taken (by their lowest corner's grid index).
    cells: Vec<u32>,
}

impl ChangedCells {
    /// Starts an empty set for `grid`.
    pub fn begin(&mut self, grid: &Grid) {
        if self.stamp.len() != grid.phi.len() {
            self.stamp = vec![0; grid.phi.len()];
            self.now = 0;
        }
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.now = 1;
        }
        self.cells.clear();
    }

    /// Takes the eight cells with grid point `g` as a corner. `g` must lie off the grid's
    /// border (as every point a step changes does: `Grid::points_in`).
    #[inline]
    pub fn add_point(&mut self, grid: &Grid, g: usize) {
        let [nx, ny, _] = grid.n;
        for b in 0..8 {
            let c = g - ((b & 1) + ((b >> 1) & 1) * nx + ((b >> 2) & 1) * nx * ny);
            if self.stamp[c] != self.now {
                self.stamp[c] = self.now;
                self.cells.push(c as u32);
            }
        }
    }

    /// How many cells are taken (they stay in the order taken).
    pub fn taken(&self) -> usize {
        self.cells.len()
    }

    /// `volume` over the cells taken from the `from`-th on, and the surface's area there
    /// weighted by `w(cell)` of each cell it crosses (a cell's worth of area per crossing
    /// cell, mm²: an estimate), in one pass.
    pub fn volume_area(&self, grid: &Grid, from: usize, w: impl Fn(usize) -> f64) -> (f64, f64) {
        let (mut cells, mut area) = (0.0, 0.0);
        for &c in &self.cells[from..] {
            let (v, crosses) = tets::cell_volume_crossing(grid, c as usize);
            cells += v;
            if crosses {
                area += w(c as usize);
            }
        }
        (cells * grid.h.powi(3), area * grid.h * grid.h)
    }

    /// The clay's volume within the cells taken (mm³), as `tets::cells_volume` measures it.
    pub fn volume(&self, grid: &Grid) -> f64 {
        let cells: f64 = self
            .cells
            .iter()
            .map(|&c| tets::cell_volume(grid, c as usize))
            .sum();
        cells * grid.h.powi(3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handclay_geometry::mesh::Point;

    /// Changing a few points, the volume over their cells changes as the whole grid's does.
    #[test]
    fn the_changed_cells_hold_the_whole_volume_change() {
        let c = Point::new(0.0, 0.0, 0.0);
        let mut g = Grid::sample(Point::repeat(-12.0), Point::repeat(12.0), 1.0, |x| {
            (x - c).norm() - 8.0
        });
        let whole = |g: &Grid| tets::cells_volume(g, [0; 3], g.n.map(|n| n - 2));
        let mut set = ChangedCells::default();
        for round in 0..3 {
            set.begin(&g);
            let points: Vec<usize> = (0..g.phi.len())
                .filter(|&p| {
                    let [i, j, k] = g.coords(p);
                    let inner = [i, j, k]
                        .iter()
                        .zip(g.n)
                        .all(|(&v, n)| v >= 1 && v + 2 <= n);
                    inner && g.phi[p].abs() < 1.5 && (p + round) % 3 == 0
                })
                .collect();
            assert!(!points.is_empty());
            for &p in &points {
                set.add_point(&g, p);
            }
            let (before, part_before) = (whole(&g), set.volume(&g));
            for &p in &points {
                g.phi[p] -= 0.7;
            }
            let (after, part_after) = (whole(&g), set.volume(&g));
            assert!(after > before + 1.0, "{before} -> {after}");
            let (d_whole, d_part) = (after - before, part_after - part_before);
            assert!(
                (d_whole - d_part).abs() < 1e-9 * before,
                "{d_whole} vs {d_part}"
            );
        }
    }
}
