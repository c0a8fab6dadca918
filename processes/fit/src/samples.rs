//! Silhouette samples as bitsets, and what covers them: the bookkeeping of the finger search
//! (which grid samples of every view a palm or a finger's configuration explains).

use crate::silhouette::View;
use handclay_geometry::Point;
use nalgebra::Vector2;

/// Silhouette samples as bits: view v's sample k is bit `offset[v] + k`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bits(pub Vec<u64>);

impl Bits {
    pub fn zeros(n: usize) -> Self {
        Bits(vec![0; n.div_ceil(64)])
    }
    pub fn set(&mut self, i: usize) {
        self.0[i / 64] |= 1 << (i % 64);
    }
    pub fn count(&self) -> u32 {
        self.0.iter().map(|w| w.count_ones()).sum()
    }
    pub fn count_or(&self, other: &Bits) -> u32 {
        self.0
            .iter()
            .zip(&other.0)
            .map(|(a, b)| (a | b).count_ones())
            .sum()
    }
    pub fn or_into(&self, other: &Bits, out: &mut Bits) {
        for ((o, a), b) in out.0.iter_mut().zip(&self.0).zip(&other.0) {
            *o = a | b;
        }
    }
}

/// Sets the bits of view `v`'s grid samples within `radius` of the projected segment a–b.
pub fn cover_capsule(
    view: &View,
    offset: usize,
    a: &Point,
    b: &Point,
    radius: f64,
    bits: &mut Bits,
) {
    let project = |p: &Point| {
        let h = view.p * p.push(1.0);
        (h.z > 1.0).then(|| (Vector2::new(h.x / h.z, h.y / h.z), h.z))
    };
    let (Some((pa, za)), Some((pb, zb))) = (project(a), project(b)) else {
        return;
    };
    let r = radius * view.focal / (0.5 * (za + zb));
    let (lx, hx) = (pa.x.min(pb.x) - r, pa.x.max(pb.x) + r);
    let (ly, hy) = (pa.y.min(pb.y) - r, pa.y.max(pb.y) + r);
    let Some((gx0, gx1, gy0, gy1)) = view.grid_cells(lx, ly, hx, hy) else {
        return;
    };
    let ab = pb - pa;
    let l2 = ab.norm_squared();
    let (off, step) = view.grid_geometry();
    for gy in gy0..=gy1 {
        let y = off.1 + step * gy as f64;
        // The row's points within r of the segment: an interval (the capsule is convex), the
        // union of the two end discs' chords and the band's.
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for c in [pa, pb] {
            let dy = y - c.y;
            if dy.abs() <= r {
                let h = (r * r - dy * dy).sqrt();
                lo = lo.min(c.x - h);
                hi = hi.max(c.x + h);
            }
        }
        if l2 > 1e-12 {
            // Points whose projection falls inside the segment and lie within r of its line:
            // |(p − a) × d| ≤ r·|d| and 0 ≤ (p − a)·d ≤ |d|², both linear in x on the row.
            let (dx, dyv) = (ab.x, ab.y);
            let len = l2.sqrt();
            let mut band = (f64::MIN, f64::MAX);
            let mut clip = |k: f64, c: f64, lo_v: f64, hi_v: f64| {
                // lo_v ≤ k·x + c ≤ hi_v
                if k.abs() < 1e-12 {
                    if c < lo_v || c > hi_v {
                        band = (1.0, 0.0);
                    }
                } else {
                    let (x1, x2) = ((lo_v - c) / k, (hi_v - c) / k);
                    band = (band.0.max(x1.min(x2)), band.1.min(x1.max(x2)));
                }
            };
            // cross = (x − a.x)·dy − (y − a.y)·dx
            clip(dyv, -pa.x * dyv - (y - pa.y) * dx, -r * len, r * len);
            // dot = (x − a.x)·dx + (y − a.y)·dy
            clip(dx, -pa.x * dx + (y - pa.y) * dyv, 0.0, l2);
            if band.0 <= band.1 {
                lo = lo.min(band.0);
                hi = hi.max(band.1);
            }
        }
        view.set_row_bits(gy, lo, hi, gx0, gx1, offset, bits);
    }
}

