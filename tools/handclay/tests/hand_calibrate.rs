//! `handclay hand calibrate` as a user runs it: `handclay sim` frames of a 12 % smaller hand
//! (tests/fixtures/hands/smaller12.toml), the calibration written as a hand file, and that
//! file read back by `handclay fit --hand`; bad input refused with a message, never a panic.

mod command;

use command::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/hands")
        .join(name)
}

/// The thesis's poses whose fingers do not pass through each other, and the open hand.
const POSES: [&str; 7] = [
    "flat", "Pose-B", "Pose-C", "Pose-D", "Pose-F", "Pose-G", "Pose-H",
];

fn frames_of(hand: &Path, dir: &Path) -> Vec<PathBuf> {
    frames_with(hand, dir, &[])
}

/// As `frames_of`, with `sim`'s extra flags (e.g. a forearm).
fn frames_with(hand: &Path, dir: &Path, extra: &[&str]) -> Vec<PathBuf> {
    POSES
        .iter()
        .map(|p| {
            let out = dir.join(p);
            let mut a = vec!["sim", "--hand", s(hand), "--pose", p, "--out", s(&out)];
            a.extend_from_slice(extra);
            ok(&a);
            out
        })
        .collect()
}

fn dimension<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["dimensions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["name"] == name)
        .unwrap()
}

