//! Pinhole cameras as 3×4 projection matrices, look-at construction, K[R|t] decomposition and
//! the thesis's DLT calibration (p34 = 1, least squares).
//!
//! Pixel convention: u to the right, v down; pixel (i, j) covers [i, i+1) × [j, j+1), so its
//! centre is at (i + 0.5, j + 0.5). Camera frame: x right, y down, z forward (depth > 0).

use crate::mesh::Point;
use handclay_config::rig::{CameraEntry, Intrinsics, LookAt, RigFile};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Vector3};

#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub p: Matrix3x4<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    #[error("look-at: eye and target coincide")]
    EyeAtTarget,
    #[error("look-at: the up vector is parallel to the viewing direction")]
    UpParallel,
    #[error("the projection matrix is singular (its left 3×3 block has rank < 3)")]
    Singular,
    #[error("calibration needs at least 6 correspondences, got {0}")]
    TooFewPoints(usize),
    #[error("correspondence {0} is not finite (NaN or infinite)")]
    NotFinite(usize),
    #[error("the 3-D points are coplanar or collinear (spread ratio {0:.2e}); DLT needs non-coplanar points")]
    Coplanar(f64),
    #[error("the DLT system is rank-deficient (condition {0:.2e}); the correspondences do not determine P")]
    IllConditioned(f64),
    #[error("the world origin lies on the camera's principal plane, so p34 = 1 cannot hold; move the origin of the calibration points")]
    OriginOnPrincipalPlane,
    #[error("the camera matrix is not finite: its intrinsics, pose or projection overflow (values too large)")]
    NotFiniteMatrix,
}

/// K, R, t with P ∝ K [R | t], K upper triangular with positive diagonal, det R = +1.
#[derive(Clone, Debug)]
pub struct Decomposition {
    pub k: Matrix3<f64>,
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
    /// Camera centre in world coordinates.
    pub centre: Vector3<f64>,
}

