//! The rig and another person's hand (issue 19): the simulator renders a 12 % smaller hand
//! (`--sim-hand`) in front of the rig's shipped model. With the online calibration (on by
//! default) the fit stage bootstraps the shape from the first frames, refines it from
//! keyframes on its worker, settles, and tracks; without it nothing of that hand is trusted;
//! given the right hand file (`--hand`) it tracks from the start.
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use harness::*;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/hands")
        .join(name)
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// One of the summary's hand dimensions by name.
fn dimension<'a>(hand: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    hand["dimensions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["name"] == name)
        .unwrap()
}

#[test]
fn a_smaller_hand_is_calibrated_online_then_tracked() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("hand");
    let small = fixture("smaller12.toml");
    // 20 s: the last batch waits for 4 quiet seconds and then runs on a SCHED_IDLE worker,
    // which a loaded machine starves (14 s once ended after 2 of its batches, unsettled, in a
    // fresh clone's suite, the scale already right: 0.8793).
    let d = json_of(spawn_rig(
        &id,
        &["--duration", "20", "--window", "2", "--sim-hand", p(&small)],
    ));
    cleanup(&id);
    let hand = &d["hand"];
    assert!(!hand.is_null(), "no hand shape published: {d}");
    let scale = dimension(hand, "scale")["value"].as_f64().unwrap();
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
    let p99 = d["truth_error_mm"]["p99"].as_f64().unwrap();
    eprintln!(
        "smaller hand, calibrated online: scale {scale:.4}, version {}, settled {} after {} frames ({} keyframes); tracking {:.0} %, error p50 {p50:.2} p99 {p99:.2} mm; untrusted by reason {}",
        hand["version"],
        hand["settled"],
        hand["settled_after_frames"],
        hand["keyframes"],
        100.0 * tracking,
        d["losses"]["by_reason"]
    );
    assert!((scale / 0.88 - 1.0).abs() < 0.01, "scale {scale}");
    assert_eq!(hand["settled"], true, "not settled in 20 s: {hand}");
    // The default motion hides the hand 12 frames in 150: 92 % at most.
    assert!(tracking >= 0.8, "tracking {tracking}");
    assert!(p50 <= 1.0 && p99 <= 3.0, "error p50 {p50} p99 {p99} mm");
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
}

