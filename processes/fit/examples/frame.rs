//! Profile: one tracking frame's parts.
use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::rig::RigFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Observation};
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
    let mut carver = Carver::new(
        &cams,
        CarveConfig {
            level: 8,
            ..CarveConfig::default()
        },
    )
    .unwrap();
    let sampler = PoseSampler::new(&model, Workspace::default());
    let opts = FitOptions {
        coarse_iterations: 0,
        fine_iterations: 6,
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, opts).unwrap();
    let mut masks = Vec::new();
    let mut rng = Rng::new(9);
    let truth = sampler.draw(PoseKind::Mixed, &mut rng).unwrap().pose;
    let mut start = truth;
    for d in 0..25 {
        start.dof[d] += 4.0;
    }
    start.clamp(&model.ranges);
    sim.render(&model, &truth, &mut masks);
    let mut vm = VoxelModel::new(carver.carve(&masks).unwrap()).unwrap();
    vm.build_field(16);
    let field = CarvedField::new(&vm);
    let n = 50;
    let time = |label: &str, f: &mut dyn FnMut()| {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        println!(
            "{label}: {:.3} ms",
            t.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    };
    if std::env::var("LOOPS").is_ok() {
        let sil = Silhouettes::new(&cams, &masks);
        let loops: usize = std::env::var("LOOPS").unwrap().parse().unwrap();
        for _ in 0..loops {
            let _ = fitter.fit_silhouettes(&sil, &start, &start);
        }
        return;
    }
    time("silhouettes", &mut || {
        let _ = Silhouettes::new(&cams, &masks);
    });
    let sil = Silhouettes::new(&cams, &masks);
    let obs = Observation {
        field: &field,
        silhouettes: Some(&sil),
    };
    time("fit (local, 0+6)", &mut || {
        let _ = fitter.fit(&obs, &start).unwrap();
    });
    time("lm only", &mut || {
        let _ = fitter.fit_silhouettes(&sil, &start, &start);
    });
    let vf = Fitter::new(
        &model,
        FitOptions {
            method: handclay_fit::Method::Lm,
            coarse_iterations: 0,
            fine_iterations: 0,
            ..FitOptions::default()
        },
    )
    .unwrap();
    time("fit with 0 iterations (judge + finish)", &mut || {
        let _ = vf.fit(&obs, &truth).unwrap();
    });
    time("agreement", &mut || {
        let _ = handclay_fit::judge::agreement(&fitter.ctx, &sil, &truth);
    });
    {
        use handclay_fit::silhouette_cost::{Settings, SilhouetteCost};
        for off in [2.0, 4.0, 8.0, 15.0] {
            let mut st = truth;
            for d in 0..25 {
                st.dof[d] += off;
            }
            st.dof[28] += off / 4.0;
            st.clamp(&model.ranges);
            let mut c = SilhouetteCost::new(&fitter.ctx, &sil, Settings::FINE, &st);
            let (p, it) = handclay_fit::solver::solve(&fitter.ctx, &mut c, &st, true, 6);
            let kt = model.skeleton.pose(&truth.dof).keypoints;
            let kp = model.skeleton.pose(&p.dof).keypoints;
            let e: f64 = kt
                .iter()
                .zip(kp.iter())
                .map(|(a, b)| (a - b).norm())
                .sum::<f64>()
                / 25.0;
            println!(
                "from {off}° off: {it} steps, {} evaluations, error {e:.2} mm",
                c.evaluations
            );
        }
    }
    if let Ok(w) = std::env::var("WHAT") {
        let t = Instant::now();
        let loops: usize = std::env::var("LOOPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(usize::MAX);
        let mut done = 0;
        while t.elapsed().as_secs_f64() < 5.0 && done < loops {
            done += 1;
            match w.as_str() {
                "agreement" => {
                    let _ = handclay_fit::judge::agreement(&fitter.ctx, &sil, &truth);
                }
                "sil" => {
                    let _ = Silhouettes::new(&cams, &masks);
                }
                _ => {
                    let _ = fitter.fit_silhouettes(&sil, &start, &start);
                }
            }
        }
    }
}
#[allow(dead_code)]
fn x() {}

pub fn evals_probe() {}
pub fn _x() {}
