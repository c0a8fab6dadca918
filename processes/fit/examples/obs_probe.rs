// Temporary development probe (not committed): observability of each shape parameter at the true pose.
use handclay_config::hand::HandSpec;
use handclay_fit::shape::evidence::{kappa, reduce, frozen_columns, shaped_normal};
use handclay_fit::silhouette::Silhouettes;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::{self, Shape, SHAPE_NAMES, prior_sigma};
use handclay_geometry::hand::HandModel;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

fn main() {
    let rig = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    let cams = handclay_geometry::camera::rig_cameras(&rig).unwrap();
    let base = HandSpec::default_adult();
    let model = HandModel::new(base.clone());
    let sampler = PoseSampler::new(&model, Workspace::default());
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut ctx = handclay_fit::context::FitContext::new(&model);
    ctx.enable_shape(&base, Shape::default());
    let mut rng = Rng::new(3);
    let prior = prior_sigma();
    for kind in [PoseKind::Small, PoseKind::Mixed, PoseKind::Grasp, PoseKind::Extreme] {
        let mut tot = vec![0.0; 31];
        let mut nf = 0;
        while nf < 5 {
            let Some(d) = sampler.draw(kind, &mut rng) else { continue };
            let mut masks = Vec::new();
            sim.render(&model, &d.pose, &mut masks);
            if !fully_in_view(&masks, 2) { continue; }
            let sil = Silhouettes::new(&cams, &masks);
            let n = shaped_normal(&ctx, &sil, &d.pose).unwrap();
            let fr = frozen_columns(&ctx, &d.pose, &n);
            let r = reduce(&n, ctx.params.n_cols(), 0.0, &fr).unwrap();
            for j in 0..31 { tot[j] += r.h[(j,j)] * kappa() * prior[j]*prior[j]; }
            nf += 1;
        }
        println!("{}: data info / prior info per frame (diag, pose eliminated):", kind.name());
        for j in 0..31 { print!("{}={:.1} ", SHAPE_NAMES[j], tot[j]/5.0); }
        println!();
    }
}
