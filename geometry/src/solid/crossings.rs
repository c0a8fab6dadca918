//! Which triangles of a mesh cross another: pairs found through a uniform grid of boxes,
//! tested exactly ([`crosses`]); for a local edit only the pairs near the triangles it moved,
//! and for an edit scaled back along a line (the clay's solid guard) the pairs found once.

use super::{bounds, ray_triangle, Fans};
use crate::Point;
use nalgebra::Vector3;

/// A triangle's plane as [`crosses`] tests against it: a corner, the (unnormalised) normal, and
/// the distance along it within which a point counts as on the plane. Kept per triangle by
/// [`CrossingCandidates::crossings`], which tests each triangle against many.
#[derive(Clone, Copy, Debug)]
struct TrianglePlane {
    a0: Point,
    nrm: Vector3<f64>,
    tol: f64,
}

impl TrianglePlane {
    #[inline]
    fn of(p: &[Point], t: &[u32; 3]) -> Self {
        let [a0, a1, a2] = t.map(|i| p[i as usize]);
        let nrm = (a1 - a0).cross(&(a2 - a0));
        let tol = 1e-12 * nrm.norm() * (a1 - a0).norm().max((a2 - a0).norm());
        TrianglePlane { a0, nrm, tol }
    }
}

/// Whether two triangles of one mesh cross: never when they share an edge; when they share
/// one corner, beyond it (each one's edge opposite the corner against the other); otherwise
/// when an edge of either pierces the other.
pub fn crosses(p: &[Point], ti: &[u32; 3], tj: &[u32; 3]) -> bool {
    let (pi, pj) = (TrianglePlane::of(p, ti), TrianglePlane::of(p, tj));
    crosses_with(p, ti, tj, &pi, &pj)
}

/// [`crosses`] with the triangles' planes given.
fn crosses_with(
    p: &[Point],
    ti: &[u32; 3],
    tj: &[u32; 3],
    pi: &TrianglePlane,
    pj: &TrianglePlane,
) -> bool {
    let mut shared = [0u32; 3];
    let mut n = 0;
    for &v in ti {
        if tj.contains(&v) {
            shared[n] = v;
            n += 1;
        }
    }
    // Separated by either's plane (the corners off the shared one strictly on one side of
    // it): no crossing. Most neighbours on a smooth surface end here.
    let off_plane = |a: &TrianglePlane, b: &[u32; 3]| {
        let (mut above, mut below) = (false, false);
        for &v in b {
            if shared[..n].contains(&v) {
                continue;
            }
            let d = a.nrm.dot(&(p[v as usize] - a.a0));
            if d > a.tol {
                above = true;
            } else if d < -a.tol {
                below = true;
            } else {
                return false;
            }
        }
        above != below
    };
    if n < 2 && (off_plane(pi, tj) || off_plane(pj, ti)) {
        return false;
    }
    match shared[..n] {
        [] => {
            (0..3).any(|k| segment_hits(p, ti[k], ti[(k + 1) % 3], tj))
                || (0..3).any(|k| segment_hits(p, tj[k], tj[(k + 1) % 3], ti))
        }
        [v] => {
            let opposite = |t: &[u32; 3]| -> [u32; 2] {
                let k = t.iter().position(|&u| u == v).expect("shared");
                [t[(k + 1) % 3], t[(k + 2) % 3]]
            };
            let [a, b] = opposite(ti);
            let [c, d] = opposite(tj);
            segment_hits(p, a, b, tj) || segment_hits(p, c, d, ti)
        }
        _ => false,
    }
}

/// How many of `tris` cross another, testing only pairs with a triangle flagged in `probe`
/// (and only the triangles near the probed ones): a local edit checked without the whole mesh.
pub fn crossings_near(p: &[Point], tris: &[[u32; 3]], probe: &[bool]) -> usize {
    crossings_near_with(p, tris, probe, &Fans::new(tris, p.len()))
}

/// [`crossings_near`] with the mesh's `fans` given (a mesh checked again and again): pairs
/// sharing a corner whose fan lies flat are not even kept.
pub fn crossings_near_with(p: &[Point], tris: &[[u32; 3]], probe: &[bool], fans: &Fans) -> usize {
    let mut flat = FlatAt::new(fans, p);
    CrossingCandidates::build(p, p, tris, probe, Some(&mut flat)).crossings_flat(p, tris, &mut flat)
}

/// Which vertices' fans lie flat at one surface, each asked once.
struct FlatAt<'a> {
    fans: &'a Fans,
    p: &'a [Point],
    /// Per vertex: 0 not yet asked, 1 its fan lies flat, 2 not.
    known: Vec<u8>,
}

impl<'a> FlatAt<'a> {
    fn new(fans: &'a Fans, p: &'a [Point]) -> Self {
        FlatAt {
            fans,
            p,
            known: vec![0; fans.vertices().min(p.len())],
        }
    }