impl Camera {
    pub fn from_intrinsics_look_at(
        name: &str,
        width: u32,
        height: u32,
        k: &Intrinsics,
        l: &LookAt,
    ) -> Result<Self, CameraError> {
        let eye = Vector3::from(l.eye);
        let fwd = Vector3::from(l.target) - eye;
        if fwd.norm() < 1e-9 {
            return Err(CameraError::EyeAtTarget);
        }
        let z = fwd.normalize();
        let up = Vector3::from(l.up);
        // Image y points down (along −up), so x = y × z = (−up) × z.
        let x = (-up).cross(&z);
        if x.norm() < 1e-9 * up.norm().max(1e-300) || up.norm() < 1e-12 {
            return Err(CameraError::UpParallel);
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let t = -r * eye;
        let kk = Matrix3::new(k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0);
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        let p = kk * rt;
        // Finite but huge inputs (cx = 1e308, an eye at 1e308) overflow to inf or NaN, and such
        // a camera projects every point to NaN (found by fuzzing rig files).
        if !p.iter().all(|v| v.is_finite()) {
            return Err(CameraError::NotFiniteMatrix);
        }
        Ok(Camera {
            name: name.to_string(),
            width,
            height,
            p,
        })
    }

    pub fn from_entry(c: &CameraEntry) -> Result<Self, CameraError> {
        match (&c.projection, &c.intrinsics, &c.look_at) {
            (Some(p), _, _) => {
                let m = Matrix3x4::from_fn(|i, j| p[i][j]);
                if !m.iter().all(|v| v.is_finite()) {
                    return Err(CameraError::NotFiniteMatrix);
                }
                let cam = Camera {
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                    p: m,
                };
                // Negated so that an all-zero (0 < 0) or overflowing (inf < inf) P is singular too.
                let det = m.fixed_view::<3, 3>(0, 0).determinant().abs();
                if !(det >= 1e-12 * m.norm().powi(3) && det > 0.0 && det.is_finite()) {
                    return Err(CameraError::Singular);
                }
                Ok(cam)
            }
            (None, Some(k), Some(l)) => {
                Self::from_intrinsics_look_at(&c.name, c.width, c.height, k, l)
            }
            _ => Err(CameraError::Singular),
        }
    }

    pub fn to_entry(&self) -> CameraEntry {
        let p = self.p;
        CameraEntry {
            name: self.name.clone(),
            width: self.width,
            height: self.height,
            intrinsics: None,
            look_at: None,
            projection: Some([0, 1, 2].map(|i| [0, 1, 2, 3].map(|j| p[(i, j)]))),
        }
    }

    /// Projects a world point: Some((u, v, depth in mm)) in front of the camera, None behind it.
    #[inline]
    pub fn project(&self, x: &Point) -> Option<(f64, f64, f64)> {
        let h = self.depth_p() * x.push(1.0);
        if h.z <= 1e-9 {
            return None;
        }
        Some((h.x / h.z, h.y / h.z, h.z))
    }

    /// P rescaled so that the third coordinate of P·(X, 1) is the depth in mm along the optical
    /// axis (positive in front): P divided by ±‖p₃‖, the norm of its third row's 3×3 part.
    /// A P from DLT (p34 = 1) or any other scale or sign then projects and clips the same.
    #[inline]
    pub fn depth_p(&self) -> Matrix3x4<f64> {
        let n = self.p.fixed_view::<1, 3>(2, 0).norm();
        let s = if n > 0.0 && n.is_finite() {
            self.depth_sign() / n
        } else {
            self.depth_sign()
        };
        self.p * s
    }

    /// P is defined up to scale, possibly negative; this sign makes the third row give depth.
    #[inline]
    pub fn depth_sign(&self) -> f64 {
        if self.p.fixed_view::<3, 3>(0, 0).determinant() >= 0.0 {
            1.0
        } else {
            -1.0
        }
    }

    pub fn decompose(&self) -> Result<Decomposition, CameraError> {
        decompose(&self.p)
    }

    pub fn centre(&self) -> Result<Vector3<f64>, CameraError> {
        Ok(self.decompose()?.centre)
    }
}

impl Camera {
    /// The same camera as a slightly wrong calibration would give it: its pose turned and moved
    /// and its principal point shifted at random, scaled so that `points` reproject `rms_px`
    /// pixels (RMS) from where this camera puts them.
    pub fn perturbed(&self, rms_px: f64, points: &[Point], rng: &mut crate::rng::Rng) -> Camera {
        let Ok(d) = self.decompose() else {
            return self.clone();
        };
        let unit = |rng: &mut crate::rng::Rng| {
            Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()).normalize()
        };
        let (axis, shift, pp) = (unit(rng), unit(rng), (rng.gauss(), rng.gauss()));
        let make = |s: f64| {
            let r = nalgebra::Rotation3::new(axis * (s * 1e-3)).into_inner() * d.r;
            let t = d.t + shift * (s * 0.3);
            let mut k = d.k;
            k[(0, 2)] += pp.0 * s * 0.5;
            k[(1, 2)] += pp.1 * s * 0.5;
            let mut rt = Matrix3x4::zeros();
            rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            rt.set_column(3, &t);
            Camera {
                p: k * rt,
                ..self.clone()
            }
        };
        let rms = |c: &Camera| {
            let mut sq = 0.0;
            let mut n = 0;
            for x in points {
                if let (Some(a), Some(b)) = (self.project(x), c.project(x)) {
                    sq += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
                    n += 1;
                }
            }
            (sq / n.max(1) as f64).sqrt()
        };
        if rms_px <= 0.0 || points.is_empty() {
            return self.clone();
        }
        // The displacement is nearly linear in s: one secant step, then one correction.
        let mut s = rms_px / rms(&make(1.0)).max(1e-12);
        s *= rms_px / rms(&make(s)).max(1e-12);
        make(s)
    }
}

