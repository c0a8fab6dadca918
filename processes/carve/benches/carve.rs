//! Criterion: carving 4 × 640×480 silhouettes of Pose-H (thesis4) at levels 6–9, the maps +
//! tables variant and maps only, plus silhouette preparation and the distance field.

use criterion::{criterion_group, criterion_main, Criterion};
use handclay_carve::{CarveConfig, Carver, Octree, Variant, VoxelModel};
use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::sim::SimRig;

fn carve(c: &mut Criterion) {
    let cams = rig_cameras(&RigFile::load_or_named("thesis4").unwrap()).unwrap();
    let model = HandModel::default_adult();
    let pose = HandPose::from_entry(&model.spec, PoseFile::thesis().get("Pose-H").unwrap(), true);
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut masks = Vec::new();
    sim.render(&model, &pose, &mut masks);
    let mut g = c.benchmark_group("carve");
    for level in [6u8, 7, 8, 9] {
        for v in [Variant::MapsTables, Variant::Maps] {
            let cfg = CarveConfig {
                level,
                variant: v,
                ..Default::default()
            };
            let mut carver = Carver::new(&cams, cfg).unwrap();
            carver.set_silhouettes(&masks).unwrap();
            let mut o = Octree::default();
            g.bench_function(format!("L{level} {}", v.name()), |b| {
                b.iter(|| carver.carve_into(&mut o).unwrap())
            });
        }
    }
    let mut carver = Carver::new(&cams, CarveConfig::default()).unwrap();
    g.bench_function("half distance maps, 4 views", |b| {
        b.iter(|| carver.set_silhouettes(&masks).unwrap())
    });
    let o = carver.carve(&masks).unwrap();
    let mut vm = VoxelModel::new(o).unwrap();
    g.bench_function("L8 distance field, band 16", |b| {
        b.iter(|| vm.build_field(16))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = carve
}
criterion_main!(benches);
