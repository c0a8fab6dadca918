//! The exact Euclidean distance transform of a binary image (Felzenszwalb and Huttenlocher
//! 2012): the silhouettes' coarse distance maps for searches.

/// Squared Euclidean distance from every pixel to the nearest pixel where `mask[i] == want`
/// (f32::INFINITY when there is none): exact, in two separable passes (Felzenszwalb and
/// Huttenlocher 2012).
pub fn squared_distance(mask: &[u8], w: usize, h: usize, want: u8) -> Vec<f32> {
    const INF: f32 = 1e20;
    let mut g = vec![INF; w * h];
    // Columns: 1-D distance to the nearest wanted pixel, two sweeps.
    for x in 0..w {
        let mut d = INF;
        for y in 0..h {
            let i = y * w + x;
            d = if mask[i] == want { 0.0 } else { d + 1.0 };
            g[i] = d;
        }
        let mut d = INF;
        for y in (0..h).rev() {
            let i = y * w + x;
            d = if mask[i] == want { 0.0 } else { d + 1.0 };
            if d < g[i] {
                g[i] = d;
            }
        }
    }
    // Rows: lower envelope of parabolas (x − q)² + g(q)².
    let mut out = vec![0f32; w * h];
    let mut v = vec![0usize; w];
    let mut z = vec![0f32; w + 1];
    let mut f = vec![0f32; w];
    for y in 0..h {
        let row = &g[y * w..(y + 1) * w];
        for x in 0..w {
            let gx = row[x];
            f[x] = if gx >= INF { INF } else { gx * gx };
        }
        let mut k = 0usize;
        v[0] = 0;
        z[0] = f32::NEG_INFINITY;
        z[1] = f32::INFINITY;
        for q in 1..w {
            if f[q] >= INF {
                continue;
            }
            loop {
                let p = v[k];
                let s = if f[p] >= INF {
                    f32::NEG_INFINITY
                } else {
                    ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * (q - p) as f32)
                };
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0 and the first parabola is dominated everywhere.
                    v[0] = q;
                    z[0] = f32::NEG_INFINITY;
                    z[1] = f32::INFINITY;
                } else {
                    k += 1;
                    v[k] = q;
                    z[k] = s;
                    z[k + 1] = f32::INFINITY;
                }
                break;
            }
        }
        let mut k = 0usize;
        for x in 0..w {
            while z[k + 1] < x as f32 {
                k += 1;
            }
            let p = v[k];
            let d = x as f32 - p as f32;
            out[y * w + x] = if f[p] >= INF {
                f32::INFINITY
            } else {
                d * d + f[p]
            };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squared_distance_is_exact() {
        let mut rng = handclay_geometry::rng::Rng::new(3);
        for (w, h) in [(1, 1), (7, 1), (1, 9), (23, 17), (40, 31)] {
            for density in [0.01, 0.1, 0.5, 0.95] {
                let m: Vec<u8> = (0..w * h).map(|_| rng.chance(density) as u8).collect();
                for want in [0u8, 1] {
                    let d = squared_distance(&m, w, h, want);
                    for y in 0..h {
                        for x in 0..w {
                            let mut best = f32::INFINITY;
                            for yy in 0..h {
                                for xx in 0..w {
                                    if m[yy * w + xx] == want {
                                        let dx = x as f32 - xx as f32;
                                        let dy = y as f32 - yy as f32;
                                        best = best.min(dx * dx + dy * dy);
                                    }
                                }
                            }
                            let got = d[y * w + x];
                            assert!(
                                (got - best).abs() < 1e-3
                                    || (got.is_infinite() && best.is_infinite()),
                                "{w}x{h} at ({x},{y}): {got} vs {best}"
                            );
                        }
                    }
                }
            }
        }
    }
}
