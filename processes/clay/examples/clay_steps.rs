//! Times either clay's steps on the shipped sequences, each step repeated on a copy of the clay
//! before it and the fastest repeat kept (interference only ever adds): a figure that holds
//! still on a shared machine.
//! `KIND=surface|volume MODE=fingers|palm|wheel cargo run --release -p handclay-clay --example clay_steps [REPEATS]`
//! (both kinds and all modes by default).
use handclay_clay::sequence::Sequence;
use handclay_clay::{ClayConfig, ClayKind, Workpiece};
use handclay_geometry::hand::HandModel;
use std::time::Instant;

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let model = HandModel::default_adult();
    let only_mode = std::env::var("MODE").ok();
    let only_kind = std::env::var("KIND").ok();
    for kind in [ClayKind::Surface, ClayKind::Volume] {
        if only_kind.as_deref().is_some_and(|k| k != kind.name()) {
            continue;
        }
        for mode in ["fingers", "palm", "wheel"] {
            if only_mode.as_deref().is_some_and(|m| m != mode) {
                continue;
            }
            let cfg = ClayConfig::default();
            let seq = Sequence::shipped(mode).unwrap();
            let (_, tools) = seq.tool_poses(&model, Some(300), &cfg.tools).unwrap();
            let mut clay = Workpiece::new(kind, cfg).unwrap();
            clay.set_wheel_deg_per_step(seq.wheel_deg_per_step);
            let mut best = Vec::new();
            for i in 1..tools.len() {
                let mut fastest = f64::INFINITY;
                let mut next = None;
                for _ in 0..reps {
                    let mut c = clay.clone();
                    let t = Instant::now();
                    let changed = c.step(&tools[i - 1], &tools[i]).unwrap();
                    fastest = fastest.min(t.elapsed().as_secs_f64() * 1e3);
                    next = Some((c, changed));
                }
                let (c, changed) = next.unwrap();
                clay = c;
                if changed > 0 {
                    best.push(fastest);
                }
            }
            best.sort_by(f64::total_cmp);
            if best.is_empty() {
                println!("{} {mode}: no step touched the clay", kind.name());
                continue;
            }
            // The volume clay's grid fingerprint: the same clay to the last bit across builds.
            // The surface clay's: an FNV-1a hash of its data points' bits.
            let print = match (clay.volume_clay(), clay.surface_clay()) {
                (Some(v), _) => format!(" (fingerprint {:016x})", v.fingerprint()),
                (None, Some(s)) => {
                    let bits = s
                        .surface
                        .data
                        .iter()
                        .flat_map(|p| p.iter().map(|c| c.to_bits()));
                    let hash = bits.fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                        (h ^ b).wrapping_mul(0x0100_0000_01b3)
                    });
                    format!(" (fingerprint {hash:016x})")
                }
                _ => String::new(),
            };
            println!(
                "{} {mode}: {} steps touching, median of fastest {:.3} ms, p90 {:.3}, volume {:.1} mm3{print}",
                kind.name(),
                best.len(),
                best[best.len() / 2],
                best[best.len() * 9 / 10],
                clay.volume(),
            );
        }
    }
}