    /// Whether two triangles sharing one corner and no edge are settled apart: that corner's
    /// fan lies flat ([`Fans::flat`]).
    fn apart(&mut self, ti: &[u32; 3], tj: &[u32; 3]) -> bool {
        let Some(v) = ti.iter().copied().find(|v| tj.contains(v)) else {
            return false;
        };
        let Some(known) = self.known.get_mut(v as usize) else {
            return false;
        };
        if *known == 0 {
            *known = if self.fans.flat(self.p, v) { 1 } else { 2 };
        }
        *known == 1
    }
}

/// The pairs of triangles (one flagged in `probe`) whose boxes meet while every point moves in
/// a straight line from `a` to `b`: [`crossings_near`] at any surface on the way, its pairs
/// found once. The solid guard scales a step back along that line, testing each share.
#[derive(Clone, Debug, Default)]
pub struct CrossingCandidates {
    /// The triangles (indices into the mesh's) in any pair, ascending.
    near: Vec<u32>,
    /// Pairs of positions in `tris`.
    pairs: Vec<[u32; 2]>,
}

impl CrossingCandidates {
    pub fn new(a: &[Point], b: &[Point], tris: &[[u32; 3]], probe: &[bool]) -> Self {
        Self::build(a, b, tris, probe, None)
    }