/// Mean keypoint error (mm) of a `fit --json` against a sim truth.json.
fn error(truth: &Path, fitted: &Value) -> f64 {
    let t: Value = serde_json::from_str(&std::fs::read_to_string(truth).unwrap()).unwrap();
    let (t, f) = (
        t["keypoints"].as_object().unwrap(),
        fitted["keypoints"].as_object().unwrap(),
    );
    let e: Vec<f64> = t
        .iter()
        .map(|(k, p)| {
            (0..3)
                .map(|i| (p[i].as_f64().unwrap() - f[k][i].as_f64().unwrap()).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    e.iter().sum::<f64>() / e.len() as f64
}

/// Seven frames of a 12 % smaller hand: the scale comes back within 1 % (the shipped hand is
/// 12 % off), the file reads back through `--hand`, and a frame fitted with it is trusted and
/// under a millimetre where the shipped hand's fit is judged lost.
#[test]
fn a_smaller_hand_calibrated_from_files_reads_back_through_hand() {
    let dir = temp_folder("hand-calibrate", "smaller");
    let frames = frames_of(&fixture("smaller12.toml"), &dir);
    let out = dir.join("mine.toml");
    let mut args = vec!["hand", "calibrate", "--json", "--out", s(&out)];
    args.extend(frames.iter().map(|p| s(p)));
    let doc: Value = serde_json::from_str(&ok(&args)).unwrap();
    let dims = doc["dimensions"].as_array().unwrap();
    let scale = dims.iter().find(|d| d["name"] == "scale").unwrap();
    let got = scale["value"].as_f64().unwrap();
    eprintln!(
        "scale {got:.4} ± {:.4}; not constrained: {}; {:.1} s",
        scale["sigma"].as_f64().unwrap(),
        doc["not_constrained"],
        doc["ms"].as_f64().unwrap() / 1e3
    );
    assert!((got / 0.88 - 1.0).abs() < 0.01, "scale {got}");
    assert!(scale["constrained"].as_bool().unwrap());
    // The file: headed by how and when, read back by every --hand.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("# Calibrated by `handclay hand calibrate` on "),
        "{text}"
    );
    assert!(text.contains("Not constrained by the frames"), "{text}");
    ok(&["hand", "info", "--hand", s(&out)]);
    // Another pose of the same hand, not among the frames: fingers bent, the thumb across.
    let poses = dir.join("other.toml");
    std::fs::write(
        &poses,
        "[[pose]]\nname = \"other\"\nindex_mp_flex = 40.0\nindex_pip = 50.0\nmiddle_mp_flex = 30.0\n\
         middle_pip = 60.0\nring_pip = 30.0\nthumb_cm_abd = 30.0\nthumb_mp_flex = 20.0\n\
         wrist_rz = 10.0\n",
    )
    .unwrap();
    let other = dir.join("other");
    let hand = fixture("smaller12.toml");
    ok(&[
        "sim",
        "--hand",
        s(&hand),
        "--poses",
        s(&poses),
        "--pose",
        "other",
        "--out",
        s(&other),
    ]);
    let frame = &other;
    let fit = |hand: Option<&Path>| -> Value {
        let mut a = vec!["fit", "--json", "--level", "7", "--silhouettes", s(frame)];
        if let Some(h) = hand {
            a.extend(["--hand", s(h)]);
        }
        serde_json::from_str(&ok(&a)).unwrap()
    };
    let mine = fit(Some(&out));
    let e = error(&frame.join("truth.json"), &mine);
    let shipped = fit(None);
    let e0 = error(&frame.join("truth.json"), &shipped);
    eprintln!(
        "{}: calibrated {e:.2} mm ({}), shipped {e0:.2} mm ({}: {})",
        frame.display(),
        mine["state"],
        shipped["state"],
        shipped["lost_reason"]
    );
    assert_eq!(mine["state"], "trusted");
    assert!(e < 1.0, "calibrated fit {e} mm");
    assert_eq!(
        shipped["state"], "lost",
        "the shipped hand trusted on a smaller hand"
    );
    // An existing --out is not overwritten unless asked.
    let mut again = vec!["hand", "calibrate", "--out", s(&out)];
    again.extend(frames.iter().map(|p| s(p)));
    let err = fails(&again);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same frames with a forearm in view (bent 12°, as every real camera sees one): cut off
/// each frame 4 mm into the palm at the found wrist and recut at the calibrated wrists, the
/// scale comes back within 2 % (measured 0.8665, −1.5 %, palm width 70.79 mm for 70.4; −0.7 %
/// and 71.30 mm before the search's arm tube started where the silhouettes widen into the
/// hand, −0.4 % before the joint fit's damped steps went on to mu ≈ 1e6; on Pose-A…H +0.3 %:
/// the 1 % is not always reached on these seven frames) and the palm's length is named unconstrained. One cut at the
/// hull's guess of the wrist with the palm free (the code before) read the arm as hand: on
/// Pose-A…H scale 1.596 (+81 %), the palm 246 mm long — and wrote that file; the shipped hand
/// itself is 12 % off.
#[test]
fn a_smaller_hand_with_its_forearm_in_view_is_calibrated_with_the_palm_length_named() {
    let dir = temp_folder("hand-calibrate", "armed");
    let frames = frames_with(&fixture("smaller12.toml"), &dir, &["--forearm", "12"]);
    let out = dir.join("mine.toml");
    let mut args = vec!["hand", "calibrate", "--json", "--out", s(&out)];
    args.extend(frames.iter().map(|p| s(p)));
    let doc: Value = serde_json::from_str(&ok(&args)).unwrap();
    let scale = dimension(&doc, "scale")["value"].as_f64().unwrap();
    let width = dimension(&doc, "palm.width")["value"].as_f64().unwrap();
    eprintln!(
        "armed: scale {scale:.4}, palm width {width:.2} mm; {} of {} frames cut, {} recut(s); \
         {} explained; not constrained: {}",
        doc["arm_cut_frames"],
        frames.len(),
        doc["recuts"],
        doc["explained_frames"],
        doc["not_constrained"]
    );
    assert_eq!(doc["arm_cut_frames"].as_u64(), Some(frames.len() as u64));
    assert!((scale / 0.88 - 1.0).abs() < 0.02, "scale {scale}");
    assert!((width - 70.4).abs() < 2.0, "palm width {width}");
    assert_eq!(dimension(&doc, "palm.length")["constrained"], false);
    assert_eq!(doc["written"], true);
    assert!(out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Frames no hand explains — each Pose-B's front view taken from another pose, as a camera out
/// of sync would give — are refused: nothing written, the command fails and says why; with
/// --keep-unexplained the file is written and the JSON says how few frames it explains.
#[test]
fn frames_the_calibrated_hand_does_not_explain_write_no_file() {
    let dir = temp_folder("hand-calibrate", "unexplained");
    let b = dir.join("pose-b");
    ok(&["sim", "--pose", "Pose-B", "--out", s(&b)]);
    let mut frames = Vec::new();
    for p in ["Pose-C", "Pose-D", "Pose-F", "Pose-H"] {
        let other = dir.join(p);
        ok(&["sim", "--pose", p, "--out", s(&other)]);
        let f = dir.join(format!("mixed-{p}"));
        std::fs::create_dir_all(&f).unwrap();
        for cam in ["front45", "side", "top"] {
            std::fs::copy(b.join(format!("{cam}.png")), f.join(format!("{cam}.png"))).unwrap();
        }
        std::fs::copy(other.join("front.png"), f.join("front.png")).unwrap();
        frames.push(f);
    }
    let out = dir.join("out.toml");
    let mut args = vec!["hand", "calibrate", "--out", s(&out)];
    args.extend(frames.iter().map(|p| s(p)));
    let err = fails(&args);
    assert!(
        err.contains("explains only") && err.contains("not written"),
        "{err}"
    );
    assert!(!out.exists(), "a hand that explains no frame was written");
    args.extend(["--keep-unexplained", "--json"]);
    let doc: Value = serde_json::from_str(&ok(&args)).unwrap();
    assert_eq!(doc["written"], true);
    assert!(doc["explained_frames"].as_u64().unwrap() < 3, "{doc}");
    assert!(out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad input: a frame that does not match the rig, no frames, a hand file with a NaN or a
/// negative length, a recording that is not one — each a clear error.
#[test]
fn bad_frames_hands_and_recordings_are_named_errors() {
    let dir = temp_folder("hand-calibrate", "bad");
    let frame = dir.join("f");
    ok(&["sim", "--pose", "flat", "--out", s(&frame)]);
    let out = dir.join("out.toml");
    // A camera's image missing from a frame.
    std::fs::remove_file(frame.join("side.png")).unwrap();
    let err = fails(&["hand", "calibrate", "--out", s(&out), s(&frame)]);
    assert!(err.contains("side"), "{err}");
    // A frame of another rig (poly6's cameras are not thesis4's).
    let err = fails(&[
        "hand",
        "calibrate",
        "--rig",
        "poly6",
        "--out",
        s(&out),
        s(&frame),
    ]);
    assert!(err.contains("camera"), "{err}");
    let err = fails(&["hand", "calibrate", "--out", s(&out)]);
    assert!(err.contains("no frames"), "{err}");
    assert!(!out.exists(), "nothing written on an error");
    // Hand files: a NaN and a negative length are named by key.
    let shipped = std::fs::read_to_string(fixture("smaller12.toml")).unwrap();
    for (bad, key) in [
        (
            shipped.replacen("proximal = 36.96", "proximal = nan", 1),
            "index.proximal",
        ),
        (
            shipped.replacen("width = 70.4", "width = -70.4", 1),
            "palm.width",
        ),
    ] {
        let h = dir.join("bad-hand.toml");
        std::fs::write(&h, bad).unwrap();
        let err = fails(&[
            "hand",
            "calibrate",
            "--hand",
            s(&h),
            "--out",
            s(&out),
            s(&frame),
        ]);
        assert!(err.contains(key), "{key}: {err}");
        let err = fails(&["fit", "--hand", s(&h), "--silhouettes", s(&frame)]);
        assert!(err.contains(key), "{key}: {err}");
    }
    let not_mcap = dir.join("x.mcap");
    std::fs::write(&not_mcap, b"not a recording").unwrap();
    let err = fails(&[
        "hand",
        "calibrate",
        "--from-recording",
        s(&not_mcap),
        "--out",
        s(&out),
    ]);
    assert!(err.contains("x.mcap"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `hand draw`: the benchmark's random person as a file, the same for the same seed and index,
/// another for another index; it reads back through `--hand`, and an existing file is kept.
#[test]
fn a_drawn_hand_is_the_same_for_its_seed_and_reads_back() {
    let dir = temp_folder("hand-calibrate", "draw");
    let (a, b, c) = (dir.join("a.toml"), dir.join("b.toml"), dir.join("c.toml"));
    ok(&[
        "hand",
        "draw",
        "--seed",
        "7",
        "--index",
        "2",
        "--out",
        s(&a),
    ]);
    ok(&[
        "hand",
        "draw",
        "--seed",
        "7",
        "--index",
        "2",
        "--out",
        s(&b),
    ]);
    ok(&[
        "hand",
        "draw",
        "--seed",
        "7",
        "--index",
        "3",
        "--out",
        s(&c),
    ]);
    let text = |p: &Path| std::fs::read_to_string(p).unwrap();
    // The name is the file's stem; everything else is the draw.
    let body = |p: &Path| {
        text(p)
            .lines()
            .filter(|l| !l.starts_with("name"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&a), body(&b));
    assert_ne!(body(&a), body(&c));
    assert_ne!(
        body(&a),
        std::fs::read_to_string(fixture("../../../config/hands/adult.toml")).unwrap()
    );
    let info = ok(&["hand", "info", "--hand", s(&a)]);
    assert!(info.contains("hand 'a'"), "{info}");
    let err = fails(&["hand", "draw", "--seed", "7", "--out", s(&a)]);
    assert!(err.contains("exists"), "{err}");
    assert_eq!(body(&a), body(&b), "an existing file kept");
    let _ = std::fs::remove_dir_all(&dir);
}
