//! Times the forearm cut on an armed random pose through thesis4 (level 8) — the hull's and
//! the arm's tube's (the search's) — beside the carve of the same views in the same run:
//! `cargo run --release -p handclay-carve --example cut_timing`.
use handclay_carve::forearm::{cut, cut_with, ArmPixels, WristPlane, POSE_MARGIN_MM};
use handclay_carve::{CarveConfig, Carver};
use handclay_config::rig::RigFile;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::forearm::Forearm;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::HandModel;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::SimRig;
use std::time::Instant;

fn main() {
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named("thesis4").unwrap()).unwrap();
    let sampler = PoseSampler::new(&model, Workspace::default());
    let pose = sampler
        .draw(PoseKind::Grasp, &mut Rng::new(3))
        .unwrap()
        .pose;
    let mut masks = Vec::new();
    SimRig::new(&model, cams.clone(), 2).render(&model, &pose, &mut masks);
    Forearm::adult(&model, 10.0).render_into(&model, &pose, &cams, &mut masks);
    let mut carver = Carver::new(
        &cams,
        CarveConfig {
            level: 8,
            ..CarveConfig::default()
        },
    )
    .unwrap();
    let octree = carver.carve(&masks).unwrap();
    let plane = WristPlane::of_pose(&model, &pose, POSE_MARGIN_MM).unwrap();
    let mut t = Vec::new();
    let mut tc = Vec::new();
    let mut tt = Vec::new();
    let mut tube_fitted = false;
    let mut removed = 0;
    let mut known_px = 0;
    for _ in 0..30 {
        let a = Instant::now();
        let _ = carver.carve(&masks).unwrap();
        tc.push(a.elapsed().as_secs_f64() * 1e3);
        let a = Instant::now();
        let c = cut(&octree, &cams, &plane, &masks);
        t.push(a.elapsed().as_secs_f64() * 1e3);
        removed = c.stats.unknown_px;
        let a = Instant::now();
        let ct = cut_with(&octree, &cams, &plane, &masks, ArmPixels::Tube);
        tt.push(a.elapsed().as_secs_f64() * 1e3);
        tube_fitted = ct.tube.is_some();
        known_px = c
            .known
            .iter()
            .map(|m| m.data.iter().filter(|&&v| v != 0).count())
            .sum::<usize>();
    }
    t.sort_by(f64::total_cmp);
    tc.sort_by(f64::total_cmp);
    tt.sort_by(f64::total_cmp);
    println!(
        "leaves {}, cut median {:.2} ms, carve median {:.2} ms (cut / carve {:.2}), unknown {removed} px, known {known_px} px",
        octree.leaves.len(),
        t[t.len() / 2],
        tc[tc.len() / 2],
        t[t.len() / 2] / tc[tc.len() / 2]
    );
    println!(
        "the arm's tube (fitted: {tube_fitted}): median {:.2} ms (tube / carve {:.2}, tube / hull cut {:.2})",
        tt[tt.len() / 2],
        tt[tt.len() / 2] / tc[tc.len() / 2],
        tt[tt.len() / 2] / t[t.len() / 2]
    );
}
