//! The CLI end to end on small inputs: subdivide, calibrate, sim, eval — what a user types.

use std::path::{Path, PathBuf};
use std::process::Command;

fn handclay(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_handclay"))
        .args(args)
        .output()
        .expect("runs handclay")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handclay-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures")
        .join(name)
}

#[test]
fn subdivide_split_cube_and_refuse_bad_meshes() {
    let d = tmp("subdivide");
    let out = d.join("cube8-2.obj");
    let o = handclay(&[
        "subdivide",
        fixture("cube8.obj").to_str().unwrap(),
        "2",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), 6146);
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), 6144);
    // An open mesh (one face removed) is refused with a reason, not a panic.
    let cube = std::fs::read_to_string(fixture("cube8.obj")).unwrap();
    let mut lines: Vec<&str> = cube.lines().collect();
    let last_face = lines.iter().rposition(|l| l.starts_with("f ")).unwrap();
    lines.remove(last_face);
    let open = d.join("open.obj");
    std::fs::write(&open, lines.join("\n")).unwrap();
    let o = handclay(&[
        "subdivide",
        open.to_str().unwrap(),
        "1",
        d.join("x.obj").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not closed"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn calibrate_recovers_a_shipped_camera_and_refuses_degenerate_points() {
    let d = tmp("calibrate");
    // Correspondences of the thesis4 front camera, projected by hand below.
    let mut csv = String::from("X,Y,Z,u,v\n");
    let pts = [
        [-50.0, -40.0, -30.0],
        [60.0, -30.0, 20.0],
        [10.0, 70.0, -40.0],
        [-30.0, 20.0, 50.0],
        [40.0, 50.0, 10.0],
        [-60.0, -70.0, 30.0],
        [0.0, 0.0, 0.0],
        [25.0, -45.0, -25.0],
    ];
    for w in pts {
        // Front camera: eye (400, 0, 0) looking at the origin, up z, f = 700, c = (320, 240):
        // camera x = +y_world, y = −z_world, depth = 400 − x_world.
        let depth = 400.0 - w[0];
        let u = 320.0 + 700.0 * w[1] / depth;
        let v = 240.0 + 700.0 * (-w[2]) / depth;
        csv += &format!("{},{},{},{u},{v}\n", w[0], w[1], w[2]);
    }
    let f = d.join("corr.csv");
    std::fs::write(&f, &csv).unwrap();
    let rig = d.join("my-rig.toml");
    let o = handclay(&[
        "calibrate",
        "--points",
        f.to_str().unwrap(),
        "--json",
        "--rig",
        rig.to_str().unwrap(),
        "--name",
        "front",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["rms_px"].as_f64().unwrap() < 1e-6);
    let k = &j["K"];
    assert!(
        (k[0][0].as_f64().unwrap() - 700.0).abs() < 1e-4
            && (k[1][2].as_f64().unwrap() - 240.0).abs() < 1e-4
    );
    let c = &j["centre"];
    assert!((c[0].as_f64().unwrap() - 400.0).abs() < 1e-4);
    // The same camera as the shipped rig's front camera (P up to scale).
    let front = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    let cam = handclay_geometry::camera::Camera::from_entry(&front.camera[0]).unwrap();
    let pj = &j["P"];
    let scale = cam.p[(2, 3)].abs().max(cam.p[(0, 3)].abs())
        / pj[2][3]
            .as_f64()
            .unwrap()
            .abs()
            .max(pj[0][3].as_f64().unwrap().abs());
    let sign = (cam.p[(0, 3)] / pj[0][3].as_f64().unwrap()).signum();
    for i in 0..3 {
        for k in 0..4 {
            let want = cam.p[(i, k)];
            let got = pj[i][k].as_f64().unwrap() * scale * sign;
            assert!(
                (want - got).abs() < 1e-6 * cam.p.norm(),
                "P[{i}][{k}]: {got} vs {want}"
            );
        }
    }
    // The rig file it wrote is a valid rig that `sim` accepts.
    let out = d.join("sim");
    let o = handclay(&[
        "sim",
        "--rig",
        rig.to_str().unwrap(),
        "--pose",
        "Pose-C",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("front.png").exists());
    // Five points: refused with the reason.
    let few: String = csv.lines().take(6).map(|l| format!("{l}\n")).collect();
    std::fs::write(&f, few).unwrap();
    let o = handclay(&["calibrate", "--points", f.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 6"));
}

#[test]
fn sim_writes_silhouettes_truth_and_preview() {
    let d = tmp("sim");
    let o = handclay(&[
        "sim",
        "--rig",
        "thesis4",
        "--pose",
        "Pose-H",
        "--out",
        d.to_str().unwrap(),
        "--preview",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for n in ["front", "side", "top", "front45", "preview"] {
        assert!(d.join(format!("{n}.png")).exists(), "{n}.png");
    }
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
    assert_eq!(t["dof"]["index_mp_flex"].as_f64(), Some(30.0));
    assert_eq!(t["keypoints"].as_object().unwrap().len(), 25);
    // Unknown pose and unknown rig: clear errors.
    let o = handclay(&["sim", "--pose", "Pose-Z", "--out", d.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no pose 'Pose-Z'"));
    let o = handclay(&["sim", "--rig", "nowhere.toml", "--out", d.to_str().unwrap()]);
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not a shipped rig")
    );
}

#[test]
fn eval_poses_json_has_the_documented_fields() {
    let d = tmp("eval");
    let poses = d.join("one.toml");
    std::fs::write(&poses, "[[pose]]\nname = \"bent\"\nmiddle_mp_flex = 30.0\n").unwrap();
    let o = handclay(&[
        "eval",
        "poses",
        "--poses",
        poses.to_str().unwrap(),
        "--level",
        "7",
        "--json",
        "--png",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &j["poses"][0];
    for k in [
        "pose",
        "sum_error_mm",
        "mean_joint_error_mm",
        "max_joint_error_mm",
        "max_angle_error_deg",
        "iterations",
        "carve_ms",
        "fit_ms",
    ] {
        assert!(!r[k].is_null(), "{k}");
    }
    assert!(r["mean_joint_error_mm"].as_f64().unwrap() < 4.0, "{r}");
    assert!(d.join("bent.png").exists());
}

#[test]
fn eval_random_reports_kinds_confidence_and_cases_and_refuses_bad_arguments() {
    let o = handclay(&[
        "eval",
        "random",
        "--seed",
        "5",
        "--count",
        "1",
        "--kinds",
        "small,grasp",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["cases"].as_array().unwrap().len(), 2);
    for k in ["small", "grasp"] {
        assert_eq!(j["per_kind"][k]["n"], 1, "{k}: {}", j["per_kind"][k]);
    }
    // The confidence's contract, case by case: a fit more than 8 mm off is flagged.
    for case in j["cases"].as_array().unwrap() {
        let e = case["mean_joint_error_mm"].as_f64().unwrap();
        assert!(
            e < 8.0 || case["flagged"] == true,
            "{e:.1} mm off, trusted: {case}"
        );
    }
    let c = &j["confidence"];
    let total = ["good", "middle", "wrong"]
        .iter()
        .map(|k| c[k].as_u64().unwrap())
        .sum::<u64>();
    assert_eq!(total, 2, "{c}");
    for case in j["cases"].as_array().unwrap() {
        for k in [
            "mean_joint_error_mm",
            "state",
            "fit_ms",
            "truth_dof",
            "fitted_dof",
            "observed",
        ] {
            assert!(!case[k].is_null(), "{k}: {case}");
        }
    }
    for bad in [
        vec!["eval", "random", "--kinds", "fist"],
        vec!["eval", "random", "--count", "0"],
        vec!["eval", "random", "--random-rigs", "2", "--cameras", "9-3"],
        vec!["eval", "random", "--calibration-px", "nan"],
        vec!["eval", "random", "--forearm-deg", "30..-30"],
        vec!["eval", "random", "--forearm-deg", "-30"],
        vec!["eval", "random", "--wrist-deg", "200,0,0"],
        vec!["eval", "random", "--wrist-deg", "90,0"],
        vec!["eval", "random", "--arm-known"],
        vec![
            "eval",
            "random",
            "--forearm",
            "10",
            "--arm-known",
            "--no-cut",
        ],
        vec![
            "eval",
            "random",
            "--forearm",
            "10",
            "--forearm-deg",
            "-5..5",
        ],
    ] {
        let o = handclay(&bad);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{bad:?} accepted");
        assert!(err.contains("error"), "{bad:?}: {err}");
        assert!(!err.contains("panicked"), "{bad:?}: {err}");
    }
}

/// `handclay eval random ARGS --json`, which must succeed, as JSON.
fn eval_random_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["eval", "random"];
    all.extend_from_slice(args);
    all.push("--json");
    let o = handclay(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `--realistic` turns every real-camera axis on: an arm, a hand across image borders, any
/// wrist orientation, noise and calibration error; each case says what it drew.
#[test]
fn eval_random_realistic_draws_every_axis_and_says_so() {
    let j = eval_random_json(&[
        "--seed",
        "9",
        "--count",
        "1",
        "--kinds",
        "small",
        "--realistic",
    ]);
    assert_eq!(j["partial"], true, "{}", j["partial"]);
    assert_eq!(j["noise_px"], 1);
    assert_eq!(j["calibration_px"], 0.5);
    assert_eq!(
        j["workspace"]["rotation_deg"],
        serde_json::json!([135.0, 70.0, 30.0])
    );
    assert_eq!(j["forearm_deg"]["bend"], serde_json::json!([-30.0, 30.0]));
    let case = &j["cases"][0];
    let shares: Vec<f64> = case["view_shares"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        shares.iter().any(|&s| s < 1.0),
        "not across a border: {shares:?}"
    );
    assert!(shares.iter().all(|&s| s >= 2.0 / 3.0), "{shares:?}");
    let arm = case["forearm_deg"].as_array().unwrap();
    assert!(arm[0].as_f64().unwrap().abs() <= 30.0 && arm[1].as_f64().unwrap().abs() <= 30.0);
    let e = case["mean_joint_error_mm"].as_f64().unwrap();
    assert!(
        e < 8.0 || case["flagged"] == true,
        "{e:.1} mm off, trusted: {case}"
    );
}

/// `eval random` on seed 9's four armed poses (small and mixed, arms bent ±30°), `extra` added.
fn armed_seed_9(extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "--seed",
        "9",
        "--count",
        "2",
        "--kinds",
        "small,mixed",
        "--forearm-deg",
        "-30..30",
    ];
    args.extend_from_slice(extra);
    eval_random_json(&args)
}

/// `--arm-known` is the ceiling of any arm segmentation: with the arm's own pixels given, an
/// armed hand is fitted from scratch as if no arm were there. Seed 9, four poses, arms bent
/// ±30°: 0.27–0.50 mm, all trusted; the search's tube 0.44–4.72 mm (the worst lost, one of
/// 3.42 mm trusted); uncut
/// (`--no-cut`, doing nothing) 25–78 mm, all lost.
#[test]
fn eval_random_arm_known_fits_an_armed_hand_as_if_no_arm_were_there() {
    let run = |extra: &str| -> Vec<(f64, bool)> {
        let j = armed_seed_9(&[extra]);
        j["cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["mean_joint_error_mm"].as_f64().unwrap(),
                    c["flagged"] == true,
                )
            })
            .collect()
    };
    let known = run("--arm-known");
    assert_eq!(known.len(), 4);
    for (e, flagged) in &known {
        assert!(*e < 1.5 && !flagged, "{known:?}");
    }
    let uncut = run("--no-cut");
    assert!(uncut.iter().all(|(e, f)| *e > 8.0 && *f), "{uncut:?}");
}

/// `cut_errors` says, per view, what the arm's cut got wrong against the simulator's own arm:
/// the hand's pixels it made unknown and the arm's it left for the hand to explain. Seed 9's
/// four poses (as above): the two within 2 mm have at most 0.4 % of the arm left and 2.8 % of
/// the hand taken in any view; the two 3.4–4.7 mm off have 26 % of the hand taken in one view,
/// 35 % of the arm left in another — a fit that goes wrong with the arm's pixels right would be
/// no cut's fault (`--arm-known`: all four within 1.5 mm).
#[test]
fn eval_random_says_what_the_arm_cut_got_wrong() {
    let j = armed_seed_9(&[]);
    let cases = j["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for c in cases {
        let e = c["mean_joint_error_mm"].as_f64().unwrap();
        let shares = |k: &str| -> Vec<f64> {
            c["cut_errors"][k]
                .as_array()
                .unwrap_or_else(|| panic!("no cut_errors.{k}: {c}"))
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let (taken, left) = (shares("hand_taken"), shares("arm_left"));
        assert_eq!((taken.len(), left.len()), (4, 4), "{c}");
        assert!(
            taken.iter().chain(&left).all(|v| (0.0..=1.0).contains(v)),
            "{c}"
        );
        let worst = taken.iter().chain(&left).fold(0.0f64, |a, &b| a.max(b));
        if e <= 2.0 {
            assert!(left.iter().all(|&v| v <= 0.02), "{e:.2} mm: {c}");
            assert!(taken.iter().all(|&v| v <= 0.05), "{e:.2} mm: {c}");
        } else if e > 3.0 {
            assert!(
                worst > 0.05,
                "{e:.2} mm off with the arm's pixels right: {c}"
            );
        }
    }
    // Nothing cut, nothing to compare.
    let uncut = eval_random_json(&[
        "--seed",
        "9",
        "--count",
        "1",
        "--kinds",
        "small",
        "--forearm",
        "10",
        "--no-cut",
    ]);
    assert!(uncut["cases"][0]["cut_errors"].is_null(), "{uncut}");
}

#[test]
fn eval_track_plays_a_random_motion() {
    let o = handclay(&[
        "eval", "track", "--random", "3", "--keys", "2", "--step", "40", "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["frames"].as_u64().unwrap() >= 2, "{j}");
    assert_eq!(j["lost_frames"], 0, "{}", j["per_frame"]);
    assert!(j["mean_joint_error_mm"]["median"].as_f64().unwrap() < 2.0);
}

#[test]
fn bench_carve_takes_any_scene_and_carries_the_dense_baseline() {
    let d = tmp("bench-carve");
    let o = handclay(&["sim", "--pose", "Pose-C", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = handclay(&[
        "bench",
        "carve",
        "--silhouettes",
        d.to_str().unwrap(),
        "--side",
        "256",
        "--centre",
        "-20",
        "25",
        "-30",
        "--level",
        "6,7",
        "--repeat",
        "3",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["side_mm"].as_f64(), Some(256.0));
    // Six variants per level, ours with a two-thread figure; all gave one octree (or it bails).
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12);
    assert!(rows
        .iter()
        .filter(|r| r["variant"] == "summed areas")
        .all(|r| r["two_threads_ms"].as_f64().is_some()));
    let dense = j["dense"].as_array().unwrap();
    assert_eq!(dense.len(), 2);
    for r in dense {
        assert_eq!(r["violations"].as_u64(), Some(0), "{r}");
        assert!(r["inside"].as_u64().unwrap() > 0, "{r}");
        assert!(r["dense_ms"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(dense[1]["cell_mm"].as_f64(), Some(2.0));
    // A folder without the rig's images: a clear error naming the camera.
    let o = handclay(&[
        "bench",
        "carve",
        "--silhouettes",
        "/nonexistent",
        "--level",
        "6",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("camera 'front'"));
}

#[test]
fn clay_render_draws_a_mesh_and_refuses_an_empty_one() {
    let d = tmp("clay-render");
    let png = d.join("cube.png");
    let o = handclay(&[
        "clay",
        "render",
        fixture("cube8.obj").to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    // Shaded clay (red above green above blue) covers part of each view, not all of it.
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    let clay = px.iter().filter(|p| p[0] > p[1] && p[1] > p[2]).count();
    let share = clay as f64 / px.len() as f64;
    assert!((0.02..0.6).contains(&share), "clay pixels {share}");
    let empty = d.join("empty.obj");
    std::fs::write(&empty, "# nothing\n").unwrap();
    let o = handclay(&[
        "clay",
        "render",
        empty.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no faces to render"), "{err}");
}
