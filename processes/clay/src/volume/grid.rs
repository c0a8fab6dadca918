//! The clay's signed distance (mm, negative inside) on a regular grid of points.

use handclay_geometry::mesh::Point;

#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// The position of grid point (0, 0, 0) and the spacing (mm).
    pub origin: Point,
    pub h: f64,
    /// Points along x, y, z.
    pub n: [usize; 3],
    /// x fastest, then y, then z.
    pub phi: Vec<f32>,
}

impl Grid {
    /// A grid over the box `lo..hi` (grown to whole cells) with `phi` sampled from `f`.
    pub fn sample(lo: Point, hi: Point, h: f64, f: impl Fn(&Point) -> f64) -> Self {
        let n = [0, 1, 2].map(|a| ((hi[a] - lo[a]) / h).ceil() as usize + 1);
        let mut g = Grid {
            origin: lo,
            h,
            n,
            phi: vec![0.0; n[0] * n[1] * n[2]],
        };
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let x = g.point(i, j, k);
                    let at = g.index(i, j, k);
                    g.phi[at] = f(&x) as f32;
                }
            }
        }
        g
    }

    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    #[inline]
    pub fn coords(&self, g: usize) -> [usize; 3] {
        let i = g % self.n[0];
        let r = g / self.n[0];
        [i, r % self.n[1], r / self.n[1]]
    }

    #[inline]
    pub fn point(&self, i: usize, j: usize, k: usize) -> Point {
        self.origin + Point::new(i as f64, j as f64, k as f64) * self.h
    }

    #[inline]
    pub fn position(&self, g: usize) -> Point {
        let [i, j, k] = self.coords(g);
        self.point(i, j, k)
    }

    /// Grid points (inclusive index ranges) inside the box `lo..hi`, kept off the grid's border
    /// (its points stay outside the clay, so the surface stays closed); None if none are.
    pub fn points_in(&self, lo: &Point, hi: &Point) -> Option<([usize; 3], [usize; 3])> {
        let mut a = [0usize; 3];
        let mut b = [0usize; 3];
        for ax in 0..3 {
            let l = ((lo[ax] - self.origin[ax]) / self.h).ceil().max(1.0);
            let u = ((hi[ax] - self.origin[ax]) / self.h)
                .floor()
                .min((self.n[ax] - 2) as f64);
            if l.is_nan() || u.is_nan() || l > u {
                return None;
            }
            a[ax] = l as usize;
            b[ax] = u as usize;
        }
        Some((a, b))
    }

    /// The centre of the grid's box.
    pub fn centre(&self) -> Point {
        self.point(0, 0, 0)
            + Point::new(
                (self.n[0] - 1) as f64,
                (self.n[1] - 1) as f64,
                (self.n[2] - 1) as f64,
            ) * (0.5 * self.h)
    }
}
