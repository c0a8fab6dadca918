//! The thesis's other two ways of working in the live rig: the palm as a spatula (§6.4.3,
//! `[clay] tool = "palm"`) and the potter's wheel (§6.4.2, `[clay] wheel_deg_per_s`). Each run
//! exports its clay, which must be a valid solid that the tool changed; the wheel's turn is
//! read off the exported clay's untouched bottom and must be the live clay's journaled steps
//! times the turn per step (and the recording's replay steps as many, within the ends).
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use handclay_clay::{ClayKind, Workpiece};
use handclay_geometry::solid::Polygons;
use harness::*;
use std::process::Command;

fn run(id: &str, clay: &str, rec: Option<&std::path::Path>) -> (serde_json::Value, Polygons) {
    run_killing_clay(id, clay, rec, None)
}

/// `run`, the clay process killed (SIGKILL) `kill_after` into the run, for the supervisor to
/// restart.
fn run_killing_clay(
    id: &str,
    clay: &str,
    rec: Option<&std::path::Path>,
    kill_after: Option<std::time::Duration>,
) -> (serde_json::Value, Polygons) {
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    let out = std::env::temp_dir().join(format!("{id}-clay.obj"));
    let _ = std::fs::remove_file(&out);
    std::fs::write(
        &cfg,
        format!("[clay]\nexport = {:?}\n{clay}\n", out.display().to_string()),
    )
    .unwrap();
    let mut args = vec!["--duration", "5", "--keep-logs", cfg.to_str().unwrap()];
    let r = rec.map(|r| r.to_str().unwrap().to_string());
    if let Some(r) = &r {
        args.extend(["--record", r.as_str()]);
    }
    // The harness exports to its own path; ours is the config's (the harness's --export wins).
    let child = spawn_rig(id, &args);
    if let Some(after) = kill_after {
        std::thread::sleep(after);
        let pid = stage_child(child.id(), "clay").expect("a clay process");
        // SAFETY: kill on the supervisor's live child.
        assert_eq!(unsafe { libc::kill(pid as i32, libc::SIGKILL) }, 0);
    }
    let d = json_of(child);
    let exported = std::env::temp_dir().join(format!("{id}-clay.obj"));
    let mesh = handclay_clay::import::read(&exported).expect("the exported clay");
    let _ = std::fs::remove_file(&cfg);
    (d, mesh)
}