    /// `new`, leaving out pairs `flat` settles apart (only for one surface: its fans at `a`).
    fn build(
        a: &[Point],
        b: &[Point],
        tris: &[[u32; 3]],
        probe: &[bool],
        mut flat: Option<&mut FlatAt>,
    ) -> Self {
        assert_eq!(a.len(), b.len());
        // One surface (a line of no length): each box and side once.
        let still = std::ptr::eq(a, b);
        debug_assert!(still || flat.is_none(), "fans lie flat at one surface only");
        let swept = |t: &[u32; 3]| {
            let (l0, h0) = bounds(a, t);
            if still {
                return (l0, h0);
            }
            let (l1, h1) = bounds(b, t);
            (l0.inf(&l1), h0.sup(&h1))
        };
        let (mut lo, mut hi) = (
            Point::repeat(f64::INFINITY),
            Point::repeat(f64::NEG_INFINITY),
        );
        let mut size = 0.0;
        let mut probed = 0usize;
        for (t, _) in tris.iter().zip(probe).filter(|(_, &q)| q) {
            let b = swept(t);
            lo = lo.inf(&b.0);
            hi = hi.sup(&b.1);
            size += (b.1 - b.0).norm();
            probed += 1;
        }
        if probed == 0 {
            return Self::default();
        }
        // Boxes grown by a hair: a surface recomputed part of the way along (the guard's
        // scaled-back steps) may sit a rounding error outside the straight line.
        let pad = 1e-9 * (hi - lo).max().max(1.0);
        let grow = |(l, h): (Point, Point)| (l.add_scalar(-pad), h.add_scalar(pad));
        let (lo, hi) = grow((lo, hi));
        // A triangle's box misses that box exactly when all its corners (at both ends) lie
        // beyond one of its six faces: each point's side bits (Cohen–Sutherland) once, then
        // an AND per triangle.
        let side = |q: &Point| {
            (0..3).fold(0u8, |s, k| {
                s | (((q[k] < lo[k]) as u8) << (2 * k)) | (((q[k] > hi[k]) as u8) << (2 * k + 1))
            })
        };
        let sides: Vec<u8> = if still {
            a.iter().map(side).collect()
        } else {
            a.iter().zip(b).map(|(p, q)| side(p) & side(q)).collect()
        };
        // The triangles whose boxes reach the probed ones' box, in index order, with their
        // boxes: indexed by position in this list below (a local edit on a large mesh would
        // otherwise fill whole-mesh arrays every call).
        let mut near: Vec<u32> = Vec::new();
        let mut boxes: Vec<(Point, Point)> = Vec::new();
        for (i, t) in tris.iter().enumerate() {
            if sides[t[0] as usize] & sides[t[1] as usize] & sides[t[2] as usize] == 0 {
                near.push(i as u32);
                boxes.push(grow(swept(t)));
            }
        }
        let probe_near: Vec<bool> = near.iter().map(|&i| probe[i as usize]).collect();
        // Cells about a probed triangle's box across (10 % fewer instructions than twice it on
        // the fingers demo); the triangles of each cell counting-sorted.
        let cell = (size / probed as f64).max((hi - lo).max() / 64.0).max(1e-9);
        let inv = 1.0 / cell;
        let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) * inv) as usize + 1);
        let axis = |v: f64, k: usize| (((v - lo[k]) * inv).max(0.0) as usize).min(dims[k] - 1);
        let ranges: Vec<[[usize; 3]; 2]> = boxes
            .iter()
            .map(|b| {
                [
                    [0, 1, 2].map(|k| axis(b.0[k], k)),
                    [0, 1, 2].map(|k| axis(b.1[k], k)),
                ]
            })
            .collect();
        let each = |[c0, c1]: &[[usize; 3]; 2], f: &mut dyn FnMut(usize)| {
            for z in c0[2]..=c1[2] {
                for y in c0[1]..=c1[1] {
                    for x in c0[0]..=c1[0] {
                        f((z * dims[1] + y) * dims[0] + x);
                    }
                }
            }
        };
        let mut start = vec![0u32; dims[0] * dims[1] * dims[2] + 1];
        for r in &ranges {
            each(r, &mut |c| start[c + 1] += 1);
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; *start.last().unwrap_or(&0) as usize];
        for (l, r) in ranges.iter().enumerate() {
            each(r, &mut |c| {
                members[fill[c] as usize] = l as u32;
                fill[c] += 1;
            });
        }
        let mut stamp = vec![u32::MAX; near.len()];
        let mut used = vec![false; near.len()];
        let mut pairs = Vec::new();
        for (i, r) in ranges.iter().enumerate() {
            if !probe_near[i] {
                continue;
            }
            let bi = &boxes[i];
            let ti = &tris[near[i] as usize];
            each(r, &mut |c| {
                for &j in &members[start[c] as usize..start[c + 1] as usize] {
                    let j = j as usize;
                    // Each pair once: a probed pair from its lower triangle.
                    if j == i || stamp[j] == i as u32 || (probe_near[j] && j < i) {
                        continue;
                    }
                    stamp[j] = i as u32;
                    let bj = &boxes[j];
                    if (0..3).any(|k| bi.0[k] > bj.1[k] || bj.0[k] > bi.1[k]) {
                        continue;
                    }
                    // Triangles sharing an edge never cross (`crosses`).
                    let tj = &tris[near[j] as usize];
                    if ti.iter().filter(|v| tj.contains(v)).count() >= 2 {
                        continue;
                    }
                    if flat.as_mut().is_some_and(|f| f.apart(ti, tj)) {
                        continue;
                    }
                    pairs.push([i as u32, j as u32]);
                    used[i] = true;
                    used[j] = true;
                }
            });
        }
        // Only the triangles in a pair are kept, renumbered.
        let mut at = vec![u32::MAX; near.len()];
        let mut kept = Vec::new();
        for (l, &g) in near.iter().enumerate() {
            if used[l] {
                at[l] = kept.len() as u32;
                kept.push(g);
            }
        }
        for pair in &mut pairs {
            *pair = pair.map(|l| at[l as usize]);
        }
        CrossingCandidates { near: kept, pairs }
    }

    /// How many triangles cross another at surface `p` (a surface on the line the candidates
    /// were found for), as [`crossings_near`] counts them; `fans` those of `tris`
    /// (`Fans::new(tris, …)`: a fan of another mesh would settle pairs wrongly).
    pub fn crossings(&self, p: &[Point], tris: &[[u32; 3]], fans: &Fans) -> usize {
        self.crossings_flat(p, tris, &mut FlatAt::new(fans, p))
    }

    fn crossings_flat(&self, p: &[Point], tris: &[[u32; 3]], flat: &mut FlatAt) -> usize {
        let tri = |l: u32| &tris[self.near[l as usize] as usize];
        let boxes: Vec<(Point, Point)> = (0..self.near.len() as u32)
            .map(|l| bounds(p, tri(l)))
            .collect();
        let planes: Vec<TrianglePlane> = (0..self.near.len() as u32)
            .map(|l| TrianglePlane::of(p, tri(l)))
            .collect();
        let mut hit = vec![false; self.near.len()];
        for &[i, j] in &self.pairs {
            let (bi, bj) = (&boxes[i as usize], &boxes[j as usize]);
            if (0..3).any(|k| bi.0[k] > bj.1[k] || bj.0[k] > bi.1[k]) {
                continue;
            }
            let (ti, tj) = (tri(i), tri(j));
            // Two triangles sharing one corner whose fan lies flat do not cross.
            if flat.apart(ti, tj) {
                continue;
            }
            if crosses_with(p, ti, tj, &planes[i as usize], &planes[j as usize]) {
                hit[i as usize] = true;
                hit[j as usize] = true;
            }
        }
        hit.iter().filter(|&&h| h).count()
    }
}

/// Whether segment a–b crosses triangle t strictly inside both (Möller–Trumbore).
fn segment_hits(p: &[Point], a: u32, b: u32, t: &[u32; 3]) -> bool {
    let (o, e) = (p[a as usize], p[b as usize] - p[a as usize]);
    ray_triangle(p, &o, &e, t, 1e-9).is_some_and(|s| s > 1e-9 && s < 1.0 - 1e-9)
}
