//! `handclay sim` a pose, then `handclay fit` it from the files: the fitted keypoints against
//! sim's truth.json, from silhouettes, from camera images, from a start file, over a sequence;
//! and bad input refused with a message (or judged lost), never a panic.

mod command;

use command::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Mean and largest keypoint error (mm) a fit must stay within. Measured (level 7, thesis4):
/// 0.2–0.45 mm mean and ≤ 1.1 mm max from silhouettes and from images.
const MEAN_MM: f64 = 1.5;
const MAX_MM: f64 = 4.0;

/// Octree level of every fit here: the fit reads the silhouettes, so 7 is as accurate as 8
/// (README, `eval sweep`) and a little faster.
const LEVEL: &str = "7";

fn tmp(name: &str) -> PathBuf {
    temp_folder("fit-files", name)
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `handclay fit --json` with `args`, at the tests' level.
fn fit(args: &[&str]) -> Value {
    let mut all = vec!["fit", "--json", "--level", LEVEL];
    all.extend_from_slice(args);
    serde_json::from_str(&ok(&all)).unwrap()
}

/// (mean, max) keypoint error (mm) of a fit against a truth.json, every keypoint of the truth
/// present in the fit under the same name.
fn keypoint_errors(truth: &Value, fitted: &Value) -> (f64, f64) {
    let t = truth["keypoints"].as_object().unwrap();
    let f = fitted["keypoints"].as_object().unwrap();
    assert_eq!(
        t.keys().collect::<Vec<_>>(),
        f.keys().collect::<Vec<_>>(),
        "keypoint names"
    );
    let e: Vec<f64> = t
        .iter()
        .map(|(k, p)| {
            let (p, q) = (p.as_array().unwrap(), f[k].as_array().unwrap());
            assert_eq!(q.len(), 3, "{k}");
            (0..3)
                .map(|i| (p[i].as_f64().unwrap() - q[i].as_f64().unwrap()).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    (
        e.iter().sum::<f64>() / e.len() as f64,
        e.iter().cloned().fold(0.0, f64::max),
    )
}

/// A trusted fit within `MEAN_MM` / `MAX_MM` of the truth, every chain observed.
fn assert_close(case: &str, truth: &Value, fitted: &Value) {
    let (mean, max) = keypoint_errors(truth, fitted);
    eprintln!(
        "{case}: keypoint error mean {mean:.3} mm, max {max:.3} mm, fit {:.1} ms, stage {}",
        fitted["fit_ms"].as_f64().unwrap(),
        fitted["stage"]
    );
    assert_eq!(fitted["state"], "trusted", "{case}: {fitted}");
    assert!(fitted["lost_reason"].is_null(), "{case}");
    assert!(mean < MEAN_MM && max < MAX_MM, "{case}: {mean} / {max} mm");
    let dof_names = |v: &Value| {
        v["dof"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(dof_names(truth), dof_names(fitted), "{case}: DOF names");
    let observed = fitted["observed"].as_object().unwrap();
    assert_eq!(observed.len(), 5, "{case}");
    assert!(observed.values().all(|v| v == true), "{case}: {observed:?}");
}

/// A grey 0/255 PNG of `w`×`h` filled with `v`.
fn write_grey(p: &Path, w: u32, h: u32, v: u8) {
    let f = std::io::BufWriter::new(std::fs::File::create(p).unwrap());
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()
        .unwrap()
        .write_image_data(&vec![v; (w * h) as usize])
        .unwrap();
}

const CAMERAS: [&str; 4] = ["front", "side", "top", "front45"];

#[test]
fn a_thesis_pose_is_fitted_from_its_silhouettes_with_no_start() {
    let d = tmp("thesis");
    ok(&["sim", "--pose", "Pose-H", "--out", s(&d)]);
    let png = d.join("fit.png");
    let fitted = fit(&["--silhouettes", s(&d), "--png", s(&png)]);
    assert_close(
        "Pose-H, silhouettes",
        &read_json(&d.join("truth.json")),
        &fitted,
    );
    assert_eq!(fitted["start"], "search");
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    // The readable summary says the same.
    let text = ok(&["fit", "--silhouettes", s(&d), "--level", LEVEL]);
    assert!(text.contains(": trusted (rig thesis4, 4 cameras"), "{text}");
    assert!(
        text.contains("observed: thumb, index, middle, ring, little"),
        "{text}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_random_pose_drawn_from_a_fixed_seed_is_fitted_with_no_start() {
    let d = tmp("random");
    // The project's own sampler draws the pose (in view, collision-free): `eval random` with
    // seed 7 gives its truth; a local fit from it is cheap.
    let drawn: Value = serde_json::from_str(&ok(&[
        "eval", "random", "--seed", "7", "--count", "1", "--kinds", "mixed", "--start", "truth",
        "--level", LEVEL, "--json",
    ]))
    .unwrap();
    let dof = drawn["cases"][0]["truth_dof"].as_object().unwrap();
    let mut toml = String::from("[[pose]]\nname = \"random\"\n");
    for (k, v) in dof {
        toml += &format!("{k} = {:?}\n", v.as_f64().unwrap());
    }
    let poses = d.join("random.toml");
    std::fs::write(&poses, toml).unwrap();
    ok(&[
        "sim",
        "--poses",
        s(&poses),
        "--pose",
        "random",
        "--out",
        s(&d),
    ]);
    let truth = read_json(&d.join("truth.json"));
    // Far from the open hand: the wrist turned, fingers bent.
    assert!(
        truth["dof"]["wrist_ry"].as_f64().unwrap().abs() > 20.0,
        "{truth}"
    );
    assert_close(
        "random seed 7, silhouettes",
        &truth,
        &fit(&["--silhouettes", s(&d)]),
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn camera_images_are_segmented_then_fitted() {
    let d = tmp("images");
    ok(&["sim", "--pose", "Pose-H", "--images", "--out", s(&d)]);
    let (img, bg) = (d.join("images"), d.join("background"));
    let fitted = fit(&["--images", s(&img), "--background", s(&bg)]);
    assert_close("Pose-H, images", &read_json(&d.join("truth.json")), &fitted);
    assert!(fitted["segment_ms"].as_f64().unwrap() > 0.0);
    // Segmentation flags are `segment`'s: a chroma key on a textured wall keys nothing out,
    // so the silhouettes are whole views, judged lost rather than fitted.
    let keyed = fit(&["--images", s(&img), "--chroma-key", "40,75,190"]);
    assert_eq!(keyed["state"], "lost", "{keyed}");
    // No background and no key: refused, naming what is missing.
    let err = fails(&["fit", "--images", s(&img)]);
    assert!(err.contains("--background or --chroma-key"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_start_file_is_fitted_from_locally() {
    let d = tmp("start");
    ok(&["sim", "--pose", "Pose-C", "--out", s(&d)]);
    let truth = read_json(&d.join("truth.json"));
    let sil = s(&d);
    let from_truth = fit(&["--silhouettes", sil, "--start", s(&d.join("truth.json"))]);
    assert_close("Pose-C, --start truth.json", &truth, &from_truth);
    // A local fit from a start that is trusted needs no search.
    assert_eq!(from_truth["stage"], "local");
    assert_eq!(from_truth["start"], "file");
    // A previous fit's output is a start file too.
    let previous = d.join("previous.json");
    std::fs::write(
        &previous,
        serde_json::to_string_pretty(&from_truth).unwrap(),
    )
    .unwrap();
    let again = fit(&["--silhouettes", sil, "--start", s(&previous)]);
    assert_close("Pose-C, --start previous fit", &truth, &again);
    assert_eq!(again["stage"], "local");
    // And the project's pose TOML, picking a pose by name.
    let thesis = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/poses/thesis.toml");
    let toml_args = [
        "--silhouettes",
        sil,
        "--start",
        s(&thesis),
        "--start-pose",
        "Pose-C",
    ];
    assert_close("Pose-C, --start thesis.toml", &truth, &fit(&toml_args));
    let err = fails(&["fit", "--silhouettes", sil, "--start", s(&thesis)]);
    assert!(err.contains("--start-pose NAME"), "{err}");
    // The thesis's initial pose: the flat hand placed on the voxels.
    let flat = fit(&["--silhouettes", sil, "--start", "flat"]);
    assert_close("Pose-C, --start flat", &truth, &flat);
    assert_eq!(flat["start"], "flat");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_sequence_of_frame_folders_is_tracked_frame_to_frame() {
    let d = tmp("sequence");
    // A short motion from Pose-H: the index curls, the middle and little open, the hand turns
    // a little; each frame rendered by `sim` into its numbered folder. (Fingers held straight
    // together are not used: side by side, the silhouettes cannot tell their flexions apart.)
    let mut motion = String::new();
    for k in 0..4 {
        let x = f64::from(k);
        motion += &format!(
            "[[pose]]\nname = \"f{k}\"\nindex_mp_flex = {:?}\nindex_pip = {:?}\n\
             middle_mp_flex = 30.0\nmiddle_pip = {:?}\nring_mp_flex = 30.0\nring_pip = 30.0\n\
             little_mp_flex = {:?}\nlittle_pip = 35.0\nwrist_rz = {:?}\nwrist_ry = {:?}\n",
            30.0 + 6.0 * x,
            20.0 + 4.0 * x,
            25.0 - 3.0 * x,
            30.0 - 4.0 * x,
            3.0 * x,
            -2.0 * x
        );
    }
    let poses = d.join("motion.toml");
    std::fs::write(&poses, motion).unwrap();
    let frames = d.join("frames");
    for k in 0..4 {
        let out = frames.join(format!("{k:04}"));
        ok(&[
            "sim",
            "--poses",
            s(&poses),
            "--pose",
            &format!("f{k}"),
            "--out",
            s(&out),
        ]);
    }
    let out = ok(&[
        "fit",
        "--sequence",
        "--silhouettes",
        s(&frames),
        "--level",
        LEVEL,
        "--json",
    ]);
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4, "{out}");
    for (k, line) in lines.iter().enumerate() {
        let name = format!("{k:04}");
        assert_eq!(line["frame"], name.as_str());
        let truth = read_json(&frames.join(&name).join("truth.json"));
        assert_close(&format!("sequence frame {name}"), &truth, line);
    }
    // The first frame is searched for; the others follow from the one before.
    assert_eq!(lines[0]["stage"], "search");
    for line in &lines[1..] {
        assert_eq!(line["stage"], "local", "{line}");
    }
    // A frame of JSON Lines starts another fit.
    let jsonl = d.join("track.jsonl");
    std::fs::write(&jsonl, &out).unwrap();
    let third = fit(&[
        "--silhouettes",
        s(&frames.join("0002")),
        "--start",
        s(&jsonl),
        "--start-pose",
        "0002",
    ]);
    assert_close(
        "frame 0002 from its own fit",
        &read_json(&frames.join("0002/truth.json")),
        &third,
    );
    // A folder without frame folders is refused.
    let err = fails(&[
        "fit",
        "--sequence",
        "--silhouettes",
        s(&frames.join("0000")),
    ]);
    assert!(err.contains("no frame folders"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_folders_and_images_are_refused_naming_them() {
    let d = tmp("bad");
    ok(&["sim", "--pose", "Pose-B", "--out", s(&d)]);
    let missing = d.join("nope");
    let err = fails(&["fit", "--silhouettes", s(&missing)]);
    assert!(
        err.contains(&format!(
            "--silhouettes {}: no such folder",
            missing.display()
        )),
        "{err}"
    );
    let err = fails(&["fit", "--images", s(&missing), "--background", s(&d)]);
    assert!(err.contains("no such folder"), "{err}");
    // A camera's image missing.
    let gone = tmp("bad-missing");
    for c in CAMERAS.iter().filter(|c| **c != "top") {
        std::fs::copy(d.join(format!("{c}.png")), gone.join(format!("{c}.png"))).unwrap();
    }
    let err = fails(&["fit", "--silhouettes", s(&gone)]);
    assert!(
        err.contains("camera 'top'") && err.contains("top.png"),
        "{err}"
    );
    // An image not its camera's size.
    write_grey(&gone.join("top.png"), 320, 240, 0);
    let err = fails(&["fit", "--silhouettes", s(&gone)]);
    assert!(
        err.contains("top.png") && err.contains("320x240") && err.contains("expected 640x480"),
        "{err}"
    );
    // Not a rig.
    let err = fails(&["fit", "--silhouettes", s(&d), "--rig", "no-such-rig"]);
    assert!(err.contains("no-such-rig"), "{err}");
    std::fs::remove_dir_all(&gone).unwrap();
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn silhouettes_with_no_hand_in_them_are_judged_lost_not_refused() {
    let d = tmp("lost");
    let frame = |v: &[u8; 4]| {
        for (c, v) in CAMERAS.iter().zip(v) {
            write_grey(&d.join(format!("{c}.png")), 640, 480, *v);
        }
        fit(&["--silhouettes", s(&d)])
    };
    for (values, reason) in [
        ([0, 0, 0, 0], "empty_model"),
        ([0, 0, 255, 0], "out_of_view"),
        ([255, 255, 255, 255], "whole_view"),
    ] {
        let r = frame(&values);
        assert_eq!(r["state"], "lost", "{values:?}: {r}");
        assert_eq!(r["lost_reason"], reason, "{values:?}: {r}");
        assert!(r["lost_detail"].as_str().unwrap().starts_with("lost: "));
        assert!(r["observed"]
            .as_object()
            .unwrap()
            .values()
            .all(|v| v == false));
    }
    // The summary says it too, and exits 0: nothing seen is an answer, not a failure.
    for c in CAMERAS {
        write_grey(&d.join(format!("{c}.png")), 640, 480, 0);
    }
    let text = ok(&["fit", "--silhouettes", s(&d), "--level", LEVEL]);
    assert!(text.contains("lost: nothing seen"), "{text}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_start_file_with_a_nan_is_refused_naming_the_key() {
    let d = tmp("nan");
    ok(&["sim", "--pose", "Pose-B", "--out", s(&d)]);
    let truth = std::fs::read_to_string(d.join("truth.json")).unwrap();
    let start = d.join("start.json");
    let refused = |text: &str, key: &str| {
        std::fs::write(&start, text).unwrap();
        let err = fails(&["fit", "--silhouettes", s(&d), "--start", s(&start)]);
        assert!(err.contains(key) && err.contains(s(&start)), "{err}");
        err
    };
    // A NaN as Python's json writes it, and as serde_json writes it (null).
    let v: Value = serde_json::from_str(&truth).unwrap();
    let pip = v["dof"]["ring_pip"].to_string();
    let nan = truth.replacen(&format!("\"ring_pip\": {pip}"), "\"ring_pip\": NaN", 1);
    assert_ne!(nan, truth);
    let err = refused(&nan, "\"ring_pip\"");
    assert!(err.contains("NaN is not a number"), "{err}");
    refused(
        &truth.replacen(&format!("\"ring_pip\": {pip}"), "\"ring_pip\": null", 1),
        "ring_pip",
    );
    refused(
        &truth.replacen("\"ring_pip\"", "\"ring_pipe\"", 1),
        "ring_pipe",
    );
    refused("{\"keypoints\": {}}", "no \"dof\"");
    let toml = d.join("start.toml");
    std::fs::write(&toml, "[[pose]]\nname = \"bad\"\nindex_pip = nan\n").unwrap();
    let err = fails(&["fit", "--silhouettes", s(&d), "--start", s(&toml)]);
    assert!(err.contains("index_pip"), "{err}");
    // Out of its range: named by the hand file's joint.
    std::fs::write(&toml, "[[pose]]\nname = \"bad\"\nindex_pip = 300.0\n").unwrap();
    let err = fails(&["fit", "--silhouettes", s(&d), "--start", s(&toml)]);
    assert!(err.contains("index_pip = 300"), "{err}");
    let err = fails(&[
        "fit",
        "--silhouettes",
        s(&d),
        "--start",
        s(&d.join("none.json")),
    ]);
    assert!(err.contains("none.json"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_seen_forearm_is_cut_at_the_wrist_then_the_hand_fitted() {
    let d = tmp("forearm");
    // A bent forearm leaving the images, in the silhouettes and the camera images alike.
    ok(&[
        "sim",
        "--pose",
        "Pose-H",
        "--forearm",
        "12",
        "--images",
        "--out",
        s(&d),
    ]);
    let truth = read_json(&d.join("truth.json"));
    assert_eq!(truth["forearm_bend_deg"], 12.0);
    // Seen here: 2.2 mm mean / 8.2 mm max from silhouettes, 2.0 / 8.3 from images (level 8; with
    // the second cut 12 mm into the palm 1.0 / 4.1 and 1.7 / 3.5, but worse on random draws:
    // README, "The forearm"). The arm is what limits it.
    let (limit_mean, limit_max) = (3.5, 12.0);
    let (images, background) = (d.join("images"), d.join("background"));
    for (case, case_args) in [
        ("silhouettes", vec!["--silhouettes", s(&d)]),
        (
            "images",
            vec!["--images", s(&images), "--background", s(&background)],
        ),
    ] {
        // Level 8: the cut is made in the voxels, and level 7's 4 mm cells left a trusted fit
        // 10 mm off at one fingertip.
        let mut args = vec!["fit", "--json", "--level", "8"];
        args.extend(case_args);
        let fitted: Value = serde_json::from_str(&ok(&args)).unwrap();
        let (mean, max) = keypoint_errors(&truth, &fitted);
        eprintln!("Pose-H with a forearm, {case}: mean {mean:.2} mm, max {max:.2} mm");
        assert_eq!(fitted["state"], "trusted", "{case}: {fitted}");
        assert!(
            mean < limit_mean && max < limit_max,
            "{case}: {mean:.2} / {max:.2} mm"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// Another person's hand with the forearm in view is not trusted for the shipped model: the
/// shape test runs on frames whose only unknown is the cut-off arm, with the palm's length held
/// (the cut leaves a sliver of arm that reads as a longer palm). Fingers 12 % longer, Pose-H,
/// the arm bent 20°: fitted 4.5 mm off, and trusted before the test ran on armed frames.
#[test]
fn another_hand_with_its_forearm_in_view_is_not_trusted_for_the_shipped_model() {
    let d = tmp("forearm-other-hand");
    let hand =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/hands/long-fingers.toml");
    ok(&[
        "sim",
        "--hand",
        s(&hand),
        "--pose",
        "Pose-H",
        "--forearm",
        "20",
        "--out",
        s(&d),
    ]);
    let fitted: Value = serde_json::from_str(&ok(&[
        "fit",
        "--json",
        "--level",
        "8",
        "--silhouettes",
        s(&d),
    ]))
    .unwrap();
    let (mean, _) = keypoint_errors(&read_json(&d.join("truth.json")), &fitted);
    eprintln!(
        "long fingers, Pose-H, arm 20°: {mean:.2} mm, {}: {}",
        fitted["state"], fitted["lost_reason"]
    );
    assert!(
        mean > 3.0,
        "the shipped hand fitted another hand {mean:.2} mm off: the case tests nothing"
    );
    assert_eq!(fitted["state"], "lost", "{fitted}");
    assert_eq!(fitted["lost_reason"], "model_mismatch", "{fitted}");
    std::fs::remove_dir_all(&d).unwrap();
}
