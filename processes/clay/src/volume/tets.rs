//! The clay's surface: the zero set of the grid's piecewise-linear interpolant over the Kuhn
//! (Freudenthal) split of every cell into six tetrahedra sharing its main diagonal — marching
//! tetrahedra. Chosen over marching cubes or surface nets for what it guarantees: the split is
//! the same on both sides of every cell face, so each surface edge borders exactly two
//! triangles (closed), the level set of a piecewise-linear function at a value no grid point
//! takes is a 2-manifold, and every triangle lies inside its own tetrahedron, so no two cross
//! (no self-intersection). A grid value of exactly zero counts as outside (the level set just
//! below zero, which no grid point takes), and the grid's border is always outside the clay.

use super::grid::Grid;
use handclay_geometry::mesh::Point;
use std::collections::HashMap;

/// The six tetrahedra of a cell as corner bits (x = 1, y = 2, z = 4): paths 0 → 7 along the
/// cell's edges, one per order of the three axes.
const TETS: [[u8; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// A surface vertex: the grid edge it lies on (its two grid points, lower index first).
pub type EdgeKey = (u32, u32);

/// A triangle mesh (counter-clockwise seen from outside).
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    pub positions: Vec<Point>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Enclosed volume by the divergence theorem.
    pub fn volume(&self) -> f64 {
        let o = self.positions.first().copied().unwrap_or_else(Point::zeros);
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize] - o);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    pub fn polygons(&self) -> handclay_geometry::solid::Polygons {
        handclay_geometry::solid::Polygons {
            positions: self.positions.clone(),
            faces: self.triangles.iter().map(|t| t.to_vec()).collect(),
        }
    }
}

/// Grid values within this share of a cell of zero are moved to it (keeping their sign; zero
/// counts as outside): no triangle degenerates to a sliver of no area or an undefined normal,
/// and every vertex stays on the level set of the (so perturbed) interpolant.
const OFF_ZERO: f32 = 0.02;

/// Calls `emit` with every triangle of cell (i, j, k) — the cell whose lowest corner is grid
/// point (i, j, k) — as three edge keys and positions, oriented outwards.
#[inline]
pub fn cell_triangles(
    grid: &Grid,
    i: usize,
    j: usize,
    k: usize,
    mut emit: impl FnMut([EdgeKey; 3], [Point; 3]),
) {
    let g0 = grid.index(i, j, k);
    let off = corner_offsets(grid);
    let mut mask = 0u8;
    let mut v = [0f32; 8];
    for b in 0..8 {
        v[b] = grid.phi[g0 + off[b]];
        if v[b] < 0.0 {
            mask |= 1 << b;
        }
    }
    if mask == 0 || mask == 0xFF {
        return;
    }
    let eps = OFF_ZERO * grid.h as f32;
    for x in &mut v {
        if x.abs() < eps {
            *x = if *x < 0.0 { -eps } else { eps };
        }
    }
    // From integer coordinates: the cells sharing a corner compute the same bits.
    let pos: [Point; 8] =
        std::array::from_fn(|b| grid.point(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1)));
    // Each edge point from the corner of lower grid index (within a cell the lower corner bit
    // is the lower index), so that both cells sharing an edge compute the same bits.
    let edge = |a: u8, b: u8| -> (EdgeKey, Point) {
        let (a, b) = if a < b {
            (a as usize, b as usize)
        } else {
            (b as usize, a as usize)
        };
        let (va, vb) = (v[a] as f64, v[b] as f64);
        let p = pos[a] + (pos[b] - pos[a]) * (va / (va - vb));
        (((g0 + off[a]) as u32, (g0 + off[b]) as u32), p)
    };
    for tet in &TETS {
        let (mut ins, mut outs) = ([0u8; 4], [0u8; 4]);
        let (mut ni, mut no) = (0, 0);
        for &c in tet {
            if mask & (1 << c) != 0 {
                ins[ni] = c;
                ni += 1;
            } else {
                outs[no] = c;
                no += 1;
            }
        }
        if ni == 0 || no == 0 {
            continue;
        }
        let centre = |c: &[u8]| c.iter().map(|&x| pos[x as usize]).sum::<Point>() / c.len() as f64;
        let outward = centre(&outs[..no]) - centre(&ins[..ni]);
        let mut tri = |e: [(u8, u8); 3]| {
            let (k0, p0) = edge(e[0].0, e[0].1);
            let (k1, p1) = edge(e[1].0, e[1].1);
            let (k2, p2) = edge(e[2].0, e[2].1);
            if (p1 - p0).cross(&(p2 - p0)).dot(&outward) < 0.0 {
                emit([k0, k2, k1], [p0, p2, p1]);
            } else {
                emit([k0, k1, k2], [p0, p1, p2]);
            }
        };
        match (ni, no) {
            (1, 3) => tri([(ins[0], outs[0]), (ins[0], outs[1]), (ins[0], outs[2])]),
            (3, 1) => tri([(outs[0], ins[0]), (outs[0], ins[1]), (outs[0], ins[2])]),
            _ => {
                // The quad a–c, a–d, b–d, b–c (a cycle round the tetrahedron), split on one
                // diagonal; both halves lie in this tetrahedron.
                let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
                tri([(a, c), (a, d), (b, d)]);
                tri([(a, c), (b, d), (b, c)]);
            }
        }
    }
}