/// Sets the bits of view `view`'s grid samples inside the convex polygon `hull`, row by row.
pub fn cover_convex(view: &View, offset: usize, hull: &[Vector2<f64>], bits: &mut Bits) {
    if hull.len() < 3 {
        return;
    }
    let (mut lx, mut ly, mut hx, mut hy) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for q in hull {
        lx = lx.min(q.x);
        ly = ly.min(q.y);
        hx = hx.max(q.x);
        hy = hy.max(q.y);
    }
    let Some((gx0, gx1, gy0, gy1)) = view.grid_cells(lx, ly, hx, hy) else {
        return;
    };
    let (off, step) = view.grid_geometry();
    for gy in gy0..=gy1 {
        let y = off.1 + step * gy as f64;
        // Where the row crosses the polygon's edges: the interval between the crossings.
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for i in 0..hull.len() {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            if (a.y <= y && y <= b.y) || (b.y <= y && y <= a.y) {
                let x = if (b.y - a.y).abs() < 1e-12 {
                    lo = lo.min(a.x.min(b.x));
                    hi = hi.max(a.x.max(b.x));
                    continue;
                } else {
                    a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y)
                };
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
        view.set_row_bits(gy, lo, hi, gx0, gx1, offset, bits);
    }
}

/// Convex hull (Andrew's monotone chain).
pub fn convex_hull(mut pts: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if pts.len() < 3 {
        return pts;
    }
    let mut h: Vec<Vector2<f64>> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while h.len() >= start + 2 {
                let (a, b) = (h[h.len() - 2], h[h.len() - 1]);
                if (b - a).perp(&(p - a)) <= 0.0 {
                    h.pop();
                } else {
                    break;
                }
            }
            h.push(*p);
        }
        h.pop();
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::silhouette::View;
    use handclay_geometry::camera::Camera;
    use handclay_geometry::image::Mask;
    use nalgebra::Matrix3x4;

    /// Whether point p lies in the convex polygon `hull` (counter-clockwise or clockwise).
    fn in_convex(p: &Vector2<f64>, hull: &[Vector2<f64>]) -> bool {
        let n = hull.len();
        if n < 3 {
            return false;
        }
        let mut sign = 0.0;
        for i in 0..n {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            let c = (b - a).perp(&(p - a));
            if c != 0.0 {
                if sign == 0.0 {
                    sign = c.signum();
                } else if c.signum() != sign {
                    return false;
                }
            }
        }
        true
    }

    /// A view whose silhouette fills its middle: a dense grid of samples to cover.
    fn view() -> View {
        let mut m = Mask::new(200, 160);
        for y in 20..140 {
            for x in 20..180 {
                m.data[(y * 200 + x) as usize] = 255;
            }
        }
        let cam = Camera {
            name: "t".into(),
            width: 200,
            height: 160,
            p: Matrix3x4::new(
                500.0, 0.0, 100.0, 0.0, 0.0, 500.0, 80.0, 0.0, 0.0, 0.0, 1.0, 400.0,
            ),
        };
        View::new(&cam, &m)
    }

    #[test]
    fn row_coverage_matches_a_test_per_sample() {
        let v = view();
        let mut rng = handclay_geometry::rng::Rng::new(8);
        for _ in 0..200 {
            let mut pt = || Vector2::new(rng.range(0.0, 200.0), rng.range(0.0, 160.0));
            let hull = convex_hull((0..6).map(|_| pt()).collect());
            let mut a = Bits::zeros(v.grid.len());
            cover_convex(&v, 0, &hull, &mut a);
            for (k, s) in v.grid.iter().enumerate() {
                let want = in_convex(s, &hull);
                let got = a.0[k / 64] >> (k % 64) & 1 == 1;
                // Samples exactly on an edge may go either way.
                let on_edge = hull
                    .iter()
                    .zip(hull.iter().cycle().skip(1))
                    .any(|(p, q)| ((q - p).perp(&(s - p)) / (q - p).norm().max(1e-9)).abs() < 1e-6);
                assert!(want == got || on_edge, "hull sample {k}");
            }
        }
        // Capsules: the projection of a segment in the camera, against the distance test.
        for _ in 0..200 {
            let mut pt3 = || {
                Point::new(
                    rng.range(-60.0, 60.0),
                    rng.range(-50.0, 50.0),
                    rng.range(-30.0, 30.0),
                )
            };
            let (a3, b3) = (pt3(), pt3());
            let radius = rng.range(2.0, 15.0);
            let mut got = Bits::zeros(v.grid.len());
            cover_capsule(&v, 0, &a3, &b3, radius, &mut got);
            let pr = |p: &Point| {
                let h = v.p * p.push(1.0);
                (Vector2::new(h.x / h.z, h.y / h.z), h.z)
            };
            let ((pa, za), (pb, zb)) = (pr(&a3), pr(&b3));
            let r = radius * v.focal / (0.5 * (za + zb));
            for (k, s) in v.grid.iter().enumerate() {
                let ab = pb - pa;
                let t = ((s - pa).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                let d = (s - (pa + ab * t)).norm();
                let g = got.0[k / 64] >> (k % 64) & 1 == 1;
                assert!(
                    g == (d <= r) || (d - r).abs() < 1e-6,
                    "capsule sample {k}: {d} vs {r}"
                );
            }
        }
    }
}
