use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_fit::voxels::CarvedField;
use handclay_fit::VoxelField;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::sim::SimRig;
fn main() {
    let rig = std::env::args().nth(1).unwrap_or("poly8".into());
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named(&rig).unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut masks = Vec::new();
    let truth = HandPose::from_entry(&model.spec, PoseFile::thesis().get("Pose-C").unwrap(), true);
    let posed = sim.render(&model, &truth, &mut masks).clone();
    let mut carver = Carver::new(&cams, CarveConfig::default()).unwrap();
    let oct = carver.carve(&masks).unwrap();
    let mut v = VoxelModel::new(oct).unwrap();
    v.build_field(16);
    println!("lo {:?} dims {:?} counts {:?}", v.lo, v.dims, v.counts());
    let f = CarvedField::new(&v);
    println!("samples {}", f.inner_samples().len());
    let (mut nin, mut dsum, mut out) = (0, 0.0, 0);
    for p in &posed.surface {
        let (d, _) = f.inner(p);
        if d > 0.0 { nin += 1; dsum += d; }
        if f.outer(p).0 > 0.0 { out += 1; }
    }
    println!("surface points inside inner: {nin} (mean depth {:.2}), outside outer: {out} of {}", dsum / nin.max(1) as f64, posed.surface.len());
    let c = posed.surface.iter().sum::<handclay_geometry::Point>() / posed.surface.len() as f64;
    println!("surface centroid {:?}, inner centroid {:?}", c, f.inner_centroid());
}
