use handclay_config::rig::RigFile;
use handclay_fit::context::FitContext;
use handclay_fit::fingers::FingerSearch;
use handclay_fit::silhouette::Silhouettes;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::{finger_dof, HandModel};
use handclay_geometry::sim::SimRig;

fn main() {
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named("thesis4").unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut truth = model.flat_pose();
    truth.dof[finger_dof(1, 2)] = 30.0;
    let mut masks = Vec::new();
    sim.render(&model, &truth, &mut masks);
    let sil = Silhouettes::new(&cams, &masks);
    let ctx = FitContext::new(&model);
    let fs = FingerSearch::new(&ctx, &sil, false);
    let start = model.flat_pose();
    for ch in fs.choose(&start, 6, 3) {
        println!("score {:.3} explained {}", ch.score, ch.explained);
        for f in 0..4 {
            println!(
                "  finger {f}: abd {:.0} mp {:.0} pip {:.0}",
                ch.pose.dof[finger_dof(f, 1)],
                ch.pose.dof[finger_dof(f, 2)],
                ch.pose.dof[finger_dof(f, 3)]
            );
        }
        println!("  thumb {:?}", &ch.pose.dof[0..5]);
    }
    println!("truth explains {:?}", fs.explain(&truth));
}
