//! Is a polygon mesh a solid a CAD tool or a printer would take? Closed (every edge between two
//! faces), 2-manifold (every vertex's faces one fan), consistently oriented, free of
//! self-intersection; and its volume, its folds (adjacent faces turned back on each other) and
//! its thinnest wall. For any mesh, not only the clay's: `handclay clay check` reads OBJ, PLY
//! and STL into [`Polygons`].

use crate::Point;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::HashMap;

mod crossings;
mod fans;
pub use crossings::{crosses, crossings_near, crossings_near_with, CrossingCandidates};
pub use fans::Fans;

/// A polygon mesh: faces as vertex-index loops (3 or more, counter-clockwise seen from outside).
#[derive(Clone, Debug, Default)]
pub struct Polygons {
    pub positions: Vec<Point>,
    pub faces: Vec<Vec<u32>>,
}

/// Adjacent faces turned more than this are folded back (the clay's lips over a dent).
pub const FOLD_DEG: f64 = 90.0;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SolidCheck {
    pub vertices: usize,
    pub faces: usize,
    pub triangles: usize,
    /// Every edge borders exactly two faces.
    pub closed: bool,
    /// Edges with one face (holes) and with three or more.
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
    /// Vertices whose faces form more than one fan (two solids touching at a point).
    pub non_manifold_vertices: usize,
    /// Every edge is walked once each way by its two faces.
    pub oriented: bool,
    /// Triangles (the faces fanned from their first corner) crossing a triangle that shares no
    /// edge with them.
    pub self_intersecting_triangles: usize,
    /// Edges whose two faces are turned more than [`FOLD_DEG`], and the largest turn.
    pub folded_edges: usize,
    pub max_fold_deg: f64,
    /// Enclosed volume (mm³ for the clay), from the divergence theorem: meaningful when closed.
    pub volume: f64,
    pub shortest_edge: f64,
    /// The smallest distance from a vertex, inwards along its normal, to the surface opposite
    /// (None: no vertex sees an opposite side, or the mesh is not closed).
    pub thinnest_wall: Option<f64>,
    /// Vertices or faces that make no sense (an index out of range, a non-finite coordinate,
    /// a face of fewer than 3 corners); when any, nothing else is measured.
    pub invalid: usize,
}

impl SolidCheck {
    /// Closed, 2-manifold, oriented, not self-intersecting, enclosing a positive volume.
    pub fn is_solid(&self) -> bool {
        self.invalid == 0
            && self.closed
            && self.non_manifold_vertices == 0
            && self.oriented
            && self.self_intersecting_triangles == 0
            && self.volume > 0.0
    }
}

pub fn check(mesh: &Polygons) -> SolidCheck {
    let n = mesh.positions.len();
    let invalid = mesh
        .positions
        .iter()
        .filter(|p| !p.iter().all(|c| c.is_finite()))
        .count()
        + mesh
            .faces
            .iter()
            .filter(|f| f.len() < 3 || f.iter().any(|&i| i as usize >= n))
            .count();
    let tris: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .filter(|f| f.len() >= 3)
        .flat_map(|f| (1..f.len() - 1).map(move |k| [f[0], f[k], f[k + 1]]))
        .collect();
    let mut out = SolidCheck {
        vertices: n,
        faces: mesh.faces.len(),
        triangles: tris.len(),
        closed: false,
        boundary_edges: 0,
        non_manifold_edges: 0,
        non_manifold_vertices: 0,
        oriented: false,
        self_intersecting_triangles: 0,
        folded_edges: 0,
        max_fold_deg: 0.0,
        volume: 0.0,
        shortest_edge: f64::INFINITY,
        thinnest_wall: None,
        invalid,
    };
    if invalid > 0 || mesh.faces.is_empty() {
        return out;
    }
    let p = &mesh.positions;
    // Edges of the faces (not of the fan's inner diagonals).
    let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    for (fi, f) in mesh.faces.iter().enumerate() {
        for k in 0..f.len() {
            let (a, b) = (f[k], f[(k + 1) % f.len()]);
            let key = (a.min(b), a.max(b));
            edges.entry(key).or_default().push((fi, a < b));
            out.shortest_edge = out
                .shortest_edge
                .min((p[a as usize] - p[b as usize]).norm());
        }
    }
    let normals: Vec<Vector3<f64>> = mesh.faces.iter().map(|f| newell(p, f)).collect();
    out.oriented = true;
    for faces in edges.values() {
        match faces.len() {
            1 => out.boundary_edges += 1,
            2 => {
                if faces[0].1 == faces[1].1 {
                    out.oriented = false;
                }
                let (a, b) = (normals[faces[0].0], normals[faces[1].0]);
                if a.norm() > 0.0 && b.norm() > 0.0 {
                    let deg = a.angle(&b).to_degrees();
                    out.max_fold_deg = out.max_fold_deg.max(deg);
                    if deg > FOLD_DEG {
                        out.folded_edges += 1;
                    }
                }
            }
            _ => out.non_manifold_edges += 1,
        }
    }
    out.closed = out.boundary_edges == 0 && out.non_manifold_edges == 0;
    out.oriented &= out.closed;
    out.non_manifold_vertices = fan_count_excess(mesh);
    out.volume = tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| p[i as usize]);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0;
    // Every triangle probed: the local test over the whole mesh.
    out.self_intersecting_triangles = crossings_near(p, &tris, &vec![true; tris.len()]);
    let grid = Grid::new(p, &tris);
    if out.closed {
        out.thinnest_wall = thinnest_wall(p, mesh, &normals, &tris, &grid);
    }
    out
}

