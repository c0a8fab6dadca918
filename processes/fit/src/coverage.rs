//! The coverage term: voxels the model leaves unexplained pull the model towards them.
//!
//! Distances from surface points outside the voxels (the thesis's only cue) cannot see a finger
//! that hides inside its neighbour's voxels while its own voxels stay empty: the fit is then
//! "inside" everywhere and wrong. So samples of the inner model must also lie inside the hand.
//! The hand's volume is approximated by a capsule per finger bone and a box for the palm, each
//! slightly larger than the skin it stands for: the inner model lies inside the true hand, so
//! at the true pose no sample is left over and the term adds no bias; it acts only when a part
//! of the model is clearly elsewhere. A sample outside all of them pulls the nearest one.

use crate::context::FitContext;
use crate::kinematics::rigid_point_row;
use handclay_geometry::hand::{HandModel, SkeletonPose};
use handclay_geometry::Point;
use nalgebra::Vector3;

/// A bone: link, keypoints at its ends, radius (mm).
#[derive(Clone, Copy, Debug)]
pub struct Capsule {
    pub link: usize,
    pub from: usize,
    pub to: usize,
    pub radius: f64,
}

#[derive(Clone, Debug)]
pub struct Volume {
    pub capsules: Vec<Capsule>,
    /// Palm box in the wrist frame: min and max corners.
    pub palm: (Point, Point),
}

/// Keypoints: 0 wrist; thumb 1 CM, 2 MP, 3 IP, 4 tip; finger f: 5+5f CM, +1 MP, +2 PIP, +3 DIP, +4 tip.
const BONES: [(usize, usize, usize); 15] = [
    (2, 2, 3),
    (3, 3, 4),
    (5, 6, 7),
    (6, 7, 8),
    (7, 8, 9),
    (9, 11, 12),
    (10, 12, 13),
    (11, 13, 14),
    (13, 16, 17),
    (14, 17, 18),
    (15, 18, 19),
    (17, 21, 22),
    (18, 22, 23),
    (19, 23, 24),
    (1, 1, 2),
];

/// Closest point to `p` on segment a–b.
#[inline]
fn closest_on_segment(p: &Point, a: &Point, b: &Point) -> Point {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    a + ab * t
}

