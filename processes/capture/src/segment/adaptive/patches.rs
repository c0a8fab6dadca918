//! Texture: the normalised cross-correlation of 7×7 grey patches of frame and background, by
//! summed-area tables over the pixels' box or patch by patch (whichever is cheaper).

use handclay_geometry::image::Rgb;

/// Summed-area tables of the grey frame and background over the box of some pixels, for the
/// normalised cross-correlation of their 7×7 patches (gain-free: a shadow scales the patch).
pub(super) struct Patches {
    x0: usize,
    y0: usize,
    /// The tables' width (the box's plus one).
    tw: usize,
    /// Σi, Σe, Σi², Σe², Σie per corner.
    sums: Vec<[f64; 5]>,
    w: usize,
    h: usize,
}

const PATCH: usize = 3;

impl Patches {
    pub(super) fn new(img: &Rgb, mean: &[[f32; 3]], w: usize, h: usize, at: &[usize]) -> Self {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &k in at {
            let (x, y) = (k % w, k / w);
            x0 = x0.min(x.saturating_sub(PATCH));
            y0 = y0.min(y.saturating_sub(PATCH));
            x1 = x1.max((x + PATCH + 1).min(w));
            y1 = y1.max((y + PATCH + 1).min(h));
        }
        let (bw, bh) = (x1 - x0, y1 - y0);
        let tw = bw + 1;
        if at.len() * (2 * PATCH + 1).pow(2) < bw * bh * 2 {
            // Few pixels in a large box: each patch summed on its own is cheaper.
            return Patches {
                x0,
                y0,
                tw,
                sums: Vec::new(),
                w,
                h,
            };
        }
        let mut sums = vec![[0.0f64; 5]; tw * (bh + 1)];
        for y in 0..bh {
            let mut row = [0.0f64; 5];
            for x in 0..bw {
                let k = (y0 + y) * w + x0 + x;
                let d = &img.data[k * 3..k * 3 + 3];
                let i = (d[0] as u32 + d[1] as u32 + d[2] as u32) as f64;
                let e = (mean[k][0] + mean[k][1] + mean[k][2]) as f64;
                for (r, v) in row.iter_mut().zip([i, e, i * i, e * e, i * e]) {
                    *r += v;
                }
                let up = sums[y * tw + x + 1];
                sums[(y + 1) * tw + x + 1] = [0, 1, 2, 3, 4].map(|c| up[c] + row[c]);
            }
        }
        Patches {
            x0,
            y0,
            tw,
            sums,
            w,
            h,
        }
    }

    /// The correlation of pixel `k`'s patch (clipped to the image) in frame and background.
    pub(super) fn ncc(&self, img: &Rgb, mean: &[[f32; 3]], k: usize) -> f64 {
        let (x, y) = (k % self.w, k / self.w);
        let (ax, ay) = (
            x.saturating_sub(PATCH) - self.x0,
            y.saturating_sub(PATCH) - self.y0,
        );
        let (bx, by) = (
            (x + PATCH + 1).min(self.w) - self.x0,
            (y + PATCH + 1).min(self.h) - self.y0,
        );
        let s = if self.sums.is_empty() {
            let mut s = [0.0f64; 5];
            for yy in ay..by {
                for xx in ax..bx {
                    let q = (self.y0 + yy) * self.w + self.x0 + xx;
                    let d = &img.data[q * 3..q * 3 + 3];
                    let i = (d[0] as u32 + d[1] as u32 + d[2] as u32) as f64;
                    let e = (mean[q][0] + mean[q][1] + mean[q][2]) as f64;
                    for (a, v) in s.iter_mut().zip([i, e, i * i, e * e, i * e]) {
                        *a += v;
                    }
                }
            }
            s
        } else {
            let at = |x: usize, y: usize| self.sums[y * self.tw + x];
            let (p, q, r, t) = (at(bx, by), at(ax, by), at(bx, ay), at(ax, ay));
            [0, 1, 2, 3, 4].map(|c| p[c] - q[c] - r[c] + t[c])
        };
        let n = ((bx - ax) * (by - ay)) as f64;
        let cov = s[4] - s[0] * s[1] / n;
        let (vi, ve) = (s[2] - s[0] * s[0] / n, s[3] - s[1] * s[1] / n);
        if vi <= 0.0 || ve <= 0.0 {
            return 0.0;
        }
        cov / (vi * ve).sqrt()
    }
}