/// RQ decomposition of the left 3×3 block of P.
pub fn decompose(p: &Matrix3x4<f64>) -> Result<Decomposition, CameraError> {
    let mut m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let mut p4: Vector3<f64> = p.column(3).into_owned();
    let det = m.determinant();
    if !det.is_finite() || det.abs() < 1e-12 * m.norm().powi(3).max(1e-300) {
        return Err(CameraError::Singular);
    }
    if det < 0.0 {
        m = -m;
        p4 = -p4;
    }
    // RQ via QR of the row-reversed transpose.
    let rev = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (rev * m).transpose().qr();
    let mut k = rev * qr.r().transpose() * rev;
    let mut r = rev * qr.q().transpose();
    // Make K's diagonal positive.
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            for row in 0..3 {
                k[(row, i)] = -k[(row, i)];
            }
            for col in 0..3 {
                r[(i, col)] = -r[(i, col)];
            }
        }
    }
    let scale = k[(2, 2)];
    let t = k.try_inverse().ok_or(CameraError::Singular)? * p4;
    let k = k / scale;
    let centre = -r.transpose() * t;
    Ok(Decomposition { k, r, t, centre })
}

/// One 3-D ↔ 2-D correspondence for calibration.
#[derive(Clone, Copy, Debug)]
pub struct Correspondence {
    pub world: Vector3<f64>,
    pub pixel: (f64, f64),
}

/// The checks every DLT makes first: enough points, all finite, not coplanar.
fn check_dlt_points(points: &[Correspondence]) -> Result<(), CameraError> {
    let n = points.len();
    if n < 6 {
        return Err(CameraError::TooFewPoints(n));
    }
    for (i, c) in points.iter().enumerate() {
        if !(c.world.iter().all(|v| v.is_finite())
            && c.pixel.0.is_finite()
            && c.pixel.1.is_finite())
        {
            return Err(CameraError::NotFinite(i));
        }
    }
    // Coplanarity: the spread of the points along their thinnest direction.
    let mean = points.iter().map(|c| c.world).sum::<Vector3<f64>>() / n as f64;
    let cov = points
        .iter()
        .map(|c| (c.world - mean) * (c.world - mean).transpose())
        .sum::<Matrix3<f64>>();
    let ev = cov.symmetric_eigenvalues();
    let (lo, hi) = (ev.min(), ev.max());
    let spread = if hi > 0.0 {
        (lo.max(0.0) / hi).sqrt()
    } else {
        0.0
    };
    if spread < 1e-4 {
        return Err(CameraError::Coplanar(spread));
    }
    Ok(())
}

/// DLT calibration as in the thesis (§3.5.2): p34 = 1, the 11 other entries by least squares
/// (solved with an SVD, not the normal equations the thesis writes, for stability).
pub fn calibrate_dlt(points: &[Correspondence]) -> Result<(Matrix3x4<f64>, f64), CameraError> {
    check_dlt_points(points)?;
    let n = points.len();
    // Scale rows and columns so the SVD sees numbers of order one.
    let sw = points
        .iter()
        .map(|c| c.world.norm())
        .fold(0.0, f64::max)
        .max(1e-12);
    let si = points
        .iter()
        .map(|c| c.pixel.0.abs().max(c.pixel.1.abs()))
        .fold(0.0, f64::max)
        .max(1e-12);
    let mut a = DMatrix::<f64>::zeros(2 * n, 11);
    let mut b = DVector::<f64>::zeros(2 * n);
    for (i, c) in points.iter().enumerate() {
        let x = c.world / sw;
        let (u, v) = (c.pixel.0 / si, c.pixel.1 / si);
        let r0 = 2 * i;
        let r1 = r0 + 1;
        for k in 0..3 {
            a[(r0, k)] = x[k];
            a[(r0, 8 + k)] = -x[k] * u;
            a[(r1, 4 + k)] = x[k];
            a[(r1, 8 + k)] = -x[k] * v;
        }
        a[(r0, 3)] = 1.0;
        a[(r1, 7)] = 1.0;
        b[r0] = u;
        b[r1] = v;
    }
    let svd = a.clone().svd(true, true);
    let sv = &svd.singular_values;
    let cond = sv.max() / sv.min().max(1e-300);
    if !cond.is_finite() || cond > 1e10 {
        return Err(CameraError::IllConditioned(cond));
    }
    let c = svd
        .solve(&b, 1e-14)
        .map_err(|_| CameraError::IllConditioned(cond))?;
    // Undo the scaling: u = (row0·X/sw + c3)/(row2·X/sw + 1) · si.
    let mut p = Matrix3x4::zeros();
    for k in 0..3 {
        p[(0, k)] = c[k] * si / sw;
        p[(1, k)] = c[4 + k] * si / sw;
        p[(2, k)] = c[8 + k] / sw;
    }
    p[(0, 3)] = c[3] * si;
    p[(1, 3)] = c[7] * si;
    p[(2, 3)] = 1.0;
    if !p.iter().all(|v| v.is_finite()) {
        return Err(CameraError::IllConditioned(cond));
    }
    if p.fixed_view::<3, 3>(0, 0).determinant().abs() < 1e-12 * p.norm().powi(3) {
        return Err(CameraError::Singular);
    }
    let cam = Camera {
        name: String::new(),
        width: 1,
        height: 1,
        p,
    };
    let mut sq = 0.0;
    for c in points {
        let h = p * c.world.push(1.0);
        if h.z.abs() < 1e-12 {
            return Err(CameraError::OriginOnPrincipalPlane);
        }
        let (u, v) = (h.x / h.z, h.y / h.z);
        sq += (u - c.pixel.0).powi(2) + (v - c.pixel.1).powi(2);
    }
    let _ = cam;
    Ok((p, (sq / n as f64).sqrt()))
}