impl Volume {
    /// Radii from the flat model: the 90th percentile of the bone's skin points' distance to
    /// its axis; the palm box bounds the palm's skin points.
    pub fn new(model: &HandModel) -> Self {
        let posed = model.pose(&model.flat_pose(), 2);
        let links = &model.point_link[2];
        let kp = &posed.skeleton.keypoints;
        let mut capsules = Vec::new();
        for &(link, from, to) in &BONES {
            let mut d: Vec<f64> = posed
                .surface
                .iter()
                .zip(links)
                .filter(|(_, &l)| l as usize == link)
                .map(|(p, _)| (p - closest_on_segment(p, &kp[from], &kp[to])).norm())
                .collect();
            // The thumb's metacarpal carries no skin of its own: borrow its distal neighbour's.
            if d.is_empty() {
                d = posed
                    .surface
                    .iter()
                    .zip(links)
                    .filter(|(_, &l)| l as usize == link + 1)
                    .map(|(p, _)| (p - closest_on_segment(p, &kp[from], &kp[to])).norm())
                    .collect();
            }
            d.sort_by(|a, b| a.total_cmp(b));
            let radius = d.get(d.len() * 9 / 10).copied().unwrap_or(8.0);
            capsules.push(Capsule {
                link,
                from,
                to,
                radius,
            });
        }
        let w = &posed.skeleton.wrist;
        let (mut lo, mut hi) = (Point::repeat(f64::MAX), Point::repeat(f64::MIN));
        for (p, _) in posed.surface.iter().zip(links).filter(|(_, &l)| l == 0) {
            let q = w.r.transpose() * (p - w.t);
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let palm = (lo, hi);
        Volume { capsules, palm }
    }

    /// Signed distance from `p` to primitive `k` (0 = palm, 1.. = capsules) and its moving point.
    #[inline]
    fn distance_to(&self, sk: &SkeletonPose, p: &Point, k: usize) -> (f64, usize, Point) {
        if k == 0 {
            let w = &sk.wrist;
            let local = w.r.transpose() * (p - w.t);
            let (lo, hi) = self.palm;
            let q = Point::new(
                local.x.clamp(lo.x, hi.x),
                local.y.clamp(lo.y, hi.y),
                local.z.clamp(lo.z, hi.z),
            );
            return ((local - q).norm(), 0, w.apply(&q));
        }
        let c = &self.capsules[k - 1];
        let kp = &sk.keypoints;
        let a = closest_on_segment(p, &kp[c.from], &kp[c.to]);
        ((p - a).norm() - c.radius, c.link, a)
    }

    /// The nearest primitive to `p`: its index (as for `distance_to`), the signed distance
    /// (≤ 0 inside), its link and the point on it (axis point for capsules, box point for the
    /// palm) that moves towards `p`.
    #[inline]
    fn nearest_primitive(&self, sk: &SkeletonPose, p: &Point) -> (usize, f64, usize, Point) {
        let (d, link, q) = self.distance_to(sk, p, 0);
        let mut best = (0, d, link, q);
        for k in 1..=self.capsules.len() {
            let (d, link, q) = self.distance_to(sk, p, k);
            if d < best.1 {
                best = (k, d, link, q);
            }
        }
        best
    }

    /// Signed distance from `p` to the nearest primitive, its link and its moving point.
    #[inline]
    pub fn nearest(&self, sk: &SkeletonPose, p: &Point) -> (f64, usize, Point) {
        let (_, d, link, q) = self.nearest_primitive(sk, p);
        (d, link, q)
    }
}

#[allow(clippy::too_many_arguments)]
/// Adds the coverage residuals of `samples` (weight `w`) to `add(r, row)`; returns how many
/// samples are unexplained. Only the part of a sample's distance beyond `slack` counts: phantom
/// volume of the visual hull next to the hand (§5.3) must not drag a correct model.
pub fn accumulate(
    ctx: &FitContext,
    vol: &Volume,
    sk: &SkeletonPose,
    samples: &[Point],
    explained_by: &mut Vec<u8>,
    w: f64,
    slack: f64,
    jacobian: bool,
    row: &mut [f64],
    mut add: impl FnMut(f64, &[f64]),
) -> usize {
    let mut n = 0;
    explained_by.resize(samples.len(), 0);
    for (v, last) in samples.iter().zip(explained_by.iter_mut()) {
        // Poses change little between evaluations: the primitive that explained a sample last
        // time usually still does, and then the other 15 need no look.
        if vol.distance_to(sk, v, *last as usize).0 <= slack {
            continue;
        }
        let (k, d, link, c) = vol.nearest_primitive(sk, v);
        let d = d - slack;
        if d <= 0.0 {
            *last = k as u8;
            continue;
        }
        n += 1;
        if jacobian {
            row.iter_mut().for_each(|x| *x = 0.0);
            let g: Vector3<f64> = (v - c).normalize();
            // r = |v − c| − R falls as c moves towards v.
            rigid_point_row(&ctx.params, &ctx.movers, sk, link, &c, &(-g * w), row);
        }
        add(w * d.min(crate::lm::CAP), row);
    }
    n
}

/// Fraction of `samples` farther than `slack` from every primitive: how much of the voxel model
/// the posed hand leaves unexplained (a blob, another object, a second hand).
pub fn unexplained_fraction(vol: &Volume, sk: &SkeletonPose, samples: &[Point], slack: f64) -> f64 {
    if samples.is_empty() {
        return 0.0;
    }
    let n = samples
        .iter()
        .filter(|v| vol.nearest(sk, v).0 > slack)
        .count();
    n as f64 / samples.len() as f64
}
