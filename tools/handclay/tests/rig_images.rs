//! The camera path without cameras: `handclay sim --images` renders colour camera images (the
//! shaded hand over a textured wall, its shadow, sensor noise) and empty frames; a rig with
//! `source = "images"` segments them in its capture stage against the empty frames and fits
//! poses from the silhouettes.
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use harness::*;
use std::process::Command;

#[test]
fn a_rig_over_sim_camera_images_produces_poses() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("img");
    let dir = std::env::temp_dir().join(format!("{id}-scene"));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(handclay())
        .args(["sim", "--images", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sim: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("images/front.png").is_file() && dir.join("background/front.png").is_file());
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    std::fs::write(
        &cfg,
        format!(
            "[capture]\nsource = \"images\"\nfolder = \"{}\"\n\n[capture.segment]\nbackground = \"{}\"\n\n[clay]\nenabled = false\n",
            dir.display(),
            dir.join("background").display()
        ),
    )
    .unwrap();
    let d = json_of(spawn_rig(&id, &["--duration", "4", cfg.to_str().unwrap()]));
    let poses = d["poses"].as_u64().unwrap();
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    eprintln!(
        "{poses} poses, {:.1} Hz, tracking {:.0} %",
        d["throughput_hz"].as_f64().unwrap(),
        tracking * 100.0
    );
    // 30 Hz for ~3.5 s; a static hand is found once and then tracked.
    assert!(poses >= 30, "only {poses} poses");
    assert!(tracking >= 0.5, "tracking {tracking}");
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert_eq!(
        d["processes"]["capture"]["exits"],
        serde_json::json!(["exit code 0"]),
        "{}",
        d["processes"]["capture"]
    );
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));

    // A wrong background folder is refused before anything starts, naming the key.
    std::fs::write(
        &cfg,
        format!(
            "[capture]\nsource = \"images\"\nfolder = \"{}\"\n\n[capture.segment]\nbackground = \"{}\"\n",
            dir.display(),
            dir.join("images").join("nothing").display()
        ),
    )
    .unwrap();
    let o = Command::new(handclay())
        .args(["rig", "--check"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("capture.segment.background") && err.contains("no such folder"),
        "{err}"
    );

    let _ = std::fs::remove_file(&cfg);
    let _ = std::fs::remove_dir_all(&dir);
    cleanup(&id);
}

/// A seen forearm (the simulator renders one, as a real camera sees it) is cut off at the
/// wrist in carve, the hand tracked, and a recording of it replays to the same poses: the
/// plane travels with the pose.
#[test]
fn a_rig_that_sees_the_forearm_cuts_it_at_the_wrist_and_tracks() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("arm");
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    let rec = std::env::temp_dir().join(format!("{id}.mcap"));
    let _ = std::fs::remove_file(&rec);
    let run = |cut: bool| {
        std::fs::write(
            &cfg,
            format!(
                "[capture]\nforearm_bend_deg = 12\n\n[carve]\nforearm_cut = {cut}\n\n[clay]\nenabled = false\n"
            ),
        )
        .unwrap();
        // The tracked run 12 s: two losses and their searches, whose length swings, averaged.
        let mut args = vec![
            "--duration",
            if cut { "12" } else { "6" },
            cfg.to_str().unwrap(),
        ];
        if cut {
            args.extend(["--record", rec.to_str().unwrap()]);
        }
        json_of(spawn_rig(&id, &args))
    };
    let d = run(true);
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
    let p99 = d["truth_error_mm"]["p99"].as_f64().unwrap();
    eprintln!(
        "arm cut: {:.1} Hz, tracking {:.0} %, error p50 {p50:.2} / p99 {p99:.2} mm, e2e p50 {:.1} ms, losses {}",
        d["throughput_hz"].as_f64().unwrap(),
        tracking * 100.0,
        d["latency_ms"]["end_to_end"]["p50"].as_f64().unwrap(),
        d["losses"]["by_reason"]
    );
    // The default motion hides the hand 12 frames in 150, and passes through poses the cut
    // leaves poorly constrained (followed untrusted, `tracking::NEAR_MISS_FRAMES`): most, not
    // all, poses are tracked. Before the near misses were followed and a found pose held
    // (`FOUND_HOLD_FRAMES`), 27–51 %, and CI's run fell below the 30 % this test then asked
    // for. Over 6 s the run ended in the search after the first loss, whose length swings
    // (16–53 of 180 poses): 56 and 58 % in two of 18 runs on 2026-12-24, the rest 60–79 %, a
    // CI failure in about eight. Over 12 s (two losses, the window no longer ending in a
    // search) 73–81 % in 6 runs on 2026-12-25, the bound unchanged; uncut, below 10 % (below).
    assert!(tracking >= 0.6, "tracking {tracking}");
    assert!(p50 < 3.0 && p99 < 8.0, "error p50 {p50} p99 {p99}");
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));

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
    eprintln!("replay: {rp}");
    assert!(rp["identical"].as_u64().unwrap() > 50, "{rp}");
    assert_eq!(rp["different"], 0, "{rp}");

    // Without the cut the hand model cannot explain the arm: nothing is trusted.
    let d = run(false);
    let uncut = d["tracking_fraction"].as_f64().unwrap();
    eprintln!("arm not cut: tracking {:.0} %", uncut * 100.0);
    assert!(uncut < 0.1, "tracking {uncut} with the arm uncut");

    let _ = std::fs::remove_file(&cfg);
    let _ = std::fs::remove_file(&rec);
    cleanup(&id);
}