/// Calls `f(i, j, k)` for every cell of `lo..=hi` (clamped to the grid) with corners on both
/// sides of the surface, and returns how many of the others are wholly inside: rows of values
/// read as slices, the few crossing cells handed on.
pub fn crossing_cells(
    grid: &Grid,
    lo: [usize; 3],
    hi: [usize; 3],
    mut f: impl FnMut(usize, usize, usize),
) -> usize {
    let mut full = 0;
    crossing_cells_with(grid, lo, hi, |i, j, k, inside| {
        if inside {
            full += 1;
        } else {
            f(i, j, k)
        }
    });
    full
}

/// `crossing_cells`, with the wholly inside cells handed on too (`inside` = true).
pub fn crossing_cells_with(
    grid: &Grid,
    lo: [usize; 3],
    hi: [usize; 3],
    mut f: impl FnMut(usize, usize, usize, bool),
) {
    let top = grid.n.map(|n| n - 2);
    let (i0, i1) = (lo[0], hi[0].min(top[0]));
    if i0 > i1 {
        return;
    }
    for k in lo[2]..=hi[2].min(top[2]) {
        for j in lo[1]..=hi[1].min(top[1]) {
            let row = |dj: usize, dk: usize| {
                let a = grid.index(i0, j + dj, k + dk);
                &grid.phi[a..=a + (i1 - i0) + 1]
            };
            let (r00, r10, r01, r11) = (row(0, 0), row(1, 0), row(0, 1), row(1, 1));
            for m in 0..=(i1 - i0) {
                let c = [
                    r00[m],
                    r00[m + 1],
                    r10[m],
                    r10[m + 1],
                    r01[m],
                    r01[m + 1],
                    r11[m],
                    r11[m + 1],
                ];
                match inside_corners(&c) {
                    0 => {}
                    8 => f(i0 + m, j, k, true),
                    _ => f(i0 + m, j, k, false),
                }
            }
        }
    }
}

/// The whole surface, vertices shared by edge.
pub fn extract(grid: &Grid) -> TriMesh {
    let [nx, ny, nz] = grid.n;
    let mut mesh = TriMesh::default();
    let mut index: HashMap<EdgeKey, u32> = HashMap::new();
    crossing_cells(grid, [0; 3], [nx, ny, nz], |i, j, k| {
        cell_triangles(grid, i, j, k, |keys, p| {
            let t: [u32; 3] = std::array::from_fn(|m| {
                *index.entry(keys[m]).or_insert_with(|| {
                    mesh.positions.push(p[m]);
                    (mesh.positions.len() - 1) as u32
                })
            });
            mesh.triangles.push(t);
        });
    });
    mesh
}

/// The grid-index offsets of a cell's eight corners from its lowest, by corner bit (x = 1,
/// y = 2, z = 4).
#[inline]
fn corner_offsets(grid: &Grid) -> [usize; 8] {
    let [nx, ny, _] = grid.n;
    std::array::from_fn(|b| (b & 1) + ((b >> 1) & 1) * nx + ((b >> 2) & 1) * nx * ny)
}

/// The volume (in cells) of the part of a cell inside the surface — the region where the
/// piecewise-linear interpolant of its corner values `v` (off zero, as the mesh takes them)
/// is negative — summed over its six tetrahedra in closed form: the same solid the mesh's
/// triangles bound, without making them.
pub fn cell_inside(v: &[f32; 8]) -> f64 {
    let v = v.map(f64::from);
    // The fraction of edge a–b from a at which the value crosses zero.
    let t = |a: u8, b: u8| v[a as usize] / (v[a as usize] - v[b as usize]);
    let mut total = 0.0;
    for tet in &TETS {
        let (mut ins, mut outs) = ([0u8; 4], [0u8; 4]);
        let (mut ni, mut no) = (0, 0);
        for &c in tet {
            if v[c as usize] < 0.0 {
                ins[ni] = c;
                ni += 1;
            } else {
                outs[no] = c;
                no += 1;
            }
        }
        debug_assert_eq!(ni + no, 4);
        // Shares of the tetrahedron.
        total += match ni {
            0 => 0.0,
            4 => 1.0,
            1 => t(ins[0], outs[0]) * t(ins[0], outs[1]) * t(ins[0], outs[2]),
            3 => 1.0 - t(outs[0], ins[0]) * t(outs[0], ins[1]) * t(outs[0], ins[2]),
            _ => {
                // A prism: the triangles (a, Pac, Pad) and (b, Pbc, Pbd) on two faces of the
                // tetrahedron, joined by planar quads; as three tetrahedra (Pac, Pad, b, a),
                // (Pad, b, Pbc, Pac) and (b, Pbc, Pbd, Pad), whose shares in barycentric
                // coordinates are these three products.
                let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
                let (ac, ad, bc, bd) = (t(a, c), t(a, d), t(b, c), t(b, d));
                ac * ad + (1.0 - ac) * ad * bc + (1.0 - ad) * bc * bd
            }
        };
    }
    total / 6.0
}

