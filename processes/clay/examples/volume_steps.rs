//! Times the volumetric clay's steps on the shipped sequences, each step repeated on a copy of
//! the clay before it and the fastest repeat kept (interference only ever adds): a figure that
//! holds still on a shared machine. `cargo run --release -p handclay-clay --example volume_steps`
use handclay_clay::sequence::Sequence;
use handclay_clay::volume::VolumeClay;
use handclay_clay::ClayConfig;
use handclay_geometry::hand::HandModel;
use std::time::Instant;

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let model = HandModel::default_adult();
    let only = std::env::var("MODE").ok();
    for mode in ["fingers", "palm", "wheel"] {
        if only.as_deref().is_some_and(|m| m != mode) {
            continue;
        }
        let cfg = ClayConfig::default();
        let seq = Sequence::shipped(mode).unwrap();
        let (_, tools) = seq.tool_poses(&model, Some(300), &cfg.tools).unwrap();
        let mut clay = VolumeClay::new(cfg).unwrap();
        clay.wheel_deg_per_step = seq.wheel_deg_per_step;
        let mut best = Vec::new();
        for i in 1..tools.len() {
            let mut fastest = f64::INFINITY;
            let mut next = None;
            for _ in 0..reps {
                let mut c = clay.clone();
                let t = Instant::now();
                let rep = c.step(&tools[i - 1], &tools[i]).unwrap();
                fastest = fastest.min(t.elapsed().as_secs_f64() * 1e3);
                next = Some((c, rep.points_cut));
            }
            let (c, moved) = next.unwrap();
            clay = c;
            if moved > 0 {
                best.push(fastest);
            }
        }
        best.sort_by(f64::total_cmp);
        println!(
            "{mode}: {} steps touching, median of fastest {:.3} ms, p90 {:.3}, volume {:.1} mm3 (fingerprint {:016x})",
            best.len(),
            best[best.len() / 2],
            best[best.len() * 9 / 10],
            clay.volume(),
            clay.fingerprint()
        );
    }
}
