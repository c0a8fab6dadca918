//! Experiment: fingers found given the true wrist.
use handclay_config::rig::RigFile;
use handclay_fit::context::FitContext;
use handclay_fit::fingers::FingerSearch;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::silhouette_cost::{Settings, SilhouetteCost};
use handclay_fit::solver::{solve, Objective};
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
        .unwrap_or(7);
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named(&rig).unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let sampler = PoseSampler::new(&model, Workspace::default());
    let ctx = FitContext::new(&model);
    let mut masks = Vec::new();
    let (mut e_base, mut e_new) = (Vec::new(), Vec::new());
    for kind in [
        PoseKind::Small,
        PoseKind::Grasp,
        PoseKind::Mixed,
        PoseKind::Extreme,
    ] {
        for i in 0..8 {
            let mut rng = Rng::fork(seed, (kind as u64) << 32 | i);
            let truth = sampler.draw(kind, &mut rng).unwrap().pose;
            sim.render(&model, &truth, &mut masks);
            let sil = Silhouettes::new(&cams, &masks);
            let mut start = model.flat_pose();
            start.dof[25..].copy_from_slice(&truth.dof[25..]);
            let rot: f64 = std::env::var("ROT")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0);
            let tr: f64 = std::env::var("TR")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0);
            if rot > 0.0 || tr > 0.0 {
                // Turn the wrist by `rot` degrees about a random axis through the hand's centre,
                // and move it by `tr` mm in a random direction.
                let mut r2 = Rng::fork(seed ^ 77, (kind as u64) << 32 | i);
                let axis = nalgebra::Vector3::new(r2.gauss(), r2.gauss(), r2.gauss()).normalize();
                let dir = nalgebra::Vector3::new(r2.gauss(), r2.gauss(), r2.gauss()).normalize();
                let w = handclay_geometry::hand::skeleton::wrist_frame(
                    truth.dof[25],
                    truth.dof[26],
                    truth.dof[27],
                    [truth.dof[28], truth.dof[29], truth.dof[30]],
                );
                let rr = nalgebra::Rotation3::new(axis * rot.to_radians());
                let c = w.apply(
                    &(sampler.centre
                        - nalgebra::Vector3::new(
                            model.flat_pose().dof[28],
                            model.flat_pose().dof[29],
                            model.flat_pose().dof[30],
                        )),
                );
                let nr = rr.matrix() * w.r;
                let nt = c + rr * (w.t - c) + dir * tr;
                let (a, b, cc) = nalgebra::Rotation3::from_matrix_unchecked(nr).euler_angles();
                start.dof[25] = a.to_degrees();
                start.dof[26] = b.to_degrees();
                start.dof[27] = cc.to_degrees();
                start.dof[28] = nt.x;
                start.dof[29] = nt.y;
                start.dof[30] = nt.z;
            }
            // Baseline: LM from the flat fingers.
            let mut c = SilhouetteCost::new(&ctx, &sil, Settings::COARSE, &start);
            let (p, _) = solve(&ctx, &mut c, &start, true, 40);
            let mut f = SilhouetteCost::new(&ctx, &sil, Settings::FINE, &p);
            let (p, _) = solve(&ctx, &mut f, &p, true, 40);
            let eb = err(&model, &p, &truth);
            // Finger search, then LM.
            let t = Instant::now();
            let fs = FingerSearch::new(&ctx, &sil, false);
            let reps: usize = std::env::var("REPS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(1);
            let mut choices = fs.choose(&start, 6, 3);
            for _ in 1..reps {
                choices = fs.choose(&start, 6, 3);
            }
            let ts = t.elapsed().as_secs_f64() * 1e3;
            let mut best = (f64::MAX, start);
            for ch in &choices {
                let mut c = SilhouetteCost::new(&ctx, &sil, Settings::COARSE, &ch.pose);
                let (p, _) = solve(&ctx, &mut c, &ch.pose, true, 40);
                let mut f = SilhouetteCost::new(&ctx, &sil, Settings::FINE, &p);
                let (p, _) = solve(&ctx, &mut f, &p, true, 40);
                let cost = f.evaluate(&p, false).cost;
                if cost < best.0 {
                    best = (cost, p);
                }
            }
            let en = err(&model, &best.1, &truth);
            let (tx, to) = fs.explain(&truth);
            let (bx, bo) = fs.explain(&best.1);
            if std::env::var("DEBUGPNG").is_ok() {
                let (bits, _) = fs.explain_bits(&truth);
                for (v, view) in sil.views.iter().enumerate() {
                    let mut img = handclay_geometry::image::Rgb::from_mask(
                        &masks[v],
                        [200, 200, 200],
                        [0, 0, 0],
                    );
                    for (k, s) in view.grid.iter().enumerate() {
                        let b = fs.offset(v) + k;
                        let on = bits.0[b / 64] >> (b % 64) & 1 == 1;
                        img.dot((s.x, s.y), 1, if on { [0, 180, 0] } else { [230, 0, 0] });
                    }
                    img.write_png(std::path::Path::new(&format!(
                        "/tmp/hc/dbg-{:?}-{i}-v{v}.png",
                        kind
                    )))
                    .unwrap();
                }
            }
            println!("   truth explains {tx:.3} outside {to:.2?}; result explains {bx:.3} outside {bo:.2?}");
            let ec = choices
                .first()
                .map(|c| err(&model, &c.pose, &truth))
                .unwrap_or(f64::NAN);
            println!("{:?} {i}: base {eb:.2} | choice {ec:.2} → {en:.2} mm  (search {ts:.1} ms, score {:.3})", kind, choices.first().map(|c| c.score).unwrap_or(0.0));
            e_base.push(eb);
            e_new.push(en);
        }
    }
    e_base.sort_by(|a, b| a.total_cmp(b));
    e_new.sort_by(|a, b| a.total_cmp(b));
    let n = e_base.len();
    println!(
        "median base {:.2} p90 {:.2} | new {:.2} p90 {:.2}",
        e_base[n / 2],
        e_base[n * 9 / 10],
        e_new[n / 2],
        e_new[n * 9 / 10]
    );
}