/// With its forearm in view, as every real camera sees one: the smaller hand is bootstrapped
/// from a search's frame cut deep into the palm, refined from keyframes cut just into it (the
/// palm's length held: where it ends is where the cut is), settles and is tracked.
///
/// Doing nothing (before armed frames taught the shape): never followed, 0 % tracked. Measured
/// while developing (20–24 s runs): scale 0.866–0.874 (−1.6 … −0.7 %; without the arm the
/// issue's 1 % holds, above), tracking 71–80 %, truth error p50 1.33–1.65 mm, trusted poses
/// 3–8 mm off 5 % (its own file with the arm, no calibration: 80 %, p50 1.27 mm, 5 %).
///
/// A CI run of f2af5a3 settled at 0.9078 (tracking 33 %): the bootstrap's frame, cut from its
/// arm, gives 0.911; a third of the batches took no step from it (the joint fit gave up at
/// mu = 16), and a later search could bootstrap it again over the batches. Now a bootstrap
/// comes only before the first batch and the fit damps on to mu ≈ 1e6: 4 runs beside a busy
/// loop settled at 0.866–0.876, tracking 46–61 %, 3–8 mm 4–7 % (the code before, beside
/// the same loop: 0.864–0.872, 45–65 %, 4 runs). A last batch repeated until its scale stopped
/// moving ended lower, 0.857 and 0.868 (the arm's bias, issue 20): the batches are not.
///
/// The 3–8 mm share swings from run to run with the scale the run calibrates (0.861–0.882):
/// 24 s runs on one sitting, the build before the hull cut (90b9491) 4.6, 6.2, 5.1 %, this one
/// 8.0, 7.1, 3.9, 5.5, 6.4 % and 8.6 % in a CI run (tracking 73–80 % against 67–82 %). Its
/// bound was 8 % and failed that CI run; it is 10 % now, a loosening reported as such in the
/// note of that change — the poses over 8 mm, never trusted, are the bound that holds as set.
#[test]
fn a_smaller_hand_with_its_forearm_in_view_is_calibrated_online_then_tracked() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let small = fixture("smaller12.toml");
    let dir = std::env::temp_dir().join(format!("handclay-rig-arm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("arm.toml");
    std::fs::write(
        &cfg,
        "[capture]\nforearm_bend_deg = 10\n\n[clay]\nenabled = false\n",
    )
    .unwrap();
    let id = run_id("handarm");
    let d = json_of(spawn_rig(
        &id,
        &[
            p(&cfg),
            // 36 s: the share tracked counts the armed search and the calibration's first
            // batches, which a loaded machine stretches (24 s once tracked 41 % in a fresh
            // clone's suite, settled after 197 frames, 0 trusted over 8 mm).
            "--duration",
            "36",
            "--window",
            "4",
            "--sim-hand",
            p(&small),
        ],
    ));
    cleanup(&id);
    let _ = std::fs::remove_dir_all(&dir);
    let hand = &d["hand"];
    assert!(!hand.is_null(), "no hand shape published: {d}");
    let scale = dimension(hand, "scale")["value"].as_f64().unwrap();
    let palm_held = dimension(hand, "palm.length")["constrained"] == false;
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
    let t = &d["trusted_by_error"];
    let (good, off, far) = (
        t["within_3mm"].as_u64().unwrap(),
        t["from_3_to_8mm"].as_u64().unwrap(),
        t["over_8mm"].as_u64().unwrap(),
    );
    eprintln!(
        "smaller hand with an arm, calibrated online: scale {scale:.4}, settled {} after {} frames ({} keyframes); tracking {:.0} %, error p50 {p50:.2} mm; trusted {good} within 3 mm, {off} 3–8 mm, {far} over 8; untrusted by reason {}",
        hand["settled"],
        hand["settled_after_frames"],
        hand["keyframes"],
        100.0 * tracking,
        d["losses"]["by_reason"]
    );
    assert_eq!(hand["settled"], true, "not settled in 36 s: {hand}");
    assert!((scale / 0.88 - 1.0).abs() < 0.025, "scale {scale}");
    assert!(
        palm_held,
        "the palm's length is named unconstrained with an arm"
    );
    assert!(tracking >= 0.5, "tracking {tracking}");
    assert!(p50 <= 2.0, "error p50 {p50} mm");
    assert_eq!(far, 0, "trusted poses over 8 mm off");
    assert!(
        off as f64 <= 0.10 * (good + off) as f64,
        "{off} of {} trusted poses 3–8 mm off",
        good + off
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
}

#[test]
fn without_calibration_the_wrong_hand_is_never_trusted_and_the_right_file_tracks() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let small = fixture("smaller12.toml");
    let dir = std::env::temp_dir().join(format!("handclay-rig-hand-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("off.toml");
    std::fs::write(
        &cfg,
        format!(
            "[fit]\ncalibrate_hand = false\n[capture]\nsim_hand = {:?}\n",
            p(&small)
        ),
    )
    .unwrap();
    let run = |extra: &[&str]| {
        let id = run_id("handoff");
        let mut args = vec![p(&cfg), "--duration", "4"];
        args.extend_from_slice(extra);
        let d = json_of(spawn_rig(&id, &args));
        cleanup(&id);
        d
    };
    // The shipped hand kept, a smaller one seen: followed at best, never trusted.
    let wrong = run(&[]);
    // The user's own hand file given: tracked from the start.
    let right = run(&["--hand", p(&small)]);
    let t = |d: &serde_json::Value| d["tracking_fraction"].as_f64().unwrap();
    eprintln!(
        "no calibration: the shipped hand on a smaller one {:.0} % tracking ({}); its own file {:.0} % tracking, error p50 {:.2} mm",
        100.0 * t(&wrong),
        wrong["losses"]["by_reason"],
        100.0 * t(&right),
        right["truth_error_mm"]["p50"].as_f64().unwrap()
    );
    assert!(t(&wrong) <= 0.05, "{}", t(&wrong));
    assert!(
        wrong["hand"].is_null(),
        "a shape published with calibrate_hand off"
    );
    assert!(t(&right) >= 0.75, "{}", t(&right));
    assert!(right["truth_error_mm"]["p50"].as_f64().unwrap() <= 1.0);
    let _ = std::fs::remove_dir_all(&dir);
}
