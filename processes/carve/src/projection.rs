//! Projection of octants into the views: the pixel rectangles of an octant's 8 children.
//!
//! The 27 lattice points shared by the 8 children are projected once (not 8 × 8 corners), four
//! views at a time in SIMD-friendly lanes, by adding multiples of the projection matrix's
//! columns (homogeneous image coordinates are affine in world coordinates).

// Lane- and pixel-indexed loops are written out on purpose: they vectorise.
#![allow(clippy::needless_range_loop)]

use handclay_geometry::camera::Camera;

/// Views per SIMD group: f64 × 4 fills an AVX2 register.
pub const LANES: usize = 4;

/// Projected corners at depth ≤ this (mm) are "behind" the camera.
const MIN_DEPTH: f64 = 1e-6;

/// Bounding boxes are widened by this many pixels before flooring, so a corner exactly on a
/// pixel boundary (350.0 in one rounding, 349.99999999999994 in another) never loses a pixel.
const EPS_PX: f64 = 1e-7;

/// Pixel coordinates are clamped to ±this; images are at most 16000 pixels wide and high.
pub const PX_CLAMP: f64 = 16100.0;

/// The pixels touched by an octant's projection in one view: columns i0..=i1, rows j0..=j1
/// (pixel (i, j) covers [i, i+1) × [j, j+1)), possibly beyond the image. `i0` is
/// [`Rect::BEHIND_ALL`] when the whole octant is behind the camera, [`Rect::BEHIND_PART`] when
/// some corners are (that view cannot decide it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(C)]
pub struct Rect {
    pub i0: i16,
    pub j0: i16,
    pub i1: i16,
    pub j1: i16,
}

impl Rect {
    pub const BEHIND_ALL: i16 = i16::MIN;
    pub const BEHIND_PART: i16 = i16::MIN + 1;
}

/// floor(x) clamped to ±PX_CLAMP, without a libm call (truncation of a positive number);
/// branch-free so that it vectorises.
#[inline(always)]
fn pxi(x: f64) -> i32 {
    let c = if x > PX_CLAMP { PX_CLAMP } else { x };
    let c = if c < -PX_CLAMP { -PX_CLAMP } else { c };
    (c + 32768.0) as i32 - 32768
}

