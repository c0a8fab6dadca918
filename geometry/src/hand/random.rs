//! Random hand poses for benchmarks that cannot be tuned to: finger shapes drawn by kind from
//! the hand's ranges, the wrist anywhere in a workspace box, and no two fingers through each
//! other.
//!
//! Kinds:
//! - `small`: every joint near the open hand (the thesis's Pose-A…H are of this kind);
//! - `grasp`: the fingers closed together round an object (power and precision grasps), the
//!   thumb opposed;
//! - `mixed`: each finger independently straight or bent, the thumb anywhere in its range;
//! - `extreme`: joints near the ends of their ranges, the thumb opposed across the palm, and
//!   neighbouring fingers crossed over each other;
//! - `flat`: the open flat hand (only the wrist is drawn).

use super::pose::{finger_dof, HandPose, N_DOF, WRIST_DOF};
use super::skeleton::wrist_frame;
use super::volume::Volume;
use super::HandModel;
use crate::mesh::Point;
use crate::rng::Rng;
use nalgebra::Rotation3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PoseKind {
    Small,
    Grasp,
    Mixed,
    Extreme,
    Flat,
}

impl PoseKind {
    pub const ALL: [PoseKind; 5] = [
        PoseKind::Small,
        PoseKind::Grasp,
        PoseKind::Mixed,
        PoseKind::Extreme,
        PoseKind::Flat,
    ];
    /// The kinds a benchmark draws unless told otherwise.
    pub const DEFAULT: [PoseKind; 4] = [
        PoseKind::Small,
        PoseKind::Grasp,
        PoseKind::Mixed,
        PoseKind::Extreme,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PoseKind::Small => "small",
            PoseKind::Grasp => "grasp",
            PoseKind::Mixed => "mixed",
            PoseKind::Extreme => "extreme",
            PoseKind::Flat => "flat",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// A comma-separated list of kinds; an error names the unknown one.
    pub fn parse_list(s: &str) -> Result<Vec<Self>, String> {
        s.split(',')
            .map(|t| t.trim())
            .filter(|t| !t.is_empty())
            .map(|t| {
                Self::parse(t).ok_or_else(|| {
                    format!(
                        "unknown pose kind '{t}' (kinds: {})",
                        Self::ALL.map(|k| k.name()).join(", ")
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .and_then(|v| {
                if v.is_empty() {
                    Err("no pose kinds given".into())
                } else {
                    Ok(v)
                }
            })
    }
}

/// Where the hand may be: half-ranges about the home pose, per world axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace {
    /// Translation of the hand's centre, ± mm per axis.
    pub translation_mm: [f64; 3],
    /// Wrist rotation about the hand's centre, ± degrees about x, y, z (R = Rz·Ry·Rx).
    pub rotation_deg: [f64; 3],
}

impl Default for Workspace {
    fn default() -> Self {
        Workspace {
            translation_mm: [60.0; 3],
            rotation_deg: [45.0; 3],
        }
    }
}

impl Workspace {
    /// Only the home position (for drawing finger shapes alone).
    pub const HOME: Workspace = Workspace {
        translation_mm: [0.0; 3],
        rotation_deg: [0.0; 3],
    };
}

/// One drawn pose and how many draws were refused (fingers through each other) before it.
#[derive(Clone, Copy, Debug)]
pub struct Drawn {
    pub pose: HandPose,
    pub kind: PoseKind,
    pub refused: usize,
}

pub struct PoseSampler<'m> {
    pub model: &'m HandModel,
    pub volume: Volume,
    pub workspace: Workspace,
    /// The open hand's centre at home (the point the wrist rotation turns about).
    pub centre: Point,
}

/// Draws after which a kind is given up (it cannot be drawn without collisions).
const MAX_DRAWS: usize = 500;

impl<'m> PoseSampler<'m> {
    pub fn new(model: &'m HandModel, workspace: Workspace) -> Self {
        let kp = model.skeleton.pose(&model.flat_pose().dof).keypoints;
        let (mut lo, mut hi) = (Point::repeat(f64::MAX), Point::repeat(f64::MIN));
        for p in &kp {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        PoseSampler {
            model,
            volume: Volume::new(model),
            workspace,
            centre: (lo + hi) / 2.0,
        }
    }

    /// A pose of `kind` anywhere in the workspace, with no two fingers' cores overlapping.
    /// None only if `MAX_DRAWS` draws all collided (not seen for the shipped hand).
    pub fn draw(&self, kind: PoseKind, rng: &mut Rng) -> Option<Drawn> {
        for refused in 0..MAX_DRAWS {
            let mut p = self.fingers(kind, rng);
            let sk = self.model.skeleton.pose(&p.dof);
            if self.volume.max_penetration(&sk) > 0.0 {
                continue;
            }
            self.place(&mut p, rng);
            return Some(Drawn {
                pose: p,
                kind,
                refused,
            });
        }
        None
    }

    /// Moves and turns the hand to a random place in the workspace (about the hand's centre).
    pub fn place(&self, p: &mut HandPose, rng: &mut Rng) {
        let w = &self.workspace;
        let r = w.rotation_deg.map(|h| rng.range(-h, h));
        let d = w.translation_mm.map(|h| rng.range(-h, h));
        self.set_wrist(p, r, d);
    }

    /// Sets the wrist to rotation `r` (degrees) about the hand's centre and translation `d` (mm)
    /// of that centre from home.
    pub fn set_wrist(&self, p: &mut HandPose, r: [f64; 3], d: [f64; 3]) {
        let home = self.model.flat_pose();
        let w0 = Point::new(home.dof[28], home.dof[29], home.dof[30]);
        let f = wrist_frame(r[0], r[1], r[2], [0.0; 3]);
        let t = self.centre + Point::from(d) + f.r * (w0 - self.centre);
        // Normalise through a rotation so the stored Euler angles are canonical.
        let (rx, ry, rz) = Rotation3::from_matrix_unchecked(f.r).euler_angles();
        p.dof[25] = rx.to_degrees();
        p.dof[26] = ry.to_degrees();
        p.dof[27] = rz.to_degrees();
        p.dof[28] = t.x;
        p.dof[29] = t.y;
        p.dof[30] = t.z;
    }

    /// Finger and thumb angles of `kind` with the wrist at home (no collision check).
    pub fn fingers(&self, kind: PoseKind, rng: &mut Rng) -> HandPose {
        let ranges = &self.model.ranges;
        let mut p = self.model.flat_pose();
        let (lo, hi) = (ranges.min, ranges.max);
        // A value in the fraction [a, b] of DOF d's range.
        let frac = |rng: &mut Rng, d: usize, a: f64, b: f64| {
            let f = rng.range(a, b);
            lo[d] + (hi[d] - lo[d]) * f
        };
        let clamp = |d: usize, v: f64| v.clamp(lo[d], hi[d]);
        match kind {
            PoseKind::Flat => {}
            PoseKind::Small => {
                for d in 0..5 {
                    p.dof[d] = clamp(d, rng.range(-12.0, 12.0));
                }
                for f in 0..4 {
                    p.dof[finger_dof(f, 0)] = frac(rng, finger_dof(f, 0), 0.0, 0.5);
                    p.dof[finger_dof(f, 1)] = rng.range(-8.0, 8.0);
                    p.dof[finger_dof(f, 2)] = rng.range(-5.0, 20.0);
                    p.dof[finger_dof(f, 3)] = rng.range(0.0, 20.0);
                }
            }
            PoseKind::Grasp => {
                // Closure of the grasp; precision grasps close the index (and middle) with the
                // thumb and leave the others freer.
                let g = rng.range(0.25, 1.0);
                let precision = rng.chance(0.35);
                for f in 0..4 {
                    // Precision grips close the index, and perhaps the middle finger too.
                    let gf = if precision && f > rng.below(2) {
                        rng.range(0.0, 1.0)
                    } else {
                        g
                    };
                    p.dof[finger_dof(f, 0)] = frac(rng, finger_dof(f, 0), 0.0, 1.0);
                    p.dof[finger_dof(f, 1)] = rng.range(-5.0, 5.0);
                    p.dof[finger_dof(f, 2)] =
                        clamp(finger_dof(f, 2), gf * 75.0 + rng.gauss() * 8.0);
                    p.dof[finger_dof(f, 3)] =
                        clamp(finger_dof(f, 3), gf * 90.0 + rng.gauss() * 10.0);
                }
                p.dof[0] = frac(rng, 0, 0.4, 1.0);
                p.dof[1] = frac(rng, 1, 0.3, 0.9);
                p.dof[2] = frac(rng, 2, 0.2, 0.8);
                p.dof[3] = clamp(3, g * 40.0 + rng.gauss() * 8.0);
                p.dof[4] = clamp(4, g * 50.0 + rng.gauss() * 10.0);
            }
            PoseKind::Mixed => {
                for d in 0..5 {
                    p.dof[d] = frac(rng, d, 0.1, 0.9);
                }
                for f in 0..4 {
                    p.dof[finger_dof(f, 0)] = frac(rng, finger_dof(f, 0), 0.0, 1.0);
                    p.dof[finger_dof(f, 1)] = rng.range(-12.0, 12.0);
                    if rng.chance(0.5) {
                        p.dof[finger_dof(f, 2)] = rng.range(-10.0, 15.0);
                        p.dof[finger_dof(f, 3)] = rng.range(0.0, 15.0);
                    } else {
                        p.dof[finger_dof(f, 2)] = rng.range(30.0, 90.0);
                        p.dof[finger_dof(f, 3)] = rng.range(20.0, 110.0);
                    }
                }
            }
            PoseKind::Extreme => {
                // Each joint near one end of its range (60 %) or anywhere in it.
                let end = |rng: &mut Rng, d: usize| {
                    if rng.chance(0.6) {
                        if rng.chance(0.5) {
                            frac(rng, d, 0.0, 0.15)
                        } else {
                            frac(rng, d, 0.85, 1.0)
                        }
                    } else {
                        frac(rng, d, 0.0, 1.0)
                    }
                };
                for d in 0..5 {
                    p.dof[d] = end(rng, d);
                }
                if rng.chance(0.6) {
                    // Opposed: the thumb turned across the palm.
                    p.dof[0] = frac(rng, 0, 0.7, 1.0);
                    p.dof[1] = frac(rng, 1, 0.6, 1.0);
                }
                for f in 0..4 {
                    for k in 0..4 {
                        let d = finger_dof(f, k);
                        p.dof[d] = end(rng, d);
                    }
                }
                if rng.chance(0.4) {
                    // Two neighbours crossed: the radial one towards the little finger, the
                    // ulnar one towards the thumb, one bent more so they pass over each other.
                    let f = rng.below(3);
                    let sa = self.model.spec.finger[f].abduction_sign;
                    let sb = self.model.spec.finger[f + 1].abduction_sign;
                    p.dof[finger_dof(f, 1)] = -sa * rng.range(10.0, 20.0);
                    p.dof[finger_dof(f + 1, 1)] = sb * rng.range(10.0, 20.0);
                    let (bent, straight) = if rng.chance(0.5) {
                        (f, f + 1)
                    } else {
                        (f + 1, f)
                    };
                    p.dof[finger_dof(bent, 2)] = rng.range(35.0, 70.0);
                    p.dof[finger_dof(straight, 2)] = rng.range(-10.0, 10.0);
                    p.dof[finger_dof(straight, 3)] = rng.range(0.0, 15.0);
                }
            }
        }
        if self.model.coupled {
            p.couple_dip();
        }
        for d in 0..WRIST_DOF {
            p.dof[d] = p.dof[d].clamp(lo[d], hi[d]);
        }
        debug_assert!(p.dof.iter().take(N_DOF).all(|v| v.is_finite()));
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_in_range_collision_free_placed_in_the_workspace_and_repeatable() {
        let model = HandModel::default_adult();
        let ws = Workspace::default();
        let s = PoseSampler::new(&model, ws);
        for kind in PoseKind::ALL {
            let mut rng = Rng::new(11);
            let mut again = Rng::new(11);
            for _ in 0..200 {
                let d = s.draw(kind, &mut rng).expect("drawn");
                assert_eq!(d.pose, s.draw(kind, &mut again).unwrap().pose);
                d.pose.check(&model.ranges).unwrap();
                let sk = model.skeleton.pose(&d.pose.dof);
                assert!(s.volume.max_penetration(&sk) <= 0.0);
                // The hand's centre moved by at most the box, the rotation within its range.
                let home = model.flat_pose();
                let c0 = s.centre;
                let w0 = Point::new(home.dof[28], home.dof[29], home.dof[30]);
                let r = sk.wrist.r;
                let c = sk.wrist.t + r * (c0 - w0);
                for k in 0..3 {
                    assert!((c[k] - c0[k]).abs() <= ws.translation_mm[k] + 1e-6);
                }
                let (rx, ry, rz) = Rotation3::from_matrix_unchecked(r).euler_angles();
                for (v, lim) in [rx, ry, rz].iter().zip(ws.rotation_deg) {
                    assert!(v.to_degrees().abs() <= lim + 1e-6);
                }
            }
        }
    }

    /// Each kind covers what it claims: measured over many draws.
    #[test]
    fn kinds_cover_what_they_claim() {
        let model = HandModel::default_adult();
        let s = PoseSampler::new(&model, Workspace::default());
        let n = 400;
        let draws = |kind| {
            let mut rng = Rng::new(99);
            (0..n)
                .map(|_| s.draw(kind, &mut rng).unwrap().pose)
                .collect::<Vec<_>>()
        };
        let max_finger = |p: &HandPose, k: usize| {
            (0..4)
                .map(|f| p.dof[finger_dof(f, k)])
                .fold(f64::MIN, f64::max)
        };
        // small: no finger joint beyond 20°.
        for p in draws(PoseKind::Small) {
            assert!(max_finger(&p, 2) <= 20.0 && max_finger(&p, 3) <= 20.0);
        }
        // grasp: the mean finger flexion spans loose to tight grips, the thumb abducted.
        let g = draws(PoseKind::Grasp);
        let mean_mp: Vec<f64> = g
            .iter()
            .map(|p| (0..4).map(|f| p.dof[finger_dof(f, 2)]).sum::<f64>() / 4.0)
            .collect();
        assert!(mean_mp.iter().any(|&m| m < 30.0) && mean_mp.iter().any(|&m| m > 60.0));
        assert!(g.iter().all(|p| p.dof[0] >= 0.0));
        // mixed: poses with straight and bent fingers together are common.
        let m = draws(PoseKind::Mixed);
        let both = m
            .iter()
            .filter(|p| {
                let bent = (0..4).filter(|&f| p.dof[finger_dof(f, 2)] >= 30.0).count();
                bent > 0 && bent < 4
            })
            .count();
        assert!(both > n / 2, "{both}");
        // extreme: many joints within 15 % of a range end, opposed thumbs, crossed neighbours.
        let e = draws(PoseKind::Extreme);
        let r = &model.ranges;
        let near_end = e
            .iter()
            .map(|p| {
                (0..WRIST_DOF)
                    .filter(|&d| {
                        let span = r.max[d] - r.min[d];
                        span > 6.0
                            && (p.dof[d] - r.min[d] < 0.15 * span
                                || r.max[d] - p.dof[d] < 0.15 * span)
                    })
                    .count()
            })
            .sum::<usize>() as f64
            / n as f64;
        assert!(
            near_end > 8.0,
            "{near_end} joints near a range end per pose"
        );
        let opposed = e
            .iter()
            .filter(|p| p.dof[0] > 35.0 && p.dof[1] > 20.0)
            .count();
        assert!(opposed > n / 4, "{opposed}");
        let crossed = e
            .iter()
            .filter(|p| {
                (0..3).any(|f| {
                    let y =
                        |f: usize| p.dof[finger_dof(f, 1)] * model.spec.finger[f].abduction_sign;
                    y(f) < -8.0 && y(f + 1) > 8.0
                })
            })
            .count();
        assert!(crossed > n / 10, "{crossed}");
        // flat: every finger joint 0.
        for p in draws(PoseKind::Flat) {
            assert!((0..WRIST_DOF).all(|d| p.dof[d] == 0.0));
        }
    }

    #[test]
    fn kind_lists_parse_and_refuse_unknown_names() {
        assert_eq!(
            PoseKind::parse_list("small, grasp").unwrap(),
            vec![PoseKind::Small, PoseKind::Grasp]
        );
        assert!(PoseKind::parse_list("small,fist")
            .unwrap_err()
            .contains("fist"));
        assert!(PoseKind::parse_list("").is_err());
    }
}
