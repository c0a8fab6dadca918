//! The hand's volume as simple primitives: a capsule per finger bone and a box for the palm.
//!
//! The skin is a subdivision surface, exact but costly to query; fitting and pose generation
//! need cheap answers to "how far is this point from the hand" and "do two fingers pass through
//! each other". Each bone's capsule runs between its keypoints; its radius is measured on the
//! flat model's skin, so a user's hand file gives its own radii.

use super::skeleton::SkeletonPose;
use super::HandModel;
use crate::mesh::Point;

/// A bone: its link, keypoints at its ends, radii (mm).
#[derive(Clone, Copy, Debug)]
pub struct Capsule {
    pub link: usize,
    pub from: usize,
    pub to: usize,
    /// Covers the skin (90th percentile of its points' distance to the axis).
    pub radius: f64,
    /// The skin's typical distance from the axis (median).
    pub median: f64,
    /// The core that neighbouring fingers may not enter (25th percentile): skin may touch
    /// and flatten, bone may not pass through bone.
    pub core: f64,
    /// Chain: 0 thumb, 1 index … 4 little.
    pub chain: usize,
}

#[derive(Clone, Debug)]
pub struct Volume {
    pub capsules: Vec<Capsule>,
    /// Palm box in the wrist frame: min and max corners.
    pub palm: (Point, Point),
    /// Capsule index pairs on different chains (the pairs that can collide).
    pub pairs: Vec<(usize, usize)>,
}

/// (link, from keypoint, to keypoint). Keypoints: 0 wrist; thumb 1 CM, 2 MP, 3 IP, 4 tip;
/// finger f: 5+5f CM, +1 MP, +2 PIP, +3 DIP, +4 tip.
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

/// Chain of a link (0 thumb, 1… fingers; the palm is None).
pub fn link_chain(link: usize) -> Option<usize> {
    match link {
        0 => None,
        1..=3 => Some(0),
        l => Some(1 + (l - 4) / 4),
    }
}

/// Closest point to `p` on segment a–b.
#[inline]
pub fn closest_on_segment(p: &Point, a: &Point, b: &Point) -> Point {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    a + ab * t
}