/// A static hand with its forearm in front of the cameras, from camera images (issue 20's
/// case): the rig must find it from nothing and then track every frame. The search on the
/// worker cuts the arm as the offline fit does (handclay_fit::forearm); carve then cuts at the
/// found wrist. Before, the worker searched the views carve had cut at the hull's guess, and
/// the rig tracked none of 172 poses in 6 s (every search "found = false"), while `handclay
/// fit` on the same images was trusted at once.
#[test]
fn a_rig_over_a_static_armed_scene_finds_the_hand_and_tracks_every_pose() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("armimg");
    let dir = std::env::temp_dir().join(format!("{id}-scene"));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(handclay())
        .args([
            "sim",
            "--pose",
            "Pose-H",
            "--forearm",
            "12",
            "--images",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sim: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    std::fs::write(
        &cfg,
        format!(
            "[capture]\nsource = \"images\"\nfolder = \"{}\"\n\n[capture.segment]\nbackground = \"{}\"\n\n[clay]\nenabled = false\n",
            dir.display(),
            dir.join("background").display()
        ),
    )
    .unwrap();
    let d = json_of(spawn_rig(&id, &["--duration", "5", cfg.to_str().unwrap()]));
    let poses = d["poses"].as_u64().unwrap();
    let by_reason = &d["losses"]["by_reason"];
    let untrusted: u64 = by_reason
        .as_object()
        .map(|m| m.values().filter_map(|v| v.as_u64()).sum())
        .unwrap_or(0);
    eprintln!(
        "{poses} poses, {:.1} Hz, tracking {:.0} %, untrusted {untrusted} ({by_reason}), \
         before the first trusted {}, e2e p50 {:.1} ms",
        d["throughput_hz"].as_f64().unwrap(),
        d["tracking_fraction"].as_f64().unwrap() * 100.0,
        d["losses"]["before_first_trusted"],
        d["latency_ms"]["end_to_end"]["p50"].as_f64().unwrap(),
    );
    assert!(poses >= 60, "only {poses} poses");
    // The target is a second (30 poses at 30 Hz); runs here took 8–20 poses, one of them
    // beside a busy process, so the test allows two seconds and prints the figure. Then never
    // lost again. (With the search niced, and the found pose forgotten on the first frame
    // carve had cut at the hull's guess, a loaded machine — CI's run, or one busy process
    // here — never found it: 0 of 103–141 poses.)
    let before = d["losses"]["before_first_trusted"].as_u64();
    assert!(
        before.is_some_and(|b| b <= 60),
        "never found, or found late: {}",
        d["losses"]
    );
    assert_eq!(
        Some(untrusted),
        before,
        "lost after it was found: {}",
        d["losses"]
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    let _ = std::fs::remove_file(&cfg);
    let _ = std::fs::remove_dir_all(&dir);
    cleanup(&id);
}