/// Lattice points (bits, p = a + 3b + 9c) that are the corners of child k.
const CHILD_CORNERS: [u32; 8] = {
    let mut m = [0u32; 8];
    let mut k = 0;
    while k < 8 {
        let (dx, dy, dz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
        let mut c = 0;
        while c < 8 {
            let p = (dx + (c & 1)) + 3 * (dy + ((c >> 1) & 1)) + 9 * (dz + (c >> 2));
            m[k] |= 1 << p;
            c += 1;
        }
        k += 1;
    }
    m
};

/// Projection data of a rig for a fixed root cube.
#[derive(Clone, Debug)]
pub struct Projector {
    pub n_views: usize,
    /// groups[g][c][row][lane]: column c (x, y, z, constant) of view 4g+lane's depth-signed P.
    groups: Vec<[[[f64; LANES]; 3]; 4]>,
    pub origin: [f64; 3],
    pub side: f64,
    avx: bool,
}

impl Projector {
    pub fn new(cameras: &[Camera], origin: [f64; 3], side: f64) -> Self {
        let n = cameras.len();
        let mut groups = vec![[[[0.0; LANES]; 3]; 4]; n.div_ceil(LANES)];
        for g in groups.iter_mut() {
            // Padding lanes: a harmless camera (depth 1 everywhere); their results are dropped.
            for l in 0..LANES {
                g[3][2][l] = 1.0;
            }
        }
        for (v, cam) in cameras.iter().enumerate() {
            let s = cam.depth_sign();
            let (g, l) = (v / LANES, v % LANES);
            for c in 0..4 {
                for row in 0..3 {
                    groups[g][c][row][l] = cam.p[(row, c)] * s;
                }
            }
        }
        Projector {
            n_views: n,
            groups,
            origin,
            side,
            #[cfg(target_arch = "x86_64")]
            avx: std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            avx: false,
        }
    }

    /// Side of an octant at `level`, in mm.
    #[inline]
    pub fn step(&self, level: u32) -> f64 {
        self.side / (1u64 << level) as f64
    }

    /// The rectangles of the 8 children of octant (`level`; ix, iy, iz) in every view:
    /// `out[child * n_views + view]`, child = dx + 2 dy + 4 dz.
    #[inline]
    pub fn children(&self, level: u32, ix: u32, iy: u32, iz: u32, out: &mut [Rect]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: the CPU supports AVX2 (checked at construction).
            unsafe { self.children_avx(level, ix, iy, iz, out) };
            return;
        }
        children_impl(self, level, ix, iy, iz, out)
    }

    /// The portable body, whatever the CPU (for tests comparing it with the AVX2 path).
    pub fn children_portable(&self, level: u32, ix: u32, iy: u32, iz: u32, out: &mut [Rect]) {
        children_impl(self, level, ix, iy, iz, out)
    }

    /// AVX2 version of [`children_impl`]: the same operations in the same order (no FMA), so
    /// bitwise the same results.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn children_avx(&self, level: u32, ix: u32, iy: u32, iz: u32, out: &mut [Rect]) {
        use std::arch::x86_64::*;
        use std::mem::MaybeUninit;
        let n = self.n_views;
        assert!(out.len() >= 8 * n);
        let step = self.step(level);
        let hs = _mm256_set1_pd(step * 0.5);
        let base = [
            _mm256_set1_pd(self.origin[0] + ix as f64 * step),
            _mm256_set1_pd(self.origin[1] + iy as f64 * step),
            _mm256_set1_pd(self.origin[2] + iz as f64 * step),
        ];
        let min_depth = _mm256_set1_pd(MIN_DEPTH);
        let one = _mm256_set1_pd(1.0);
        let (lo_c, hi_c) = (_mm256_set1_pd(-PX_CLAMP), _mm256_set1_pd(PX_CLAMP));
        let (eps, off) = (_mm256_set1_pd(EPS_PX), _mm256_set1_pd(32768.0));
        let off_i = _mm_set1_epi32(32768);
        let ld = |a: &[f64; LANES]| _mm256_loadu_pd(a.as_ptr());
        for (g, col) in self.groups.iter().enumerate() {
            let mut h0 = [_mm256_setzero_pd(); 3];
            let mut d = [[_mm256_setzero_pd(); 3]; 3];
            for row in 0..3 {
                h0[row] = _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_add_pd(
                            _mm256_mul_pd(ld(&col[0][row]), base[0]),
                            _mm256_mul_pd(ld(&col[1][row]), base[1]),
                        ),
                        _mm256_mul_pd(ld(&col[2][row]), base[2]),
                    ),
                    ld(&col[3][row]),
                );
                for c in 0..3 {
                    d[c][row] = _mm256_mul_pd(ld(&col[c][row]), hs);
                }
            }
            let mut bad = 0u128; // 4 bits (lanes) per lattice point
                                 // x-pairs of each lattice row: [min u, max u, min v, max v], index (c*3+b)*2+a.
            let mut ux: [MaybeUninit<[__m256d; 4]>; 18] = [MaybeUninit::uninit(); 18];
            for c in 0..3 {
                for b in 0..3 {
                    let mut pu = [_mm256_setzero_pd(); 3];
                    let mut pv = [_mm256_setzero_pd(); 3];
                    for a in 0..3 {
                        let p = a + 3 * b + 9 * c;
                        let (fa, fb, fc) = (
                            _mm256_set1_pd(a as f64),
                            _mm256_set1_pd(b as f64),
                            _mm256_set1_pd(c as f64),
                        );
                        let comp = |row: usize| {
                            _mm256_add_pd(
                                _mm256_add_pd(
                                    _mm256_add_pd(h0[row], _mm256_mul_pd(fa, d[0][row])),
                                    _mm256_mul_pd(fb, d[1][row]),
                                ),
                                _mm256_mul_pd(fc, d[2][row]),
                            )
                        };
                        let (hx, hy, hz) = (comp(0), comp(1), comp(2));
                        let behind = _mm256_cmp_pd(hz, min_depth, _CMP_LE_OQ);
                        let hz = _mm256_blendv_pd(hz, min_depth, behind);
                        let inv = _mm256_div_pd(one, hz);
                        pu[a] = _mm256_mul_pd(hx, inv);
                        pv[a] = _mm256_mul_pd(hy, inv);
                        bad |= (_mm256_movemask_pd(behind) as u128) << (4 * p);
                    }
                    for a in 0..2 {
                        // Same comparisons as vmin/vmax: b < a ? b : a.
                        ux[(c * 3 + b) * 2 + a].write([
                            _mm256_min_pd(pu[a + 1], pu[a]),
                            _mm256_max_pd(pu[a + 1], pu[a]),
                            _mm256_min_pd(pv[a + 1], pv[a]),
                            _mm256_max_pd(pv[a + 1], pv[a]),
                        ]);
                    }
                }
            }
            let ux: [[__m256d; 4]; 18] = std::mem::transmute(ux);
            let mut uy = [[_mm256_setzero_pd(); 4]; 12];
            for c in 0..3 {
                for b in 0..2 {
                    for a in 0..2 {
                        let (p, q) = ((c * 3 + b) * 2 + a, (c * 3 + b + 1) * 2 + a);
                        uy[(c * 2 + b) * 2 + a] = [
                            _mm256_min_pd(ux[q][0], ux[p][0]),
                            _mm256_max_pd(ux[q][1], ux[p][1]),
                            _mm256_min_pd(ux[q][2], ux[p][2]),
                            _mm256_max_pd(ux[q][3], ux[p][3]),
                        ];
                    }
                }
            }
            let to_px = |x: __m256d| {
                let c = _mm256_max_pd(_mm256_min_pd(x, hi_c), lo_c);
                _mm_sub_epi32(_mm256_cvttpd_epi32(_mm256_add_pd(c, off)), off_i)
            };
            for k in 0..8 {
                let (dx, dy, dz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
                let p = (dz * 2 + dy) * 2 + dx;
                let q = ((dz + 1) * 2 + dy) * 2 + dx;
                let i0 = to_px(_mm256_sub_pd(_mm256_min_pd(uy[q][0], uy[p][0]), eps));
                let i1 = to_px(_mm256_add_pd(_mm256_max_pd(uy[q][1], uy[p][1]), eps));
                let j0 = to_px(_mm256_sub_pd(_mm256_min_pd(uy[q][2], uy[p][2]), eps));
                let j1 = to_px(_mm256_add_pd(_mm256_max_pd(uy[q][3], uy[p][3]), eps));
                let a = _mm_packs_epi32(i0, i1);
                let b = _mm_packs_epi32(j0, j1);
                let lo = _mm_unpacklo_epi16(a, b); // (i0, j0) per lane
                let hi = _mm_unpackhi_epi16(a, b); // (i1, j1) per lane
                let mut rects = [Rect::default(); LANES];
                let r = rects.as_mut_ptr() as *mut __m128i;
                _mm_storeu_si128(r, _mm_unpacklo_epi32(lo, hi));
                _mm_storeu_si128(r.add(1), _mm_unpackhi_epi32(lo, hi));
                let corners = CHILD_CORNERS[k];
                for (l, rect) in rects.iter_mut().enumerate() {
                    let view = g * LANES + l;
                    if view >= n {
                        break;
                    }
                    let mut bl = 0u32;
                    if bad != 0 {
                        let mut m = corners;
                        while m != 0 {
                            let p = m.trailing_zeros();
                            m &= m - 1;
                            bl |= (((bad >> (4 * p + l as u32)) & 1) as u32) << p;
                        }
                    }
                    out[k * n + view] = if bl == 0 {
                        *rect
                    } else if bl == corners {
                        Rect {
                            i0: Rect::BEHIND_ALL,
                            ..Rect::default()
                        }
                    } else {
                        Rect {
                            i0: Rect::BEHIND_PART,
                            ..Rect::default()
                        }
                    };
                }
            }
        }
    }
}

