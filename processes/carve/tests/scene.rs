//! Test scenes: silhouettes of the simulated hand through shipped rigs.

#![allow(dead_code)]

use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::sim::SimRig;
use nalgebra::Vector3;

pub fn cameras(rig: &str) -> Vec<Camera> {
    rig_cameras(&RigFile::load_or_named(rig).unwrap()).unwrap()
}

/// Silhouettes of `pose` ("flat" or a thesis pose), the hand moved by `offset` mm.
pub fn masks(cams: &[Camera], pose: &str, offset: [f64; 3]) -> Vec<Mask> {
    let model = HandModel::default_adult();
    let mut p: HandPose = if pose == "flat" {
        model.flat_pose()
    } else {
        let f = PoseFile::thesis();
        HandPose::from_entry(&model.spec, f.get(pose).unwrap(), true)
    };
    let _ = &mut p;
    // Move the cameras the other way instead of the hand: same silhouettes.
    let moved: Vec<Camera> = cams
        .iter()
        .map(|c| {
            let mut c = c.clone();
            let t = Vector3::from(offset);
            let col = c.p.fixed_view::<3, 3>(0, 0) * t;
            for r in 0..3 {
                c.p[(r, 3)] += col[r];
            }
            c
        })
        .collect();
    let mut sim = SimRig::new(&model, moved, 2);
    let mut out = Vec::new();
    sim.render(&model, &p, &mut out);
    out
}
