//! A simulated forearm: what a real camera sees beside the hand. The hand model ends at the
//! wrist (thesis §3.5.3 cuts the forearm off the voxels), so tests and evaluations need a
//! forearm in the images to show that the cut works.
//!
//! An elliptic cylinder in the wrist frame, from just inside the hand's proximal end back along
//! −x for `length_mm`, widening towards the elbow. `bend_deg` tilts it about the wrist's y axis
//! (flexion), since a real wrist is rarely straight: the cut cannot assume the forearm continues
//! the hand's axis.

use crate::camera::Camera;
use crate::hand::skeleton::Frame;
use crate::hand::{HandModel, HandPose};
use crate::image::Mask;
use crate::raster::SilhouetteRenderer;
use crate::Point;
use nalgebra::{Rotation3, Vector3};

/// Segments around the cylinder and along it.
const AROUND: usize = 24;
const ALONG: usize = 6;
/// How far the forearm starts inside the hand's proximal end (mm), so the two meet without a gap.
const OVERLAP_MM: f64 = 8.0;

#[derive(Clone, Debug)]
pub struct Forearm {
    pub length_mm: f64,
    /// Half width (wrist y) and half thickness (wrist z) at the wrist and at the far end (mm).
    pub wrist_half: [f64; 2],
    pub elbow_half: [f64; 2],
    /// Flexion of the forearm relative to the hand's axis (degrees, about the wrist's y).
    pub bend_deg: f64,
    /// Deviation: the forearm turned sideways about the wrist's z (degrees).
    pub turn_deg: f64,
    /// The hand's proximal end along the wrist frame's x (mm), from the model.
    start_x: f64,
    points: Vec<Point>,
    triangles: Vec<[u32; 3]>,
}

/// The hand surface's proximal end along the wrist frame's x axis (mm): where the wrist cut lies.
pub fn proximal_end(model: &HandModel) -> f64 {
    let mut flat = model.flat_pose();
    flat.dof[25..].fill(0.0);
    model
        .pose(&flat, 1)
        .surface
        .iter()
        .map(|p| p.x)
        .fold(f64::INFINITY, f64::min)
}

impl Forearm {
    /// An adult forearm (~250 mm seen, 58 × 30 mm at the wrist) for `model`.
    pub fn adult(model: &HandModel, bend_deg: f64) -> Self {
        Forearm::adult_turned(model, bend_deg, 0.0)
    }

    /// As [`Forearm::adult`], also turned sideways by `turn_deg` (radial/ulnar deviation).
    pub fn adult_turned(model: &HandModel, bend_deg: f64, turn_deg: f64) -> Self {
        let mut f = Forearm {
            length_mm: 250.0,
            wrist_half: [29.0, 15.0],
            elbow_half: [36.0, 26.0],
            bend_deg,
            turn_deg,
            start_x: proximal_end(model),
            points: Vec::new(),
            triangles: Vec::new(),
        };
        f.build();
        f
    }

    fn build(&mut self) {
        let bend = Rotation3::from_axis_angle(&Vector3::z_axis(), self.turn_deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::y_axis(), self.bend_deg.to_radians());
        let x0 = self.start_x + OVERLAP_MM;
        let pivot = Vector3::new(self.start_x, 0.0, 0.0);
        self.points.clear();
        for k in 0..=ALONG {
            let s = k as f64 / ALONG as f64;
            let x = x0 - s * (self.length_mm + OVERLAP_MM);
            let hy = self.wrist_half[0] + s * (self.elbow_half[0] - self.wrist_half[0]);
            let hz = self.wrist_half[1] + s * (self.elbow_half[1] - self.wrist_half[1]);
            for j in 0..AROUND {
                let a = j as f64 / AROUND as f64 * std::f64::consts::TAU;
                let local = Vector3::new(x, hy * a.cos(), hz * a.sin());
                self.points.push(pivot + bend * (local - pivot));
            }
        }
        // Caps: one centre vertex each.
        let (c0, c1) = (self.points.len() as u32, self.points.len() as u32 + 1);
        self.points
            .push(pivot + bend * (Vector3::new(x0, 0.0, 0.0) - pivot));
        self.points.push(
            pivot + bend * (Vector3::new(x0 - self.length_mm - OVERLAP_MM, 0.0, 0.0) - pivot),
        );
        self.triangles.clear();
        let at = |k: usize, j: usize| (k * AROUND + j % AROUND) as u32;
        for k in 0..ALONG {
            for j in 0..AROUND {
                // Outward: the ring runs counter-clockwise seen from +x, the axis goes −x.
                let (a, b, c, d) = (at(k, j), at(k, j + 1), at(k + 1, j + 1), at(k + 1, j));
                self.triangles.push([a, c, b]);
                self.triangles.push([a, d, c]);
            }
        }
        for j in 0..AROUND {
            self.triangles.push([c0, at(0, j), at(0, j + 1)]);
            self.triangles.push([c1, at(ALONG, j + 1), at(ALONG, j)]);
        }
    }