/// The volume (mm³) inside the surface within cells `lo..=hi` (clamped to the grid): over a
/// box, its change when only grid points inside the box changed. Equal to the enclosed volume
/// of the mesh's triangles there (the same piecewise-linear solid).
pub fn cells_volume(grid: &Grid, lo: [usize; 3], hi: [usize; 3]) -> f64 {
    let eps = OFF_ZERO * grid.h as f32;
    let mut partial = 0.0;
    let full = crossing_cells(grid, lo, hi, |i, j, k| {
        partial += cell_inside(&corner_values(grid, i, j, k, eps));
    });
    (full as f64 + partial) * grid.h.powi(3)
}

/// The volume (in cells) inside the surface within the cell whose lowest corner is grid point
/// `g0`: 1 when all its corners are inside, 0 when none is, else [`cell_inside`] — what
/// [`cells_volume`] adds for that cell.
#[inline]
pub fn cell_volume(grid: &Grid, g0: usize) -> f64 {
    cell_volume_crossing(grid, g0).0
}

/// [`cell_volume`], and whether the cell has corners on both sides of the surface (the cells
/// [`crossing_cells`] hands on).
#[inline]
pub fn cell_volume_crossing(grid: &Grid, g0: usize) -> (f64, bool) {
    let off = corner_offsets(grid);
    let v: [f32; 8] = std::array::from_fn(|b| grid.phi[g0 + off[b]]);
    match inside_corners(&v) {
        8 => (1.0, false),
        0 => (0.0, false),
        _ => {
            let eps = OFF_ZERO * grid.h as f32;
            (cell_inside(&v.map(|x| off_zero(x, eps))), true)
        }
    }
}

/// How many of a cell's corners are inside the clay (negative): 0 or 8 for a cell the
/// surface does not cross.
#[inline]
fn inside_corners(v: &[f32; 8]) -> usize {
    v.iter().filter(|&&x| x < 0.0).count()
}

#[inline]
fn off_zero(x: f32, eps: f32) -> f32 {
    if x.abs() >= eps {
        x
    } else if x < 0.0 {
        -eps
    } else {
        eps
    }
}

/// Corner values of a cell, kept off zero as the mesh takes them.
#[inline]
fn corner_values(grid: &Grid, i: usize, j: usize, k: usize, eps: f32) -> [f32; 8] {
    let g0 = grid.index(i, j, k);
    let off = corner_offsets(grid);
    std::array::from_fn(|b| off_zero(grid.phi[g0 + off[b]], eps))
}

/// `cells_volume` over `lo..=hi`, and the surface's area there weighted by `w(i, j, k)` of
/// each cell it crosses (a cell's worth of area per crossed cell: an estimate, for the size of
/// an offset only), in one pass.
pub fn cells_volume_area(
    grid: &Grid,
    lo: [usize; 3],
    hi: [usize; 3],
    w: impl Fn(usize, usize, usize) -> f64,
) -> (f64, f64) {
    let eps = OFF_ZERO * grid.h as f32;
    let (mut full, mut partial, mut s) = (0usize, 0.0, 0.0);
    crossing_cells_with(grid, lo, hi, |i, j, k, inside| {
        if inside {
            full += 1;
        } else {
            s += w(i, j, k);
            partial += cell_inside(&corner_values(grid, i, j, k, eps));
        }
    });
    (
        (full as f64 + partial) * grid.h.powi(3),
        s * grid.h * grid.h,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form volume over the cells is the enclosed volume of the extracted triangles
    /// (the divergence theorem over the mesh: an independent sum), on a field of random values
    /// round a ball, so that every split of a tetrahedron occurs many times.
    #[test]
    fn the_cells_volume_is_the_meshs() {
        // A hash of the point: noise in [-0.5, 0.5).
        let noise = |x: &Point| {
            let mut h = 0x9e37_79b9_7f4a_7c15u64;
            for v in x.iter() {
                h = (h ^ v.to_bits()).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                h ^= h >> 31;
            }
            (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let c = Point::new(0.3, -0.2, 0.1);
        let g = Grid::sample(Point::repeat(-9.0), Point::repeat(9.0), 1.0, |x| {
            let d = (x - c).norm() - 6.0;
            // Outside (1) near the border, so that the border stays outside; noise of about a cell.
            if x.abs().max() > 8.0 {
                1.0
            } else {
                d + 1.5 * noise(x)
            }
        });
        let top = g.n.map(|n| n - 2);
        let cells = cells_volume(&g, [0; 3], top);
        let mesh = extract(&g).volume();
        assert!(cells > 500.0, "{cells}");
        assert!((cells - mesh).abs() < 1e-9 * mesh, "{cells} vs {mesh}");
        // Beside it, what counting the inside points alone would give: far off.
        let inside = g.phi.iter().filter(|&&v| v < 0.0).count() as f64;
        assert!((inside - mesh).abs() > 1.0, "{inside} vs {mesh}");
    }
}