/// A polygon's area-weighted normal (Newell's method: any planar or near-planar loop).
pub fn newell(p: &[Point], f: &[u32]) -> Vector3<f64> {
    let mut n = Vector3::zeros();
    for k in 0..f.len() {
        let (a, b) = (p[f[k] as usize], p[f[(k + 1) % f.len()] as usize]);
        n += Vector3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        );
    }
    n * 0.5
}

/// Vertices whose incident faces form more than one edge-connected fan.
fn fan_count_excess(mesh: &Polygons) -> usize {
    // Per vertex, its faces' neighbour pairs (prev, next): faces of one fan chain through them.
    let mut around: Vec<Vec<(u32, u32)>> = vec![Vec::new(); mesh.positions.len()];
    for f in &mesh.faces {
        let m = f.len();
        for k in 0..m {
            around[f[k] as usize].push((f[(k + m - 1) % m], f[(k + 1) % m]));
        }
    }
    around
        .iter()
        .filter(|links| {
            if links.len() < 2 {
                return false;
            }
            // Union-find over the faces at this vertex, joined where they share a neighbour.
            let mut parent: Vec<usize> = (0..links.len()).collect();
            fn root(p: &mut [usize], mut i: usize) -> usize {
                while p[i] != i {
                    p[i] = p[p[i]];
                    i = p[i];
                }
                i
            }
            let mut by_neighbour: HashMap<u32, usize> = HashMap::new();
            for (i, &(a, b)) in links.iter().enumerate() {
                for v in [a, b] {
                    if let Some(&j) = by_neighbour.get(&v) {
                        let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                        parent[ri] = rj;
                    } else {
                        by_neighbour.insert(v, i);
                    }
                }
            }
            let first = root(&mut parent, 0);
            (1..links.len()).any(|i| root(&mut parent, i) != first)
        })
        .count()
}

/// Triangles bucketed in a uniform grid of cells about twice their mean size.
struct Grid {
    lo: Point,
    cell: f64,
    dims: [usize; 3],
    cells: HashMap<[usize; 3], Vec<u32>>,
}

impl Grid {
    fn new(p: &[Point], tris: &[[u32; 3]]) -> Self {
        let (mut lo, mut hi) = (
            Point::repeat(f64::INFINITY),
            Point::repeat(f64::NEG_INFINITY),
        );
        let mut size = 0.0;
        for t in tris {
            let (a, b) = bounds(p, t);
            lo = lo.inf(&a);
            hi = hi.sup(&b);
            size += (b - a).norm();
        }
        let extent = (hi - lo).max().max(1e-9);
        // Cells ~2 triangles across, at most 256 a side.
        let cell = (2.0 * size / tris.len().max(1) as f64)
            .max(extent / 256.0)
            .max(1e-9);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell) as usize + 1).min(257));
        let mut g = Grid {
            lo,
            cell,
            dims,
            cells: HashMap::new(),
        };
        for (i, t) in tris.iter().enumerate() {
            let (a, b) = bounds(p, t);
            let (c0, c1) = (g.index(&a), g.index(&b));
            for x in c0[0]..=c1[0] {
                for y in c0[1]..=c1[1] {
                    for z in c0[2]..=c1[2] {
                        g.cells.entry([x, y, z]).or_default().push(i as u32);
                    }
                }
            }
        }
        g
    }

    fn index(&self, q: &Point) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let v = ((q[k] - self.lo[k]) / self.cell).floor();
            (v.max(0.0) as usize).min(self.dims[k] - 1)
        })
    }
}