    /// The forearm's surface in world coordinates for the hand's `pose`, and its triangles.
    pub fn surface(&self, model: &HandModel, pose: &HandPose) -> (Vec<Point>, &[[u32; 3]]) {
        let wrist: Frame = model.skeleton.pose(&pose.dof).wrist;
        (
            self.points.iter().map(|p| wrist.apply(p)).collect(),
            &self.triangles,
        )
    }

    /// Adds the forearm's silhouette to each camera's mask (masks as the simulator rendered
    /// them, one per camera).
    pub fn render_into(
        &self,
        model: &HandModel,
        pose: &HandPose,
        cameras: &[Camera],
        masks: &mut [Mask],
    ) {
        let (points, triangles) = self.surface(model, pose);
        let mut renderer = SilhouetteRenderer::default();
        let mut arm = Mask::new(0, 0);
        for (cam, mask) in cameras.iter().zip(masks.iter_mut()) {
            renderer.render(cam, &points, triangles, &mut arm);
            for (m, a) in mask.data.iter_mut().zip(&arm.data) {
                *m |= *a;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forearm_is_a_closed_outward_surface_behind_the_wrist() {
        let model = HandModel::default_adult();
        let f = Forearm::adult(&model, 0.0);
        let mut flat = model.flat_pose();
        flat.dof[25..].fill(0.0);
        let (pts, tris) = f.surface(&model, &flat);
        // Signed volume by the divergence theorem: positive for an outward surface, close to
        // the elliptic frustum's.
        let v: f64 = tris
            .iter()
            .map(|t| {
                let (a, b, c) = (pts[t[0] as usize], pts[t[1] as usize], pts[t[2] as usize]);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        let l = f.length_mm + OVERLAP_MM;
        let (a0, a1): (f64, f64) = (29.0 * 15.0, 36.0 * 26.0);
        let frustum = std::f64::consts::PI * l / 3.0 * (a0 + a1 + (a0 * a1).sqrt());
        assert!(v > 0.9 * frustum && v < 1.0 * frustum, "{v} vs {frustum}");
        let hand_end = proximal_end(&model);
        assert!(pts.iter().all(|p| p.x <= hand_end + OVERLAP_MM + 1e-9));
        // Same orientation convention as the hand's skin (QuadMesh::volume > 0 when outward).
        assert!(model.surface_mesh(&model.pose(&flat, 1)).volume() > 0.0);
    }

    #[test]
    fn forearm_adds_to_the_silhouettes_behind_the_hand() {
        let model = HandModel::default_adult();
        let rig = crate::rigs::shipped()
            .into_iter()
            .find(|r| r.name == "thesis4")
            .expect("thesis4 shipped");
        let cams = crate::camera::rig_cameras(&rig).expect("thesis4 cameras");
        let pose = model.flat_pose();
        let mut sim = crate::sim::SimRig::new(&model, cams.clone(), 1);
        let mut masks = Vec::new();
        sim.render(&model, &pose, &mut masks);
        let hand: Vec<usize> = masks
            .iter()
            .map(|m| m.data.iter().filter(|&&v| v != 0).count())
            .collect();
        Forearm::adult(&model, 10.0).render_into(&model, &pose, &cams, &mut masks);
        for (m, h) in masks.iter().zip(&hand) {
            let with = m.data.iter().filter(|&&v| v != 0).count();
            // Seen along the arm from the front camera it hides mostly behind the hand.
            assert!(with > h + h / 10, "{with} vs {h}");
        }
    }

    #[test]
    fn bend_tilts_the_far_end_towards_the_palm_side() {
        let model = HandModel::default_adult();
        let mut flat = model.flat_pose();
        flat.dof[25..].fill(0.0);
        let straight = Forearm::adult(&model, 0.0);
        let bent = Forearm::adult(&model, 20.0);
        let far = |f: &Forearm| f.surface(&model, &flat).0.last().copied().unwrap();
        let (s, b) = (far(&straight), far(&bent));
        assert!((s.z).abs() < 1e-9);
        assert!((b.z.abs() - 250.0 * 20f64.to_radians().sin()).abs() < 1e-6);
    }
}
