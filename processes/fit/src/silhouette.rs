//! The silhouette term: silhouette pixels the model leaves unexplained pull the model.
//!
//! Unlike the voxel model, a silhouette has no phantom volume (§5.3): every pixel in it is some
//! part of the hand. So the model's projection must cover every silhouette pixel. The model's
//! projection is approximated by its bones' capsules (coverage.rs), projected; pixels are
//! sampled on a grid, and each one outside every projected capsule pulls the nearest capsule's
//! axis point towards its ray. Residuals are converted to mm at the capsule's depth so they
//! weigh like the voxel terms.

use crate::context::FitContext;
use crate::kinematics::rigid_point_row;
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::SkeletonPose;
use handclay_geometry::image::Mask;
use handclay_geometry::Point;
use nalgebra::{Matrix3x4, Vector2, Vector3};

/// Grid step (pixels) of the samples.
pub const SAMPLE_STEP: u32 = 5;

pub struct View {
    pub p: Matrix3x4<f64>,
    /// Focal length in pixels (mean of fx, fy), for pixel ↔ mm at a depth.
    pub focal: f64,
    pub samples: Vec<Vector2<f64>>,
}

pub struct Silhouettes {
    pub views: Vec<View>,
}

impl Silhouettes {
    /// Samples every `SAMPLE_STEP`-th pixel centre inside each silhouette.
    pub fn new(cameras: &[Camera], masks: &[Mask]) -> Self {
        let views = cameras
            .iter()
            .zip(masks)
            .map(|(cam, m)| {
                let s = cam.depth_sign();
                let focal = cam
                    .decompose()
                    .map(|d| 0.5 * (d.k[(0, 0)] + d.k[(1, 1)]))
                    .unwrap_or(500.0);
                let mut samples = Vec::new();
                let off = SAMPLE_STEP / 2;
                for y in (off..m.height).step_by(SAMPLE_STEP as usize) {
                    for x in (off..m.width).step_by(SAMPLE_STEP as usize) {
                        if m.get(x, y) {
                            samples.push(Vector2::new(x as f64 + 0.5, y as f64 + 0.5));
                        }
                    }
                }
                View {
                    p: cam.p * s,
                    focal,
                    samples,
                }
            })
            .collect();
        Silhouettes { views }
    }
}

struct Projected {
    a: Vector2<f64>,
    b: Vector2<f64>,
    radius_px: f64,
    depth: f64,
    link: usize,
    a3: Point,
    b3: Point,
}

fn project(p: &Matrix3x4<f64>, x: &Point) -> Option<(Vector2<f64>, f64)> {
    let h = p * x.push(1.0);
    (h.z > 1.0).then(|| (Vector2::new(h.x / h.z, h.y / h.z), h.z))
}

/// Adds the silhouette residuals (weight `w`) through `add(r, row)`; returns the number of
/// unexplained samples. `slack_px` pixels beyond a capsule are free (the capsules are slightly
/// larger than the skin, so this only absorbs rounding).
#[allow(clippy::too_many_arguments)]
pub fn accumulate(
    ctx: &FitContext,
    sk: &SkeletonPose,
    sil: &Silhouettes,
    w: f64,
    slack_px: f64,
    jacobian: bool,
    row: &mut [f64],
    mut add: impl FnMut(f64, &[f64]),
) -> usize {
    let kp = &sk.keypoints;
    let mut n = 0;
    let mut caps: Vec<Projected> = Vec::with_capacity(ctx.volume.capsules.len() + 1);
    for view in &sil.views {
        caps.clear();
        for c in &ctx.volume.capsules {
            let (Some((a, da)), Some((b, db))) =
                (project(&view.p, &kp[c.from]), project(&view.p, &kp[c.to]))
            else {
                continue;
            };
            let depth = 0.5 * (da + db);
            caps.push(Projected {
                a,
                b,
                radius_px: c.radius * view.focal / depth,
                depth,
                link: c.link,
                a3: kp[c.from],
                b3: kp[c.to],
            });
        }
        // The palm as a thick capsule along its middle.
        let (lo, hi) = ctx.volume.palm;
        let half_w = 0.5 * (hi.y - lo.y);
        let mid_y = 0.5 * (hi.y + lo.y);
        let pa = sk.wrist.apply(&Point::new(
            lo.x + half_w.min(0.5 * (hi.x - lo.x)),
            mid_y,
            0.0,
        ));
        let pb = sk.wrist.apply(&Point::new(
            hi.x - half_w.min(0.5 * (hi.x - lo.x)),
            mid_y,
            0.0,
        ));
        if let (Some((a, da)), Some((b, db))) = (project(&view.p, &pa), project(&view.p, &pb)) {
            let depth = 0.5 * (da + db);
            caps.push(Projected {
                a,
                b,
                radius_px: half_w * view.focal / depth,
                depth,
                link: 0,
                a3: pa,
                b3: pb,
            });
        }
        for s in &view.samples {
            let mut best = (f64::INFINITY, 0usize, 0.0);
            for (k, c) in caps.iter().enumerate() {
                let ab = c.b - c.a;
                let t = ((s - c.a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                let d = (s - (c.a + ab * t)).norm() - c.radius_px;
                if d < best.0 {
                    best = (d, k, t);
                }
            }
            let (d, k, t) = best;
            if d.is_nan() || d <= slack_px {
                continue;
            }
            n += 1;
            let c = &caps[k];
            let mm_per_px = c.depth / view.focal;
            if jacobian {
                row.iter_mut().for_each(|x| *x = 0.0);
                let c2 = c.a + (c.b - c.a) * t;
                let g2 = (s - c2).normalize();
                let c3 = c.a3 + (c.b3 - c.a3) * t;
                let h = view.p * c3.push(1.0);
                let (u, v) = (h.x / h.z, h.y / h.z);
                let r0 = view.p.fixed_view::<1, 3>(0, 0).transpose();
                let r1 = view.p.fixed_view::<1, 3>(1, 0).transpose();
                let r2 = view.p.fixed_view::<1, 3>(2, 0).transpose();
                let du: Vector3<f64> = (r0 - r2 * u) / h.z;
                let dv: Vector3<f64> = (r1 - r2 * v) / h.z;
                // The residual (mm) falls as the axis point's projection moves along g2.
                let g3 = -(du * g2.x + dv * g2.y) * (mm_per_px * w);
                rigid_point_row(&ctx.params, &ctx.movers, sk, c.link, &c3, &g3, row);
            }
            add(w * ((d - slack_px) * mm_per_px).min(crate::lm::CAP), row);
        }
    }
    n
}
