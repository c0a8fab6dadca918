//! The 31-DOF skeleton: five Denavit–Hartenberg chains on the wrist (thesis Table 3.3).
//!
//! Finger chain (thesis's DH table; joint i has (θ, d, α, a)):
//! 1 CM (θ1, 0, −π/2, metacarpal) · 2 MP abduction (θ2, 0, π/2, 0) · 3 MP flexion (θ3, 0, 0, proximal)
//! · 4 PIP (θ4, 0, 0, middle) · 5 DIP (θ5, 0, 0, distal).
//! Thumb chain: 1 CM abduction (θ1, 0, π/2, 0) · 2 CM flexion (θ2, 0, −π/2, metacarpal) ·
//! 3 MP abduction (θ3, 0, π/2, 0) · 4 MP flexion (θ4, 0, 0, proximal) · 5 IP (θ5, 0, 0, distal).
//! A_i = Rz(θ) Tz(d) Tx(a) Rx(α); frame i = base · A1 ⋯ Ai, so frame i's origin is the end of link i.
//! Anatomical angles (pose files) map onto θ with a sign per joint so that positive flexion bends
//! towards the palm and positive abduction follows the finger's `abduction_sign`.

use crate::mesh::Point;
use handclay_config::hand::HandSpec;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A rigid frame: x_world = r · x_local + t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
}

impl Frame {
    pub const IDENTITY: Frame = Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        t: Vector3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn apply(&self, p: &Point) -> Point {
        self.r * p + self.t
    }

    #[inline]
    pub fn compose(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }

    pub fn inverse(&self) -> Frame {
        let rt = self.r.transpose();
        Frame {
            r: rt,
            t: -(rt * self.t),
        }
    }

    /// The DH transform Rz(θ) Tz(d) Tx(a) Rx(α).
    #[inline]
    pub fn dh(theta: f64, d: f64, alpha: f64, a: f64) -> Frame {
        let (st, ct) = theta.sin_cos();
        let (sa, ca) = alpha.sin_cos();
        Frame {
            r: Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca),
            t: Vector3::new(a * ct, a * st, d),
        }
    }
}

/// One DH row with the map from the anatomical angle (degrees) to θ (radians): θ = sign · angle.
#[derive(Clone, Copy, Debug)]
pub struct DhJoint {
    pub d: f64,
    pub alpha: f64,
    pub a: f64,
    pub sign: f64,
    /// Index of the DOF (in `DOF_NAMES`) that drives this joint.
    pub dof: usize,
}

#[derive(Clone, Debug)]
pub struct Chain {
    pub name: &'static str,
    /// Base frame in the hand frame (at the CM joint, z along joint 1's axis).
    pub base: Frame,
    pub joints: [DhJoint; 5],
}

/// Links, for binding skin control points: 0 palm; thumb 1 metacarpal, 2 proximal, 3 distal;
/// finger f (0 index … 3 little): 4 + 4f metacarpal, +1 proximal, +2 middle, +3 distal.
pub const N_LINKS: usize = 20;
pub const LINK_NAMES: [&str; N_LINKS] = [
    "palm",
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "index_metacarpal",
    "index_proximal",
    "index_middle",
    "index_distal",
    "middle_metacarpal",
    "middle_proximal",
    "middle_middle",
    "middle_distal",
    "ring_metacarpal",
    "ring_proximal",
    "ring_middle",
    "ring_distal",
    "little_metacarpal",
    "little_proximal",
    "little_middle",
    "little_distal",
];

/// Which DH frame (index 1..=5 along the chain) carries each link of a chain.
pub const THUMB_LINK_FRAMES: [usize; 3] = [2, 4, 5];
pub const FINGER_LINK_FRAMES: [usize; 4] = [1, 3, 4, 5];

