//! A camera gone mid-run (`on_unplug = "continue"`): its view is marked missing in the frame
//! sets, and carve and fit go on with the other cameras. The simulated rig has no device to
//! unplug, so the capture stage is told to drop one (`HANDCLAY_FAULT=capture:drop-camera:N:AFTER`:
//! camera N marked missing, its image zero, from frame set AFTER on), as the v4l source does.
//! Before missing views, the zeroed view carved the hand away and every later pose was lost.
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use harness::*;

/// Camera 1 of the default rig (thesis4) is gone after 30 frame sets (1 s at 30 Hz): the
/// poses after it are trusted as before and as accurate as the bounds of tests/rig.rs allow.
#[test]
fn one_of_four_cameras_missing_keeps_trusted_poses_coming() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("miss");
    let d = json_of(spawn_rig_with(
        &id,
        &["--duration", "4", "--window", "1", "--keep-logs"],
        &[("HANDCLAY_FAULT", "capture:drop-camera:1:30")],
    ));
    let log_dir = std::env::temp_dir().join(format!("handclay-{id}"));
    let log = |stage: &str| std::fs::read_to_string(log_dir.join(format!("{stage}.log")));
    let capture = log("capture").unwrap_or_default();
    let carve = log("carve").unwrap_or_default();
    cleanup(&id);
    // The fault did happen (capture dropped the camera).
    assert!(
        capture.contains("gone from frame set 30 on"),
        "capture log: {capture}"
    );
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
    let p99 = d["truth_error_mm"]["p99"].as_f64().unwrap();
    let windows = d["windows"].as_array().unwrap();
    eprintln!(
        "{} poses, tracking {:.0} %, error p50 {p50:.2} p99 {p99:.2} mm; per second: {:?}; lost by reason {}",
        d["poses"],
        tracking * 100.0,
        windows
            .iter()
            .map(|w| w["tracking_fraction"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        d["losses"]["by_reason"]
    );
    // Windows from 1 s after the first pose lie wholly after the drop (frame set 30 is sent
    // 1 s after capture started, before the first pose).
    let after: Vec<&serde_json::Value> = windows
        .iter()
        .filter(|w| w["start_s"].as_f64().unwrap() >= 1.0 && w["poses"].as_u64().unwrap() > 0)
        .collect();
    assert!(after.len() >= 2, "{windows:?}");
    for w in &after {
        let t = w["tracking_fraction"].as_f64().unwrap();
        assert!(t >= 0.8, "tracking {t} after the drop: {w}");
    }
    assert!(tracking >= 0.7, "tracking {tracking}");
    assert!(p50 > 0.0 && p50 <= 2.0, "error p50 {p50} mm");
    assert!(p99 <= 5.0, "error p99 {p99} mm");
    let reasons = &d["losses"]["by_reason"];
    for bad in ["out_of_view", "empty_model", "too_few_views"] {
        assert!(
            reasons[bad].as_u64().unwrap_or(0) <= 3,
            "{bad} poses after a camera was dropped: {reasons}"
        );
    }
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    // Carve carved from the other three.
    assert!(
        carve.contains("carving from 3 of 4 cameras"),
        "carve log: {carve}"
    );
}

/// Three of four cameras gone: one view cannot place a hand, so the poses are lost, saying
/// why (`too_few_views`), and the rig keeps running.
#[test]
fn one_camera_left_is_lost_as_too_few_views() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("miss3");
    let d = json_of(spawn_rig_with(
        &id,
        &["--duration", "3"],
        &[(
            "HANDCLAY_FAULT",
            "capture:drop-camera:1:0,capture:drop-camera:2:0,capture:drop-camera:3:0",
        )],
    ));
    cleanup(&id);
    let reasons = &d["losses"]["by_reason"];
    let lost: u64 = reasons
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    eprintln!("{} poses, lost by reason {reasons}", d["poses"]);
    let poses = d["poses"].as_u64().unwrap();
    assert!(poses >= 20, "only {poses} poses");
    assert_eq!(d["tracking_fraction"].as_f64().unwrap(), 0.0);
    assert!(
        lost >= 20 && reasons["too_few_views"].as_u64().unwrap_or(0) == lost,
        "{reasons}"
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);
}