#[inline]
fn bounds(p: &[Point], t: &[u32; 3]) -> (Point, Point) {
    let (a, b, c) = (&p[t[0] as usize], &p[t[1] as usize], &p[t[2] as usize]);
    (a.inf(b).inf(c), a.sup(b).sup(c))
}

/// The ray o + s·d's parameter s where it crosses triangle t (None: it does not): strictly
/// inside by `eps` (barycentric) when positive, its edges and corners included when negative.
fn ray_triangle(p: &[Point], o: &Point, d: &Vector3<f64>, t: &[u32; 3], eps: f64) -> Option<f64> {
    let [v0, v1, v2] = t.map(|i| p[i as usize]);
    let (e1, e2) = (v1 - v0, v2 - v0);
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    let scale = e1.norm() * e2.norm() * d.norm();
    if det.abs() <= 1e-12 * scale.max(1e-300) {
        return None;
    }
    let s = o - v0;
    let u = s.dot(&h) / det;
    let q = s.cross(&e1);
    let v = d.dot(&q) / det;
    if u <= eps || v <= eps || u + v >= 1.0 - eps {
        return None;
    }
    Some(e2.dot(&q) / det)
}

/// The smallest distance from a vertex inwards (against its normal) to a
/// triangle not touching it.
fn thinnest_wall(
    p: &[Point],
    mesh: &Polygons,
    normals: &[Vector3<f64>],
    tris: &[[u32; 3]],
    grid: &Grid,
) -> Option<f64> {
    // Each face's unit normal counts once at its corners (a box's corner looks along its
    // diagonal, however its faces are split).
    let mut vn = vec![Vector3::zeros(); p.len()];
    for (f, n) in mesh.faces.iter().zip(normals) {
        let n = n.try_normalize(1e-300).unwrap_or_default();
        for &i in f {
            vn[i as usize] += n;
        }
    }
    let mut best: Option<f64> = None;
    for (i, n) in vn.iter().enumerate() {
        let Some(d) = n.try_normalize(1e-300).map(|n| -n) else {
            continue;
        };
        let o = p[i];
        // The cells the ray passes through, nearest first (Amanatides & Woo): a triangle is in
        // every cell its box meets, so the cell holding a hit point lists the triangle hit;
        // stop once the nearest hit found lies before the next cell's entry.
        let mut key = grid.index(&o).map(|k| k as i64);
        let mut next = [0.0f64; 3];
        let mut delta = [f64::INFINITY; 3];
        let mut step = [0i64; 3];
        for k in 0..3 {
            if d[k] != 0.0 {
                step[k] = if d[k] > 0.0 { 1 } else { -1 };
                let edge = grid.lo[k] + (key[k] + (d[k] > 0.0) as i64) as f64 * grid.cell;
                next[k] = ((edge - o[k]) / d[k]).max(0.0);
                delta[k] = grid.cell / d[k].abs();
            } else {
                next[k] = f64::INFINITY;
            }
        }
        let mut found: Option<f64> = None;
        loop {
            let c = key.map(|v| v as usize);
            for &t in grid.cells.get(&c).into_iter().flatten() {
                let tri = &tris[t as usize];
                if tri.contains(&(i as u32)) {
                    continue;
                }
                if let Some(h) = ray_triangle(p, &o, &d, tri, -1e-9).filter(|&h| h > 0.0) {
                    found = Some(found.map_or(h, |f: f64| f.min(h)));
                }
            }
            let k = (0..3)
                .min_by(|&a, &b| next[a].total_cmp(&next[b]))
                .unwrap_or(0);
            if found.is_some_and(|f| f <= next[k]) || !next[k].is_finite() {
                break;
            }
            key[k] += step[k];
            if key[k] < 0 || key[k] >= grid.dims[k] as i64 {
                break;
            }
            next[k] += delta[k];
        }
        if let Some(f) = found {
            best = Some(best.map_or(f, |b: f64| b.min(f)));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 10 mm boxes in one mesh, the second shifted by `offset`.
    fn two_cubes(offset: Vector3<f64>) -> Polygons {
        let mut two = cube(10.0);
        let base = two.positions.len() as u32;
        let other = cube(10.0);
        two.positions
            .extend(other.positions.iter().map(|q| q + offset));
        two.faces.extend(
            other
                .faces
                .iter()
                .map(|f| f.iter().map(|i| i + base).collect()),
        );
        two
    }

    /// Each quad as two triangles, as the guard splits them.
    fn fan(m: &Polygons) -> Vec<[u32; 3]> {
        m.faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect()
    }

    /// A box as 6 quads, outward counter-clockwise.
    fn cube(side: f64) -> Polygons {
        let positions = (0..8)
            .map(|i| {
                Point::new(
                    side * (i & 1) as f64,
                    side * (i >> 1 & 1) as f64,
                    side * (i >> 2 & 1) as f64,
                )
            })
            .collect();
        let faces = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ]
        .iter()
        .map(|f| f.to_vec())
        .collect();
        Polygons { positions, faces }
    }

    /// A box of `sx`×`sy`×`sz` whose faces are split 2×2 (a vertex at each face's centre).
    fn slab(sx: f64, sy: f64, sz: f64) -> Polygons {
        let mut m = Polygons::default();
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut vertex = |q: [f64; 3], m: &mut Polygons| -> u32 {
            let key = q.map(|c| (c * 1e6).round() as i64);
            *index.entry(key).or_insert_with(|| {
                m.positions.push(Point::new(q[0], q[1], q[2]));
                m.positions.len() as u32 - 1
            })
        };
        let size = [sx, sy, sz];
        for axis in 0..3 {
            for side in [0.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for i in 0..2 {
                    for j in 0..2 {
                        let mut f = Vec::new();
                        for (a, b) in [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)] {
                            let mut q = [0.0; 3];
                            q[axis] = side * size[axis];
                            q[u] = a as f64 * 0.5 * size[u];
                            q[v] = b as f64 * 0.5 * size[v];
                            f.push(vertex(q, &mut m));
                        }
                        // (u, v, axis) is right-handed: counter-clockwise seen from +axis.
                        if side == 0.0 {
                            f.reverse();
                        }
                        m.faces.push(f);
                    }
                }
            }
        }
        m
    }

    #[test]
    fn a_box_is_a_solid_of_its_volume_and_thickness() {
        let c = check(&cube(10.0));
        assert!(c.is_solid(), "{c:?}");
        assert!((c.volume - 1000.0).abs() < 1e-9, "{}", c.volume);
        assert_eq!((c.folded_edges, c.max_fold_deg.round()), (0, 90.0));
        assert!((c.shortest_edge - 10.0).abs() < 1e-12);
        // Corners look along the diagonal; a face's centre straight across.
        assert!(
            (c.thinnest_wall.unwrap() - 300f64.sqrt()).abs() < 1e-6,
            "{c:?}"
        );
        let c = check(&slab(40.0, 30.0, 4.0));
        assert!(c.is_solid(), "{c:?}");
        assert!((c.volume - 4800.0).abs() < 1e-9, "{}", c.volume);
        assert!((c.thinnest_wall.unwrap() - 4.0).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn a_lines_candidates_count_every_share_as_crossings_near() {
        // A box moved straight through another: apart at both ends, crossing on the way.
        let two = two_cubes(Vector3::new(-20.0, 2.0, 3.0));
        // The second box's points follow the first's.
        let base = two.positions.len() / 2;
        let tris = fan(&two);
        let a = two.positions.clone();
        let b: Vec<Point> = a
            .iter()
            .enumerate()
            .map(|(i, q)| q + Vector3::new(if i >= base { 40.0 } else { 0.0 }, 0.0, 0.0))
            .collect();
        // Only the moving box probed, as the guard probes the faces a step moved.
        let probe: Vec<bool> = (0..tris.len()).map(|i| i >= 12).collect();
        let pairs = CrossingCandidates::new(&a, &b, &tris, &probe);
        let fans = Fans::new(&tris, a.len());
        let mut crossed = 0;
        // Every pair with a probed triangle tested, no grid: what the candidates must agree with.
        let brute = |p: &[Point]| {
            let mut hit = vec![false; tris.len()];
            for i in 0..tris.len() {
                for j in i + 1..tris.len() {
                    if (probe[i] || probe[j]) && crosses(p, &tris[i], &tris[j]) {
                        hit[i] = true;
                        hit[j] = true;
                    }
                }
            }
            hit.iter().filter(|&&h| h).count()
        };
        for k in 0..=20 {
            let t = k as f64 / 20.0;
            let p: Vec<Point> = a.iter().zip(&b).map(|(x, y)| x + (y - x) * t).collect();
            let all = brute(&p);
            assert_eq!(pairs.crossings(&p, &tris, &fans), all, "t = {t}");
            assert_eq!(crossings_near(&p, &tris, &probe), all, "t = {t}");
            crossed += (all > 0) as usize;
        }
        assert_eq!(crossings_near(&a, &tris, &probe), 0);
        assert_eq!(crossings_near(&b, &tris, &probe), 0);
        // Overlapping for t in (0.25, 0.75): the candidates must not have missed it.
        assert!(crossed >= 9, "crossing at {crossed} of 21 shares");
        // The candidates of one end alone miss the crossing mid-way (so the line matters).
        let ends = CrossingCandidates::new(&a, &a, &tris, &probe);
        let mid: Vec<Point> = a.iter().zip(&b).map(|(x, y)| x + (y - x) * 0.5).collect();
        assert_eq!(ends.crossings(&mid, &tris, &fans), 0);
    }

    #[test]
    fn crumpled_surfaces_cross_where_every_pair_tested_says() {
        // A finely split cube crumpled by ever larger random moves (a linear congruential
        // draw): the fans that lie flat skip their pairs, and the count must not change.
        let quads = crate::mesh::QuadMesh::cube(10.0, 6);
        let tris: Vec<[u32; 3]> = quads
            .faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        let fans = Fans::new(&tris, quads.positions.len());
        let mut state = 20261225u64;
        let mut draw = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut flat_skipped = 0;
        for k in 0..12 {
            let amp = 0.5 * k as f64;
            let p: Vec<Point> = quads
                .positions
                .iter()
                .map(|q| q + Vector3::new(draw(), draw(), draw()) * amp)
                .collect();
            let mut hit = vec![false; tris.len()];
            for i in 0..tris.len() {
                for j in i + 1..tris.len() {
                    if crosses(&p, &tris[i], &tris[j]) {
                        hit[i] = true;
                        hit[j] = true;
                    }
                }
            }
            let all = hit.iter().filter(|&&h| h).count();
            let every = vec![true; tris.len()];
            assert_eq!(crossings_near(&p, &tris, &every), all, "amplitude {amp}");
            flat_skipped += (0..p.len() as u32).filter(|&v| fans.flat(&p, v)).count();
            if k == 11 {
                assert!(all > 0, "the strongest crumple crosses");
            }
        }
        assert!(flat_skipped > 0);
    }

    #[test]
    fn holes_flips_folds_and_crossings_are_each_found() {
        let mut open = cube(10.0);
        open.faces.pop();
        let c = check(&open);
        assert!(!c.closed && c.boundary_edges == 4 && !c.is_solid(), "{c:?}");

        let mut flipped = cube(10.0);
        flipped.faces[0].reverse();
        let c = check(&flipped);
        assert!(c.closed && !c.oriented && !c.is_solid(), "{c:?}");

        // Two boxes overlapping: every face of each closed, their walls crossing.
        let two = two_cubes(Vector3::new(5.0, 4.0, 3.0));
        let c = check(&two);
        assert!(
            c.closed && c.self_intersecting_triangles > 0 && !c.is_solid(),
            "{c:?}"
        );
        // The local test agrees: all probed, or one box (every crossing involves both).
        let tris = fan(&two);
        let all = vec![true; tris.len()];
        assert_eq!(
            crossings_near(&two.positions, &tris, &all),
            c.self_intersecting_triangles
        );
        let first: Vec<bool> = (0..tris.len()).map(|i| i < 12).collect();
        assert_eq!(
            crossings_near(&two.positions, &tris, &first),
            c.self_intersecting_triangles
        );
        let none = vec![false; tris.len()];
        assert_eq!(crossings_near(&two.positions, &tris, &none), 0);

        // A corner pushed through the opposite face: folded and self-intersecting.
        let mut dented = cube(10.0);
        dented.positions[7] = Point::new(3.0, 3.0, -4.0);
        let c = check(&dented);
        assert!(
            c.self_intersecting_triangles > 0 && c.folded_edges > 0,
            "{c:?}"
        );

        // Two boxes touching at one corner: closed, but not a 2-manifold there.
        let mut touching = two_cubes(Vector3::new(10.0, 10.0, 10.0));
        let base = (touching.positions.len() / 2) as u32;
        // Weld box 2's vertex 0 onto box 1's vertex 7.
        for f in touching.faces.iter_mut() {
            for i in f.iter_mut() {
                if *i == base {
                    *i = 7;
                }
            }
        }
        let c = check(&touching);
        assert!(
            c.closed && c.non_manifold_vertices == 1 && !c.is_solid(),
            "{c:?}"
        );

        let mut bad = cube(10.0);
        bad.positions[0].x = f64::NAN;
        bad.faces.push(vec![0, 99, 1]);
        assert_eq!(check(&bad).invalid, 2);
    }
}
