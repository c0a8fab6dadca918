//! The thesis's other two ways of working in the live rig: the palm as a spatula (§6.4.3,
//! `[clay] tool = "palm"`) and the potter's wheel (§6.4.2, `[clay] wheel_deg_per_s`). Each run
//! exports its clay, which must be a valid solid that the tool changed; the wheel's turn is
//! read off the exported clay's untouched bottom and must be the recording's replayed steps
//! times the turn per step.
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use handclay_geometry::solid::Polygons;
use harness::*;
use std::process::Command;

fn run(id: &str, clay: &str, rec: Option<&std::path::Path>) -> (serde_json::Value, Polygons) {
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    let out = std::env::temp_dir().join(format!("{id}-clay.obj"));
    let _ = std::fs::remove_file(&out);
    std::fs::write(
        &cfg,
        format!("[clay]\nexport = {:?}\n{clay}\n", out.display().to_string()),
    )
    .unwrap();
    let mut args = vec!["--duration", "5", cfg.to_str().unwrap()];
    let r = rec.map(|r| r.to_str().unwrap().to_string());
    if let Some(r) = &r {
        args.extend(["--record", r.as_str()]);
    }
    // The harness exports to its own path; ours is the config's (the harness's --export wins).
    let d = json_of(spawn_rig(id, &args));
    let exported = std::env::temp_dir().join(format!("{id}-clay.obj"));
    let mesh = handclay_clay::import::read(&exported).expect("the exported clay");
    let _ = std::fs::remove_file(&cfg);
    (d, mesh)
}

/// The 4-fold orientation (degrees, 0–90) of the vertices at the clay's bottom: 45 for the
/// untouched cube (its corners' direction).
fn bottom_orientation(m: &Polygons) -> f64 {
    let zmin = m
        .positions
        .iter()
        .map(|p| p.z)
        .fold(f64::INFINITY, f64::min);
    let (mut re, mut im) = (0.0, 0.0);
    for p in m.positions.iter().filter(|p| p.z < zmin + 1.0) {
        let (r, a) = (p.x.hypot(p.y), p.y.atan2(p.x));
        re += r.powi(4) * (4.0 * a).cos();
        im += r.powi(4) * (4.0 * a).sin();
    }
    let m4 = im.atan2(re).to_degrees(); // 4θ + 180° for corners at 45° + θ
    ((m4 - 180.0) / 4.0 + 45.0).rem_euclid(90.0)
}

fn untouched_volume() -> f64 {
    let c = handclay_clay::Clay::new(handclay_clay::ClayConfig::default()).unwrap();
    c.volume()
}

#[test]
fn the_palm_and_the_wheel_sculpt_in_the_rig() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let v0 = untouched_volume();

    let id = run_id("palm");
    // The palm hangs higher than the fingertips press: the clay a little higher.
    let (d, mesh) = run(&id, "tool = \"palm\"\ncentre = [0.0, 0.0, -60.0]", None);
    let c = &d["clay_check"];
    eprintln!("palm: {c}");
    assert_eq!(c["self_intersecting_triangles"], 0, "{c}");
    assert!(c["closed"] == true && c["folded_edges"] == 0, "{c}");
    let v = handclay_geometry::solid::check(&mesh).volume;
    assert!(
        (v / v0 - 1.0).abs() > 1e-3,
        "the palm did not touch the clay: {v} vs {v0}"
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    cleanup(&id);

    let id = run_id("wheel");
    let rec = std::env::temp_dir().join(format!("{id}.mcap"));
    let (d, mesh) = run(
        &id,
        "wheel_deg_per_s = 60.0\ncentre = [0.0, 0.0, -120.0]",
        Some(&rec),
    );
    let c = &d["clay_check"];
    assert_eq!(c["self_intersecting_triangles"], 0, "{c}");
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    let rp = Command::new(handclay())
        .args(["replay", "--json"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        rp.status.success(),
        "{}",
        String::from_utf8_lossy(&rp.stderr)
    );
    let rp: serde_json::Value = serde_json::from_slice(&rp.stdout).unwrap();
    let steps = rp["clay_steps"].as_u64().unwrap();
    // 60°/s at the capture's 30 Hz: 2° a step. The recording may hold a step or two more or
    // fewer than the live clay made (poses in flight at the start and the stop: 31.00° for
    // 129 replayed steps, i.e. 128 live, in one run), so the turn must be 2° × (steps ± 2).
    let got = bottom_orientation(&mesh);
    let off = |k: i64| {
        let want = (45.0 + 2.0 * k as f64).rem_euclid(90.0);
        ((got - want + 45.0).rem_euclid(90.0) - 45.0).abs()
    };
    let best = (-2..=2)
        .map(|d| (steps as i64 + d, off(steps as i64 + d)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    eprintln!(
        "wheel: {steps} steps replayed, bottom at {got:.2}° = 45° + 2° × {} (±{:.2}°), {c}",
        best.0, best.1
    );
    assert!(steps > 20, "too few clay steps: {rp}");
    assert!(
        best.1 < 0.25,
        "the wheel turned to {got:.2}°: not 2° a step over {steps} steps"
    );
    let _ = std::fs::remove_file(&rec);
    cleanup(&id);
}