/// Keypoints ("joint positions", thesis eq. 5.1): wrist; thumb CM, MP, IP, tip; each finger CM, MP,
/// PIP, DIP, tip.
pub const N_KEYPOINTS: usize = 25;
pub const KEYPOINT_NAMES: [&str; N_KEYPOINTS] = [
    "wrist",
    "thumb_cm",
    "thumb_mp",
    "thumb_ip",
    "thumb_tip",
    "index_cm",
    "index_mp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_cm",
    "middle_mp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_cm",
    "ring_mp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "little_cm",
    "little_mp",
    "little_pip",
    "little_dip",
    "little_tip",
];
/// DH frame index of each chain keypoint (0 = base).
const THUMB_KEY_FRAMES: [usize; 4] = [0, 2, 4, 5];
const FINGER_KEY_FRAMES: [usize; 5] = [0, 1, 3, 4, 5];

#[derive(Clone, Debug)]
pub struct Skeleton {
    /// Thumb, index, middle, ring, little.
    pub chains: [Chain; 5],
}

/// Everything posing computes from the angles: the wrist, all DH frames, link frames, keypoints.
#[derive(Clone, Debug)]
pub struct SkeletonPose {
    pub wrist: Frame,
    /// World frames of each chain: [base, frame 1, …, frame 5].
    pub frames: [[Frame; 6]; 5],
    pub links: [Frame; N_LINKS],
    pub keypoints: [Point; N_KEYPOINTS],
}

/// Wrist rotation: R = Rz(rz) · Ry(ry) · Rx(rx) (degrees), translation in mm.
pub fn wrist_frame(rx: f64, ry: f64, rz: f64, t: [f64; 3]) -> Frame {
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rz.to_radians())
        * Rotation3::from_axis_angle(&Vector3::y_axis(), ry.to_radians())
        * Rotation3::from_axis_angle(&Vector3::x_axis(), rx.to_radians());
    Frame {
        r: *r.matrix(),
        t: Vector3::from(t),
    }
}

fn frame_from_axes(
    x: Vector3<f64>,
    y: Vector3<f64>,
    z: Vector3<f64>,
    origin: Vector3<f64>,
) -> Frame {
    Frame {
        r: Matrix3::from_columns(&[x, y, z]),
        t: origin,
    }
}

/// Column centre (y) of finger f across the palm: the palm is split into 4 equal columns.
pub fn finger_column_y(spec: &HandSpec, f: usize) -> f64 {
    let w = spec.palm.width;
    w / 2.0 - w / 8.0 - f as f64 * w / 4.0
}

impl Skeleton {
    pub fn new(spec: &HandSpec) -> Self {
        use std::f64::consts::FRAC_PI_2 as H;
        let t = &spec.thumb;
        let yaw = t.yaw.to_radians();
        let d = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let z0 = -Vector3::z();
        let thumb_base =
            frame_from_axes(d, z0.cross(&d), z0, Vector3::from(t.cm)).compose(&Frame {
                r: *Rotation3::from_axis_angle(&Vector3::x_axis(), t.roll.to_radians()).matrix(),
                t: Vector3::zeros(),
            });
        let j = |d: f64, alpha: f64, a: f64, sign: f64, dof: usize| DhJoint {
            d,
            alpha,
            a,
            sign,
            dof,
        };
        let thumb = Chain {
            name: "thumb",
            base: thumb_base,
            joints: [
                j(0.0, H, 0.0, -1.0, 0),
                j(0.0, -H, t.metacarpal, 1.0, 1),
                j(0.0, H, 0.0, -1.0, 2),
                j(0.0, 0.0, t.proximal, 1.0, 3),
                j(0.0, 0.0, t.distal, 1.0, 4),
            ],
        };
        let names = ["index", "middle", "ring", "little"];
        let fingers: Vec<Chain> = (0..4)
            .map(|f| {
                let s = &spec.finger[f];
                let mp = Vector3::new(
                    spec.palm.length - s.mp_setback,
                    finger_column_y(spec, f),
                    0.0,
                );
                let cm = mp - Vector3::x() * s.metacarpal;
                let base = frame_from_axes(Vector3::x(), -Vector3::z(), Vector3::y(), cm);
                let o = 5 + 5 * f;
                Chain {
                    name: names[f],
                    base,
                    joints: [
                        j(0.0, -H, s.metacarpal, 1.0, o),
                        j(0.0, H, 0.0, -s.abduction_sign, o + 1),
                        j(0.0, 0.0, s.proximal, 1.0, o + 2),
                        j(0.0, 0.0, s.middle, 1.0, o + 3),
                        j(0.0, 0.0, s.distal, 1.0, o + 4),
                    ],
                }
            })
            .collect();
        let [a, b, c, e]: [Chain; 4] = fingers.try_into().expect("4 fingers");
        Skeleton {
            chains: [thumb, a, b, c, e],
        }
    }