/// `handclay replay --json REC [--out OUT]`: its report.
fn replay(rec: &std::path::Path, out: Option<&std::path::Path>) -> serde_json::Value {
    let mut c = Command::new(handclay());
    c.args(["replay", "--json"]);
    if let Some(o) = out {
        c.arg("--out").arg(o);
    }
    let rp = c.arg(rec).output().unwrap();
    assert!(
        rp.status.success(),
        "{}",
        String::from_utf8_lossy(&rp.stderr)
    );
    serde_json::from_slice(&rp.stdout).unwrap()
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

/// The steps the live clay journaled (its run folder is kept with `--keep-logs`).
fn live_steps(id: &str, kind: ClayKind) -> Vec<handclay_clay::journal::Step> {
    let dir = std::env::temp_dir()
        .join(format!("handclay-{id}"))
        .join("clay");
    let mut clay = Workpiece::new(kind, handclay_clay::ClayConfig::default()).unwrap();
    let mut steps = Vec::new();
    handclay_clay::journal::Journal::open(&dir, &mut clay, |_, s| {
        steps.push(s.clone());
        Ok(())
    })
    .expect("the live clay's journal");
    steps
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
    let rp = replay(&rec, None);
    let replayed = rp["clay_steps"].as_u64().unwrap();
    // The live clay's steps, from its journal (kept with --keep-logs).
    let live = live_steps(&id, ClayKind::Surface);
    let turned: f64 = live.iter().map(|s| s.wheel_deg).sum();
    let want = (45.0 + turned).rem_euclid(90.0);
    let got = bottom_orientation(&mesh);
    let off = ((got - want + 45.0).rem_euclid(90.0) - 45.0).abs();
    eprintln!(
        "wheel: {} live steps turning {turned:.2}° ({replayed} replayed), bottom at {got:.2}° \
         (45° + the turn: {want:.2}°), {c}",
        live.len()
    );
    assert!(live.len() > 20, "too few clay steps: {}", live.len());
    assert!(
        live.iter().all(|s| (s.wheel_deg - 2.0).abs() < 1e-9),
        "60°/s at 30 Hz is 2° a step"
    );
    assert!(
        off < 0.25,
        "the wheel turned to {got:.2}°: not 2° a step over {} steps",
        live.len()
    );
    // The replay steps between the poses each recorded surface names, and must match it.
    let clay = &rp["clay"];
    assert!(
        clay["compared"] == true && clay["different"] == 0,
        "the replayed clay: {clay}"
    );
    assert_eq!(clay["identical"].as_u64(), Some(replayed), "{clay}");
    assert_eq!(
        replayed,
        live.len() as u64,
        "replayed steps against live ones"
    );
    let _ = std::fs::remove_file(&rec);
    cleanup(&id);
}

/// The tool and the wheel changed while the rig runs (`handclay clay set`): the clay takes
/// them from its next step on, every clay message says which it stepped with, and a replay of
/// the recording steps the same poses the same way.
#[test]
fn the_tool_and_the_wheel_change_while_the_rig_runs() {
    use handclay_ipc_types::{clay_tool, ClaySettingsMsg, ClaySurfaceHeader};
    use handclay_recorder::{native, reader, topics};
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("set");
    let rec = std::env::temp_dir().join(format!("{id}.mcap"));
    let child = spawn_rig(
        &id,
        &[
            "--duration",
            "6",
            "--keep-logs",
            "--record",
            rec.to_str().unwrap(),
        ],
    );
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let set = Command::new(handclay())
        .args([
            "clay", "set", "--rig-id", &id, "--tool", "palm", "--wheel", "60",
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&set.stdout).to_string();
    assert!(
        set.status.success(),
        "{said} {}",
        String::from_utf8_lossy(&set.stderr)
    );
    assert!(
        said.contains("palm") && said.contains("v2") && said.contains("from pose"),
        "not acknowledged: {said}"
    );
    let d = json_of(child);
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    let log = std::fs::read_to_string(
        std::env::temp_dir()
            .join(format!("handclay-{id}"))
            .join("clay.log"),
    )
    .unwrap_or_default();
    assert!(
        log.contains("clay settings v2: tool palm, wheel 60°/s"),
        "clay log: {log}"
    );
    // The recording keeps each settings version with the first pose the clay stepped with it.
    let r = reader::read_file(&rec).unwrap();
    let kept: Vec<ClaySettingsMsg> = r
        .topic(topics::CLAY_SETTINGS)
        .map(|m| native::read::<ClaySettingsMsg>(&m.data, "settings").unwrap())
        .collect();
    eprintln!("recorded clay settings: {kept:?}");
    let v2 = kept
        .iter()
        .find(|m| m.version == 2 && m.applied == 1)
        .expect("settings v2 recorded as applied");
    assert_eq!((v2.tool, v2.wheel_deg_per_s), (clay_tool::PALM, 60.0));
    let from = v2.from_sequence;
    let poses = r.topic(topics::POSE).count() as u64;
    assert!(
        from > 10 && from + 10 < poses,
        "switched at pose {from} of {poses}"
    );
    // The replay: every pose as recorded, and each clay step with the settings of its pose.
    let out = std::env::temp_dir().join(format!("{id}-replay.mcap"));
    let rp = replay(&rec, Some(&out));
    assert_eq!(rp["different"], 0, "{rp}");
    let clay = &rp["clay"];
    assert!(
        clay["compared"] == true && clay["different"] == 0 && clay["identical"].as_u64() > Some(20),
        "the replayed clay: {clay}"
    );
    let replayed: Vec<ClaySurfaceHeader> = reader::read_file(&out)
        .unwrap()
        .topic(topics::CLAY_SURFACE)
        .map(|m| {
            native::split::<ClaySurfaceHeader>(&m.data, "clay")
                .unwrap()
                .0
        })
        .collect();
    // 60°/s at the capture's 30 Hz: 2° a step, with the palm.
    let (mut before, mut after) = (0, 0);
    for h in &replayed {
        if h.sequence >= from {
            assert_eq!(
                (h.tool, h.wheel_deg),
                (clay_tool::PALM, 2.0),
                "pose {}",
                h.sequence
            );
            after += 1;
        } else {
            assert_eq!(
                (h.tool, h.wheel_deg),
                (clay_tool::FINGERS, 0.0),
                "pose {}",
                h.sequence
            );
            before += 1;
        }
    }
    eprintln!("replayed clay steps: {before} with the fingers, then {after} with the palm at 2° a step (from pose {from})");
    assert!(before >= 5 && after >= 5, "{before} / {after}");
    for f in [&rec, &out] {
        let _ = std::fs::remove_file(f);
    }
    cleanup(&id);
}

/// The volumetric clay in the live rig (`[clay] kind = "volume"`): the default scripted motion
/// sculpts it, its export is a valid solid whose volume an independent reader finds within
/// ±2 % of the untouched clay's (the surface clay of the same run drifts, README), the
/// recording carries its steps and its surface now and then, the clay process killed mid-run
/// resumes from its journal, and a replay of the recording steps it to the same grid at every
/// step, before the kill and after.
#[test]
fn the_volume_clay_sculpts_in_the_rig_and_replays_identically() {
    use handclay_ipc_types::{ClaySurfaceHeader, CLAY_TRIANGLE_SOUP};
    use handclay_recorder::{native, reader, topics};
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let untouched = handclay_clay::volume::VolumeClay::new(handclay_clay::ClayConfig::default())
        .unwrap()
        .mesh();
    let v0 = untouched.volume();
    let id = run_id("volume");
    let rec = std::env::temp_dir().join(format!("{id}.mcap"));
    let out = std::env::temp_dir().join(format!("{id}-replay.mcap"));
    let (d, mesh) = run_killing_clay(
        &id,
        "kind = \"volume\"",
        Some(&rec),
        Some(std::time::Duration::from_millis(3000)),
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert_eq!(d["processes"]["clay"]["restarts"], 1, "{}", d["processes"]);
    let resumed = d["clay_resumed"].as_array().unwrap();
    eprintln!("volume clay: {resumed:?}");
    assert!(
        resumed.len() == 1 && resumed[0].as_str().unwrap().contains("journaled steps"),
        "{resumed:?}"
    );
    let c = &d["clay_check"];
    eprintln!("volume clay: {c}");
    assert!(
        c["closed"] == true && c["oriented"] == true && c["non_manifold_edges"] == 0,
        "{c}"
    );
    assert_eq!(c["self_intersecting_triangles"], 0, "{c}");
    let v = handclay_geometry::solid::check(&mesh).volume;
    // The steps the live clay made, before the kill and after (its journal holds only those
    // since the restarted clay's snapshot): the last recorded step's number.
    let r = reader::read_file(&rec).unwrap();
    let heads: Vec<ClaySurfaceHeader> = r
        .topic(topics::CLAY_STEPS)
        .map(|m| {
            native::split::<ClaySurfaceHeader>(&m.data, "clay")
                .unwrap()
                .0
        })
        .collect();
    let steps = heads.iter().map(|h| h.step).max().unwrap_or(0) as u64;
    eprintln!(
        "volume clay: {steps} live steps, {} triangles exported ({} untouched), volume {v:.0} mm³ ({:+.3} % of {v0:.0})",
        mesh.faces.len(),
        untouched.triangles.len(),
        100.0 * (v / v0 - 1.0)
    );
    assert!(steps > 20, "too few clay steps: {steps}");
    assert!(
        mesh.faces.len() != untouched.triangles.len(),
        "the rig did not change the clay's surface"
    );
    assert!(
        (v / v0 - 1.0).abs() < 0.02,
        "volume {v} against {v0} untouched"
    );
    // Every step recorded (the surfaces themselves are not, by default: the steps' headers
    // say how many vertices went out with each, triangles three vertices each).
    let shown = heads.iter().filter(|h| h.vertices > 0).count();
    assert!(
        heads
            .iter()
            .all(|h| h.topology_version == CLAY_TRIANGLE_SOUP && h.vertices % 3 == 0),
        "a volume clay surface that is not triangles"
    );
    eprintln!(
        "{shown} of {} clay messages carried a surface ({} steps cut the clay)",
        heads.len(),
        heads.iter().filter(|h| h.moved > 0).count()
    );
    assert!(
        shown >= 3 && shown < heads.len(),
        "{shown} of {} clay messages carried a surface",
        heads.len()
    );
    assert!(r.topic(topics::CLAY).count() >= 3, "Foxglove's /clay");
    let rp = replay(&rec, Some(&out));
    let clay = &rp["clay"];
    eprintln!("replayed volume clay: {clay}");
    assert!(
        clay["compared"] == true && clay["different"] == 0,
        "the replayed clay: {clay}"
    );
    assert_eq!(clay["identical"].as_u64(), Some(steps), "{clay}");
    // The replay's own recording shows the clay as the live one did, now and then.
    let shown = reader::read_file(&out).unwrap().topic(topics::CLAY).count();
    assert!(shown >= 3, "the replay's /clay: {shown} messages");
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(&rec);
    cleanup(&id);
}