/// DLT with Hartley's normalisation (world points and pixels moved to their centroids and
/// scaled to mean distances √3 and √2), solved homogeneously (‖P‖ = 1, smallest singular
/// vector) so no entry is pinned — unlike p34 = 1, which fails when the world origin lies near
/// the camera's principal plane. Followed by [`refine_projection`] (Levenberg–Marquardt on the
/// reprojection error), since the algebraic error DLT minimises weights points unevenly.
/// Returns P scaled so that its third row gives depth in mm (‖p₃‖ = 1, det > 0) and the RMS
/// reprojection error in pixels.
pub fn calibrate_dlt_normalised(
    points: &[Correspondence],
) -> Result<(Matrix3x4<f64>, f64), CameraError> {
    check_dlt_points(points)?;
    let n = points.len() as f64;
    let mw = points.iter().map(|c| c.world).sum::<Vector3<f64>>() / n;
    let dw = points.iter().map(|c| (c.world - mw).norm()).sum::<f64>() / n;
    let mi = points.iter().fold((0.0, 0.0), |a, c| {
        (a.0 + c.pixel.0 / n, a.1 + c.pixel.1 / n)
    });
    let di = points
        .iter()
        .map(|c| ((c.pixel.0 - mi.0).powi(2) + (c.pixel.1 - mi.1).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if !(dw > 0.0 && di > 0.0) {
        return Err(CameraError::IllConditioned(f64::INFINITY));
    }
    let (sw, si) = (3f64.sqrt() / dw, 2f64.sqrt() / di);
    let mut a = DMatrix::<f64>::zeros(2 * points.len(), 12);
    for (i, c) in points.iter().enumerate() {
        let x = ((c.world - mw) * sw).push(1.0);
        let (u, v) = ((c.pixel.0 - mi.0) * si, (c.pixel.1 - mi.1) * si);
        for k in 0..4 {
            a[(2 * i, k)] = x[k];
            a[(2 * i, 8 + k)] = -u * x[k];
            a[(2 * i + 1, 4 + k)] = x[k];
            a[(2 * i + 1, 8 + k)] = -v * x[k];
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t.ok_or(CameraError::IllConditioned(f64::INFINITY))?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&x, &y| sv[x].total_cmp(&sv[y]));
    // A second near-zero singular value: a family of solutions, P is not determined.
    let cond = sv[order[order.len() - 1]] / sv[order[1]].max(1e-300);
    if !cond.is_finite() || cond > 1e10 {
        return Err(CameraError::IllConditioned(cond));
    }
    let h = v_t.row(order[0]);
    let pn = Matrix3x4::from_fn(|r, c| h[r * 4 + c]);
    // Undo the normalisation: P = T_image⁻¹ · P̃ · T_world.
    let t_img_inv = Matrix3::new(1.0 / si, 0.0, mi.0, 0.0, 1.0 / si, mi.1, 0.0, 0.0, 1.0);
    let mut t_world = nalgebra::Matrix4::<f64>::identity() * sw;
    t_world[(3, 3)] = 1.0;
    t_world.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-mw * sw));
    let p = depth_scaled(&(t_img_inv * pn * t_world))?;
    let (p, rms) = refine_projection(&p, points, 50);
    Ok((depth_scaled(&p)?, rms))
}

/// P scaled so that its third row's 3×3 part has unit norm and its left 3×3 block a positive
/// determinant: then (P·(X, 1))₃ is the depth of X in mm.
fn depth_scaled(p: &Matrix3x4<f64>) -> Result<Matrix3x4<f64>, CameraError> {
    let m = p.fixed_view::<3, 3>(0, 0);
    let det = m.determinant();
    let n3 = m.row(2).norm();
    if !(det.is_finite() && n3 > 0.0) || det.abs() < 1e-12 * m.norm().powi(3) {
        return Err(CameraError::Singular);
    }
    Ok(p * (det.signum() / n3))
}

/// Reprojection error of each correspondence in pixels (infinite behind the camera's plane).
pub fn reprojection_errors(p: &Matrix3x4<f64>, points: &[Correspondence]) -> Vec<f64> {
    points
        .iter()
        .map(|c| {
            let h = p * c.world.push(1.0);
            if h.z.abs() < 1e-12 {
                return f64::INFINITY;
            }
            ((h.x / h.z - c.pixel.0).powi(2) + (h.y / h.z - c.pixel.1).powi(2)).sqrt()
        })
        .collect()
}

fn rms_of(errors: &[f64]) -> f64 {
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt()
}

/// Levenberg–Marquardt on the sum of squared reprojection errors over the 12 entries of P
/// (the scale freedom is harmless: Marquardt's damping keeps the step off it). At most
/// `iterations` steps; returns the refined P and its RMS error in pixels, never worse than the
/// start.
pub fn refine_projection(
    p: &Matrix3x4<f64>,
    points: &[Correspondence],
    iterations: usize,
) -> (Matrix3x4<f64>, f64) {
    let cost = |p: &Matrix3x4<f64>| {
        let e = reprojection_errors(p, points);
        e.iter().map(|e| e * e).sum::<f64>()
    };
    let mut p = *p / p.norm();
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        if !c.is_finite() {
            break;
        }
        let mut jtj = nalgebra::SMatrix::<f64, 12, 12>::zeros();
        let mut jtr = nalgebra::SVector::<f64, 12>::zeros();
        for pt in points {
            let x = pt.world.push(1.0);
            let h = p * x;
            let (u, v) = (h.x / h.z, h.y / h.z);
            let (ru, rv) = (pt.pixel.0 - u, pt.pixel.1 - v);
            let mut ju = nalgebra::SVector::<f64, 12>::zeros();
            let mut jv = nalgebra::SVector::<f64, 12>::zeros();
            for k in 0..4 {
                ju[k] = x[k] / h.z;
                ju[8 + k] = -u * x[k] / h.z;
                jv[4 + k] = x[k] / h.z;
                jv[8 + k] = -v * x[k] / h.z;
            }
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * ru + jv * rv;
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for k in 0..12 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let q = p + Matrix3x4::from_fn(|r, col| step[r * 4 + col]);
            let q = q / q.norm();
            let cq = cost(&q);
            if cq < c {
                let done = c - cq <= 1e-12 * c;
                p = q;
                c = cq;
                lambda = (lambda * 0.3).max(1e-12);
                improved = !done;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (p, rms_of(&reprojection_errors(&p, points)))
}

/// All cameras of a rig file.
pub fn rig_cameras(rig: &RigFile) -> Result<Vec<Camera>, (usize, CameraError)> {
    rig.camera
        .iter()
        .enumerate()
        .map(|(i, c)| Camera::from_entry(c).map_err(|e| (i, e)))
        .collect()
}