    /// Forward kinematics. `dof` are the 31 values in `DOF_NAMES` order (degrees, mm).
    pub fn pose(&self, dof: &[f64; 31]) -> SkeletonPose {
        let wrist = wrist_frame(dof[25], dof[26], dof[27], [dof[28], dof[29], dof[30]]);
        let mut frames = [[Frame::IDENTITY; 6]; 5];
        for (ci, chain) in self.chains.iter().enumerate() {
            let mut f = wrist.compose(&chain.base);
            frames[ci][0] = f;
            for (k, jt) in chain.joints.iter().enumerate() {
                let theta = jt.sign * dof[jt.dof].to_radians();
                f = f.compose(&Frame::dh(theta, jt.d, jt.alpha, jt.a));
                frames[ci][k + 1] = f;
            }
        }
        let mut links = [Frame::IDENTITY; N_LINKS];
        links[0] = wrist;
        for (k, &fi) in THUMB_LINK_FRAMES.iter().enumerate() {
            links[1 + k] = frames[0][fi];
        }
        for f in 0..4 {
            for (k, &fi) in FINGER_LINK_FRAMES.iter().enumerate() {
                links[4 + 4 * f + k] = frames[1 + f][fi];
            }
        }
        let mut keypoints = [Point::zeros(); N_KEYPOINTS];
        keypoints[0] = wrist.t;
        for (k, &fi) in THUMB_KEY_FRAMES.iter().enumerate() {
            keypoints[1 + k] = frames[0][fi].t;
        }
        for f in 0..4 {
            for (k, &fi) in FINGER_KEY_FRAMES.iter().enumerate() {
                keypoints[5 + 5 * f + k] = frames[1 + f][fi].t;
            }
        }
        SkeletonPose {
            wrist,
            frames,
            links,
            keypoints,
        }
    }
}

impl Skeleton {
    /// One chain's frames [base, frame 1, …, frame 5] under `wrist` (world): forward
    /// kinematics of that chain alone, for searches that vary one finger at a time.
    pub fn chain_frames(&self, wrist: &Frame, chain: usize, dof: &[f64; 31]) -> [Frame; 6] {
        let c = &self.chains[chain];
        let mut out = [Frame::IDENTITY; 6];
        let mut f = wrist.compose(&c.base);
        out[0] = f;
        for (k, jt) in c.joints.iter().enumerate() {
            let theta = jt.sign * dof[jt.dof].to_radians();
            f = f.compose(&Frame::dh(theta, jt.d, jt.alpha, jt.a));
            out[k + 1] = f;
        }
        out
    }

    /// The keypoints of a chain (as in `KEYPOINT_NAMES`, from its CM joint to its tip) from its
    /// frames: 4 for the thumb, 5 for a finger (the rest of the array is unused).
    pub fn chain_keypoints(chain: usize, frames: &[Frame; 6]) -> ([Point; 5], usize) {
        let mut out = [Point::zeros(); 5];
        let idx: &[usize] = if chain == 0 {
            &THUMB_KEY_FRAMES
        } else {
            &FINGER_KEY_FRAMES
        };
        for (k, &fi) in idx.iter().enumerate() {
            out[k] = frames[fi].t;
        }
        (out, idx.len())
    }

    /// Index of a chain's first keypoint in `KEYPOINT_NAMES` (thumb 1, finger f 5 + 5f).
    pub fn chain_first_keypoint(chain: usize) -> usize {
        if chain == 0 {
            1
        } else {
            5 + 5 * (chain - 1)
        }
    }
}

impl SkeletonPose {
    /// The rotation axis (world) and a point on it for DH joint `k` (0..5) of chain `c`: joint k
    /// turns about the z axis of frame k (frame 0 = the base).
    pub fn joint_axis(&self, c: usize, k: usize) -> (Point, Vector3<f64>) {
        let f = &self.frames[c][k];
        (f.t, f.r.column(2).into_owned())
    }
}