#[inline(always)]
fn vmin(a: [f64; LANES], b: [f64; LANES]) -> [f64; LANES] {
    let mut r = a;
    for l in 0..LANES {
        r[l] = if b[l] < a[l] { b[l] } else { a[l] };
    }
    r
}

#[inline(always)]
fn vmax(a: [f64; LANES], b: [f64; LANES]) -> [f64; LANES] {
    let mut r = a;
    for l in 0..LANES {
        r[l] = if b[l] > a[l] { b[l] } else { a[l] };
    }
    r
}

/// Lane-wise body of [`Projector::children`], compiled for plain x86-64 and for AVX2 (no FMA,
/// so both give bitwise the same results).
#[inline(always)]
fn children_impl(pr: &Projector, level: u32, ix: u32, iy: u32, iz: u32, out: &mut [Rect]) {
    let n = pr.n_views;
    debug_assert!(out.len() >= 8 * n);
    let step = pr.step(level);
    let hs = step * 0.5;
    let base = [
        pr.origin[0] + ix as f64 * step,
        pr.origin[1] + iy as f64 * step,
        pr.origin[2] + iz as f64 * step,
    ];
    for (g, col) in pr.groups.iter().enumerate() {
        let mut h0 = [[0.0; LANES]; 3];
        let mut d = [[[0.0; LANES]; 3]; 3];
        for row in 0..3 {
            for l in 0..LANES {
                h0[row][l] = col[0][row][l] * base[0]
                    + col[1][row][l] * base[1]
                    + col[2][row][l] * base[2]
                    + col[3][row][l];
                for c in 0..3 {
                    d[c][row][l] = col[c][row][l] * hs;
                }
            }
        }
        // The 3×3×3 lattice: u, v and "behind" per point and lane.
        let mut u = [[0.0f64; LANES]; 27];
        let mut v = [[0.0f64; LANES]; 27];
        // Bit p set when lattice point p is behind the camera.
        let mut bad = [0u32; LANES];
        for c in 0..3 {
            for b in 0..3 {
                for a in 0..3 {
                    let p = a + 3 * b + 9 * c;
                    let (fa, fb, fc) = (a as f64, b as f64, c as f64);
                    for l in 0..LANES {
                        let hx = h0[0][l] + fa * d[0][0][l] + fb * d[1][0][l] + fc * d[2][0][l];
                        let hy = h0[1][l] + fa * d[0][1][l] + fb * d[1][1][l] + fc * d[2][1][l];
                        let hz = h0[2][l] + fa * d[0][2][l] + fb * d[1][2][l] + fc * d[2][2][l];
                        let behind = hz <= MIN_DEPTH;
                        let inv = 1.0 / if behind { MIN_DEPTH } else { hz };
                        u[p][l] = hx * inv;
                        v[p][l] = hy * inv;
                        bad[l] |= (behind as u32) << p;
                    }
                }
            }
        }
        // Min/max over each child's 2×2×2 corners, reduced along x, then y, then z.
        let mut ux = [[[0.0f64; LANES]; 4]; 18];
        for bc in 0..9 {
            for a in 0..2 {
                let (p, q) = (3 * bc + a, 3 * bc + a + 1);
                let k = bc * 2 + a;
                ux[k][0] = vmin(u[p], u[q]);
                ux[k][1] = vmax(u[p], u[q]);
                ux[k][2] = vmin(v[p], v[q]);
                ux[k][3] = vmax(v[p], v[q]);
            }
        }
        // index: ux[(c * 3 + b) * 2 + a]
        let mut uy = [[[0.0f64; LANES]; 4]; 12];
        for c in 0..3 {
            for b in 0..2 {
                for a in 0..2 {
                    let p = (c * 3 + b) * 2 + a;
                    let q = (c * 3 + b + 1) * 2 + a;
                    let k = (c * 2 + b) * 2 + a;
                    uy[k][0] = vmin(ux[p][0], ux[q][0]);
                    uy[k][1] = vmax(ux[p][1], ux[q][1]);
                    uy[k][2] = vmin(ux[p][2], ux[q][2]);
                    uy[k][3] = vmax(ux[p][3], ux[q][3]);
                }
            }
        }
        for k in 0..8 {
            let (dx, dy, dz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
            let p = (dz * 2 + dy) * 2 + dx;
            let q = ((dz + 1) * 2 + dy) * 2 + dx;
            let umin = vmin(uy[p][0], uy[q][0]);
            let umax = vmax(uy[p][1], uy[q][1]);
            let vmin_ = vmin(uy[p][2], uy[q][2]);
            let vmax_ = vmax(uy[p][3], uy[q][3]);
            let corners = CHILD_CORNERS[k];
            let (mut ri0, mut rj0, mut ri1, mut rj1) =
                ([0i32; LANES], [0i32; LANES], [0i32; LANES], [0i32; LANES]);
            for l in 0..LANES {
                ri0[l] = pxi(umin[l] - EPS_PX);
                rj0[l] = pxi(vmin_[l] - EPS_PX);
                ri1[l] = pxi(umax[l] + EPS_PX);
                rj1[l] = pxi(vmax_[l] + EPS_PX);
            }
            for l in 0..LANES {
                let view = g * LANES + l;
                if view >= n {
                    break;
                }
                let b = bad[l] & corners;
                out[k * n + view] = if b == 0 {
                    Rect {
                        i0: ri0[l] as i16,
                        j0: rj0[l] as i16,
                        i1: ri1[l] as i16,
                        j1: rj1[l] as i16,
                    }
                } else if b == corners {
                    Rect {
                        i0: Rect::BEHIND_ALL,
                        ..Rect::default()
                    }
                } else {
                    Rect {
                        i0: Rect::BEHIND_PART,
                        ..Rect::default()
                    }
                };
            }
        }
    }
}
