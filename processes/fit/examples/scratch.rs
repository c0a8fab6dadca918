//! Profile: the from-scratch search on random poses.
use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::rig::RigFile;
use handclay_fit::context::FitContext;
use handclay_fit::search::{search, SearchBudget};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::SimRig;
use std::time::Instant;

fn err(model: &HandModel, a: &HandPose, b: &HandPose) -> f64 {
    let ka = model.skeleton.pose(&a.dof).keypoints;
    let kb = model.skeleton.pose(&b.dof).keypoints;
    ka.iter()
        .zip(kb.iter())
        .map(|(p, q)| (p - q).norm())
        .sum::<f64>()
        / 25.0
}

fn main() {
    let rig = std::env::args().nth(1).unwrap_or("thesis4".into());
    let seed: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(3);
    let n: u64 = std::env::args()
        .nth(3)
        .map(|s| s.parse().unwrap())
        .unwrap_or(4);
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named(&rig).unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut carver = Carver::new(
        &cams,
        CarveConfig {
            level: 8,
            ..CarveConfig::default()
        },
    )
    .unwrap();
    let sampler = PoseSampler::new(&model, Workspace::default());
    let ctx = FitContext::new(&model);
    let mut masks = Vec::new();
    let mut times = Vec::new();
    let mut errs = Vec::new();
    for kind in [
        PoseKind::Small,
        PoseKind::Grasp,
        PoseKind::Mixed,
        PoseKind::Extreme,
    ] {
        for i in 0..n {
            let mut rng = Rng::fork(seed, (kind as u64) << 32 | i);
            let truth = sampler.draw(kind, &mut rng).unwrap().pose;
            sim.render(&model, &truth, &mut masks);
            let oct = carver.carve(&masks).unwrap();
            let mut vm = VoxelModel::new(oct).unwrap();
            vm.build_field(16);
            let field = CarvedField::new(&vm);
            let t = Instant::now();
            let sil = Silhouettes::new(&cams, &masks);
            let f = search(&ctx, &field, &sil, &SearchBudget::default()).unwrap();
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let e = err(&model, &f.pose, &truth);
            println!("{kind:?} {i}: {e:.2} mm, {ms:.1} ms");
            times.push(ms);
            errs.push(e);
        }
    }
    times.sort_by(|a, b| a.total_cmp(b));
    errs.sort_by(|a, b| a.total_cmp(b));
    println!(
        "median {:.1} ms, error median {:.2} mm",
        times[times.len() / 2],
        errs[errs.len() / 2]
    );
}
