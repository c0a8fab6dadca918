//! Each vertex's fan (the triangles round it) and whether it lies flat: seen along its normal,
//! every triangle turned the same way and the fan going round once. Two triangles sharing only
//! that vertex then cannot cross ([`Fans::flat`]), which settles most pairs the crossing test
//! meets on a smooth surface for a few products per vertex instead of two segment tests per
//! pair.

use crate::Point;
use nalgebra::Vector3;

/// Relative margin of the sign tests: a fan nearly edge-on to its normal is left to the full
/// test.
const MARGIN: f64 = 1e-9;
/// Fans of more triangles are left to the full test (the clay's have 4 to 8).
const MAX_FAN: usize = 16;

/// The triangles round each vertex of a triangle mesh, and which fans are closed (each of the
/// vertex's edges in two of its triangles: only a closed fan can go round once).
#[derive(Clone, Debug, Default)]
pub struct Fans {
    start: Vec<u32>,
    /// Per fan triangle, its two corners other than the vertex, in the triangle's order.
    rims: Vec<[u32; 2]>,
    closed: Vec<bool>,
}

impl Fans {
    pub fn new(tris: &[[u32; 3]], vertices: usize) -> Self {
        let mut start = vec![0u32; vertices + 1];
        for t in tris {
            for &v in t {
                if (v as usize) < vertices {
                    start[v as usize + 1] += 1;
                }
            }
        }
        for v in 1..start.len() {
            start[v] += start[v - 1];
        }
        let mut fill = start.clone();
        let mut rims = vec![[0u32; 2]; start[vertices] as usize];
        for t in tris {
            for k in 0..3 {
                let v = t[k] as usize;
                if v < vertices {
                    rims[fill[v] as usize] = [t[(k + 1) % 3], t[(k + 2) % 3]];
                    fill[v] += 1;
                }
            }
        }
        let closed = (0..vertices)
            .map(|v| {
                let fan = &rims[start[v] as usize..start[v + 1] as usize];
                // Each rim corner is where one triangle ends and the next begins.
                fan.len() >= 3
                    && fan.iter().all(|&[a, b]| {
                        fan.iter().filter(|r| r[1] == a).count() == 1
                            && fan.iter().filter(|r| r[0] == b).count() == 1
                    })
            })
            .collect();
        Fans {
            start,
            rims,
            closed,
        }
    }

    pub fn vertices(&self) -> usize {
        self.closed.len()
    }

    /// Whether vertex `v`'s fan lies flat at positions `p`. Then no two of its triangles that
    /// share only `v` cross: seen along the fan's normal n each is a wedge turned the same way
    /// and the wedges tile the turn once, so two that share no edge meet only at v, and in
    /// space only on the line through v along n, which each meets only at v.
    pub fn flat(&self, p: &[Point], v: u32) -> bool {
        let v = v as usize;
        if !self.closed.get(v).copied().unwrap_or(false) {
            return false;
        }
        let fan = &self.rims[self.start[v] as usize..self.start[v + 1] as usize];
        if fan.len() > MAX_FAN {
            return false;
        }
        let o = p[v];
        // Each wedge's arms and turn (the cross product of its arms); the fan's normal the
        // mean of the wedges' unit normals (an area-weighted one can lie edge-on to a small
        // face at a corner; any normal all wedges turn about proves the point).
        let mut arms = [[Vector3::zeros(); 2]; MAX_FAN];
        let mut turns = [(Vector3::zeros(), 0.0); MAX_FAN];
        let mut n = Vector3::zeros();
        for (k, &[a, b]) in fan.iter().enumerate() {
            let (x, y) = (p[a as usize] - o, p[b as usize] - o);
            let c = x.cross(&y);
            let l = c.norm();
            if !(l > 0.0 && l.is_finite()) {
                return false;
            }
            n += c / l;
            arms[k] = [x, y];
            turns[k] = (c, l);
        }
        let nn = n.norm();
        if nn <= 0.0 || !nn.is_finite() {
            return false;
        }
        // Every wedge turned the same way about n, by a margin.
        if !turns[..fan.len()]
            .iter()
            .all(|(c, l)| c.dot(&n) > MARGIN * l * nn)
        {
            return false;
        }
        // Going round once: the first wedge's bisector r lies in that wedge only (counted
        // inclusively, so a bisector on another's side counts against the fan). x turns
        // towards r about n when (x × r)·n = x·(r × n) ≥ 0, and r towards y when y·(r × n) ≤ 0.
        let [x0, y0] = arms[0];
        let r = x0.normalize() + y0.normalize();
        let m = r.cross(&n);
        let lim = MARGIN * r.norm() * nn;
        arms[..fan.len()]
            .iter()
            .filter(|[x, y]| {
                let (sx, sy) = (x.dot(&m), -y.dot(&m));
                (sx >= 0.0 || sx >= -lim * x.norm()) && (sy >= 0.0 || sy >= -lim * y.norm())
            })
            .count()
            == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square pyramid's apex over four triangles, the base a fan of two.
    fn pyramid(h: f64) -> (Vec<Point>, Vec<[u32; 3]>) {
        let p = vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(1.0, 1.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(0.5, 0.5, h),
        ];
        let tris = vec![
            [0, 1, 4],
            [1, 2, 4],
            [2, 3, 4],
            [3, 0, 4],
            [0, 2, 1],
            [0, 3, 2],
        ];
        (p, tris)
    }

    #[test]
    fn a_convex_corner_lies_flat_and_a_twisted_fan_does_not() {
        let (mut p, tris) = pyramid(1.0);
        let fans = Fans::new(&tris, p.len());
        assert!((0..5).all(|v| fans.flat(&p, v)));
        // The apex pushed through the base: its fan now turned the other way round the base's
        // normal, yet still flat about its own (pointing down).
        p[4].z = -1.0;
        assert!(fans.flat(&p, 4));
        // One rim corner dragged round past its neighbour, seen from above: two wedges turned
        // back, the fan going round no times, about any normal.
        let (mut q, _) = pyramid(1.0);
        q[1] = Point::new(-0.346, 0.808, 0.0);
        assert!(!fans.flat(&q, 4));
        // An open fan (a lone triangle) is never flat.
        let lone = Fans::new(&[[0, 1, 2]], 3);
        assert!(!lone.flat(&p[..3], 0));
    }
}
