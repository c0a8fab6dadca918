use handclay_config::rig::RigFile;
use handclay_fit::context::FitContext;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::silhouette_cost::{Settings, SilhouetteCost};
use handclay_fit::solver::Objective;
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::HandModel;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::SimRig;
use std::time::Instant;

fn main() {
    let rig = std::env::args().nth(1).unwrap_or("thesis4".into());
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named(&rig).unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let sampler = PoseSampler::new(&model, Workspace::HOME);
    let mut rng = Rng::new(5);
    let truth = sampler.draw(PoseKind::Mixed, &mut rng).unwrap().pose;
    let mut masks = Vec::new();
    sim.render(&model, &truth, &mut masks);
    let t = Instant::now();
    let n = if std::env::var("PREP").is_ok() {
        2000
    } else {
        20
    };
    for _ in 0..n {
        let _ = Silhouettes::new(&cams, &masks);
    }
    println!(
        "silhouettes prep {:.3} ms",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    let sil = Silhouettes::new(&cams, &masks);
    let ctx = FitContext::new(&model);
    let mut start = truth;
    for d in 0..25 {
        start.dof[d] += 8.0;
    }
    start.clamp(&model.ranges);
    if let Ok(k) = std::env::var("LOOP") {
        let st = if k == "coarse" {
            Settings::COARSE
        } else {
            Settings::FINE
        };
        let mut c = SilhouetteCost::new(&ctx, &sil, st, &truth);
        let t = Instant::now();
        for _ in 0..2000 {
            c.evaluate(&truth, true);
        }
        println!("{k}: {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / 2000.0);

        return;
    }
    for (name, st, from) in [
        ("fine", Settings::FINE, truth),
        ("coarse", Settings::COARSE, truth),
        ("fine", Settings::FINE, start),
        ("coarse", Settings::COARSE, start),
    ] {
        let mut c = SilhouetteCost::new(&ctx, &sil, st, &from);
        let t = Instant::now();
        let (p, it) = handclay_fit::solver::solve(&ctx, &mut c, &from, true, 60);
        let kt = model.skeleton.pose(&truth.dof).keypoints;
        let kp = model.skeleton.pose(&p.dof).keypoints;
        let e: f64 = kt
            .iter()
            .zip(kp.iter())
            .map(|(a, b)| (a - b).norm())
            .sum::<f64>()
            / 25.0;
        println!(
            "solve {name}: {:.2} ms, {it} steps, {} evaluations, error {e:.3} mm",
            t.elapsed().as_secs_f64() * 1e3,
            c.evaluations
        );
    }
    for (name, st) in [("fine", Settings::FINE), ("coarse", Settings::COARSE)] {
        let mut c = SilhouetteCost::new(&ctx, &sil, st, &start);
        for (label, p) in [("truth", truth), ("off", start)] {
            for jac in [false, true] {
                let t = Instant::now();
                let mut cost = 0.0;
                for _ in 0..n {
                    cost = c.evaluate(&p, jac).cost;
                }
                println!(
                    "{name} {label} jac={jac}: {:.3} ms, cost {cost:.2} {:?}",
                    t.elapsed().as_secs_f64() * 1e3 / n as f64,
                    c.view_stats()
                );
            }
        }
    }
}

#[allow(dead_code)]
fn unused() {}