/// Closest points between segments p1–q1 and p2–q2 (Ericson, Real-Time Collision Detection
/// §5.1.9).
pub fn closest_between_segments(p1: &Point, q1: &Point, p2: &Point, q2: &Point) -> (Point, Point) {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let eps = 1e-12;
    let (s, t);
    if a <= eps && e <= eps {
        return (*p1, *p2);
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s0 = if denom > eps {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    (p1 + d1 * s, p2 + d2 * t)
}

/// Two capsules passing into each other's cores.
#[derive(Clone, Copy, Debug)]
pub struct Contact {
    /// Capsule indices.
    pub a: usize,
    pub b: usize,
    /// Penetration of the cores (mm, > 0).
    pub depth: f64,
    /// Closest points on the two axes.
    pub pa: Point,
    pub pb: Point,
}

fn percentile(mut d: Vec<f64>, q: f64, fallback: f64) -> f64 {
    d.sort_by(|a, b| a.total_cmp(b));
    d.get(((d.len() as f64 * q) as usize).min(d.len().saturating_sub(1)))
        .copied()
        .unwrap_or(fallback)
}

impl Volume {
    /// Radii from the flat model's skin; the palm box bounds the palm's skin points.
    pub fn new(model: &HandModel) -> Self {
        let posed = model.pose(&model.flat_pose(), 2);
        let links = &model.point_link[2];
        let kp = &posed.skeleton.keypoints;
        let mut capsules = Vec::new();
        for &(link, from, to) in &BONES {
            let dist = |l: usize| -> Vec<f64> {
                posed
                    .surface
                    .iter()
                    .zip(links)
                    .filter(|(_, &pl)| pl as usize == l)
                    .map(|(p, _)| (p - closest_on_segment(p, &kp[from], &kp[to])).norm())
                    .collect()
            };
            let d = dist(link);
            let (radius, core, median) = if d.is_empty() {
                // The thumb's metacarpal carries no skin of its own: its capsule covers the
                // thenar skin (its distal neighbour's points, measured from this axis), and
                // its core is its neighbour's core.
                let next: Vec<f64> = posed
                    .surface
                    .iter()
                    .zip(links)
                    .filter(|(_, &pl)| pl as usize == link + 1)
                    .map(|(p, _)| (p - closest_on_segment(p, &kp[to], &kp[to + 1])).norm())
                    .collect();
                (
                    percentile(dist(link + 1), 0.9, 8.0),
                    percentile(next.clone(), 0.25, 6.0),
                    percentile(next, 0.5, 7.0),
                )
            } else {
                (
                    percentile(d.clone(), 0.9, 8.0),
                    percentile(d.clone(), 0.25, 6.0),
                    percentile(d, 0.5, 7.0),
                )
            };
            capsules.push(Capsule {
                link,
                from,
                to,
                radius,
                median,
                core,
                chain: link_chain(link).expect("bones are on chains"),
            });
        }
        let w = &posed.skeleton.wrist;
        let (mut lo, mut hi) = (Point::repeat(f64::MAX), Point::repeat(f64::MIN));
        for (p, _) in posed.surface.iter().zip(links).filter(|(_, &l)| l == 0) {
            let q = w.r.transpose() * (p - w.t);
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let mut pairs = Vec::new();
        for i in 0..capsules.len() {
            for j in i + 1..capsules.len() {
                if capsules[i].chain != capsules[j].chain {
                    pairs.push((i, j));
                }
            }
        }
        Volume {
            capsules,
            palm: (lo, hi),
            pairs,
        }
    }

    /// Signed distance from `p` to primitive `k` (0 = palm, 1.. = capsules), its link and the
    /// point on it (axis point for capsules, box point for the palm) that moves towards `p`.
    #[inline]
    pub fn distance_to(&self, sk: &SkeletonPose, p: &Point, k: usize) -> (f64, usize, Point) {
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

    /// The nearest primitive to `p`: (index as for `distance_to`, signed distance, link, point).
    #[inline]
    pub fn nearest_primitive(&self, sk: &SkeletonPose, p: &Point) -> (usize, f64, usize, Point) {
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

    /// Every pair of bones on different chains whose cores overlap by more than `slack` mm.
    pub fn contacts(&self, sk: &SkeletonPose, slack: f64, out: &mut Vec<Contact>) {
        out.clear();
        let kp = &sk.keypoints;
        for &(i, j) in &self.pairs {
            let (a, b) = (&self.capsules[i], &self.capsules[j]);
            let (pa, pb) = closest_between_segments(&kp[a.from], &kp[a.to], &kp[b.from], &kp[b.to]);
            let depth = a.core + b.core - (pa - pb).norm();
            if depth > slack {
                out.push(Contact {
                    a: i,
                    b: j,
                    depth,
                    pa,
                    pb,
                });
            }
        }
    }

    /// The deepest overlap of two bones' cores (≤ 0 when no two fingers pass into each other).
    pub fn max_penetration(&self, sk: &SkeletonPose) -> f64 {
        let kp = &sk.keypoints;
        self.pairs
            .iter()
            .map(|&(i, j)| {
                let (a, b) = (&self.capsules[i], &self.capsules[j]);
                let (pa, pb) =
                    closest_between_segments(&kp[a.from], &kp[a.to], &kp[b.from], &kp[b.to]);
                a.core + b.core - (pa - pb).norm()
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distances_match_brute_force() {
        let mut rng = crate::rng::Rng::new(5);
        for _ in 0..300 {
            let mut r = || {
                Point::new(
                    rng.range(-5.0, 5.0),
                    rng.range(-5.0, 5.0),
                    rng.range(-5.0, 5.0),
                )
            };
            let (p1, q1, p2, q2) = (r(), r(), r(), r());
            let (a, b) = closest_between_segments(&p1, &q1, &p2, &q2);
            let mut best = f64::MAX;
            for i in 0..=200 {
                let x = p1 + (q1 - p1) * (i as f64 / 200.0);
                let y = closest_on_segment(&x, &p2, &q2);
                best = best.min((x - y).norm());
            }
            assert!(
                (a - b).norm() <= best + 1e-9,
                "{} vs {best}",
                (a - b).norm()
            );
            assert!((a - b).norm() >= best - 0.05 * (q1 - p1).norm().max(1e-3));
        }
    }

    #[test]
    fn the_flat_hand_has_no_contacts_and_crossed_fingers_do() {
        let model = HandModel::default_adult();
        let vol = Volume::new(&model);
        assert_eq!(vol.capsules.len(), 15);
        for c in &vol.capsules {
            // The thumb's metacarpal stands for the thenar bulk: a wide capsule.
            let max = if c.link == 1 { 30.0 } else { 14.0 };
            assert!(c.core > 3.0 && c.core < c.radius && c.radius < max, "{c:?}");
        }
        let sk = model.skeleton.pose(&model.flat_pose().dof);
        assert!(
            vol.max_penetration(&sk) < 0.0,
            "{}",
            vol.max_penetration(&sk)
        );
        // Index adducted and middle abducted towards each other: the two fingers cross.
        let mut p = model.flat_pose();
        p.dof[super::super::finger_dof(0, 1)] = -18.0;
        p.dof[super::super::finger_dof(1, 1)] = 18.0;
        let sk = model.skeleton.pose(&p.dof);
        let mut out = Vec::new();
        vol.contacts(&sk, 0.0, &mut out);
        assert!(!out.is_empty() && vol.max_penetration(&sk) > 3.0);
        assert!(out
            .iter()
            .all(|c| vol.capsules[c.a].chain != vol.capsules[c.b].chain));
    }
}
