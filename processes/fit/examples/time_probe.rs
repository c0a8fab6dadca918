// Temporary development probe (not committed): what the shape's pieces cost.
use handclay_config::hand::HandSpec;
use handclay_fit::shape::evidence::{evidence, ShapeBelief};
use handclay_fit::shape::joint::context_at;
use handclay_fit::silhouette::Silhouettes;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::Shape;
use handclay_geometry::hand::HandModel;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};
use std::time::Instant;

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
    let mut sils = Vec::new(); let mut poses = Vec::new();
    while sils.len() < 20 {
        let Some(d) = sampler.draw(PoseKind::Mixed, &mut rng) else { continue };
        let mut masks = Vec::new();
        sim.render(&model, &d.pose, &mut masks);
        if !fully_in_view(&masks, 2) { continue; }
        sils.push(Silhouettes::new(&cams, &masks)); poses.push(d.pose);
    }
    let b = ShapeBelief::prior();
    rayon::ThreadPoolBuilder::new().num_threads(1).build_global().unwrap();
    if std::env::var_os("ONLY_EVIDENCE").is_some() {
        for _ in 0..50 { for (s, p) in sils.iter().zip(&poses) { let _ = evidence(&ctx, s, p, &b); } }
        return;
    }
    for _ in 0..2 {
        let t = Instant::now();
        for (s, p) in sils.iter().zip(&poses) { let _ = evidence(&ctx, s, p, &b); }
        println!("evidence {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / 20.0);
        let t = Instant::now();
        for (s, p) in sils.iter().zip(&poses) {
            use handclay_fit::solver::Objective;
            let mut c = handclay_fit::silhouette_cost::SilhouetteCost::new(&ctx, s, handclay_fit::silhouette_cost::Settings::FINE, p);
            let _ = c.evaluate(p, true);
        }
        println!("fine evaluation {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / 20.0);
        let t = Instant::now();
        for _ in 0..5 { let _ = context_at(&ctx, &Shape::default()); }
        println!("context_at {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / 5.0);
        let t = Instant::now();
        for _ in 0..5 { let _ = model.with_spec(base.clone()); }
        println!("with_spec {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / 5.0);
        let t = Instant::now();
        for _ in 0..5 { let _ = handclay_geometry::hand::shape::ShapeBasis::new(&base, &Shape::default()); }
        println!("basis {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / 5.0);
    }
}
