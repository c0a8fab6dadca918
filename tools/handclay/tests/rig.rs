//! The rig as real processes over real shared memory (issue 5): the embedded default end to
//! end against the simulator's ground truth, carve killed with SIGKILL and restarted, SIGTERM to
//! the supervisor taking every child with it, and no file of a run left in shared memory.
//!
//! The stage binaries must sit next to `handclay` (target/<profile>/): `cargo test --workspace`
//! builds them (handclay-rig-node's own test needs them too).

mod harness;

use harness::*;
use std::process::Command;
use std::time::{Duration, Instant};

/// Median of the mean keypoint error over tracked poses. What this checks is the pipeline —
/// that every pose is fitted to its own frame's silhouettes and compared with that frame's
/// truth (a pose paired with the wrong frame, or silhouettes of another frame, is off by
/// 3–20 mm) — as well as the fit. Measured on the embedded default (thesis4, level 8): p50
/// 0.4 mm, p99 0.7–0.9 mm; the previous voxel fit gave p50 2.6–5.6 mm. 2 mm leaves room for
/// a loaded machine (the hand moves on while a frame waits).
const MEDIAN_ERROR_BOUND_MM: f64 = 2.0;
/// Worst tracked poses (p99).
const P99_ERROR_BOUND_MM: f64 = 5.0;

#[test]
fn embedded_default_tracks_the_simulated_hand() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("e2e");
    let clay = std::env::temp_dir().join(format!("{id}-clay.obj"));
    let _ = std::fs::remove_file(&clay);
    let child = spawn_rig(&id, &["--duration", "6"]);
    let d = json_of(child);
    let poses = d["poses_measured"].as_u64().unwrap();
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
    let p99 = d["truth_error_mm"]["p99"].as_f64().unwrap();
    eprintln!(
        "{poses} poses, {:.1} Hz, tracking {:.0} %, error p50 {p50:.2} p99 {p99:.2} mm, e2e p50 {:.1} ms",
        d["throughput_hz"].as_f64().unwrap(),
        tracking * 100.0,
        d["latency_ms"]["end_to_end"]["p50"].as_f64().unwrap()
    );
    // 30 Hz for ~5 s after warm-up; the fit may be slower than capture on a loaded machine.
    assert!(poses >= 20, "only {poses} poses");
    assert!(tracking >= 0.7, "tracking {tracking}");
    assert!(
        p50 > 0.0 && p50 <= MEDIAN_ERROR_BOUND_MM,
        "error p50 {p50} mm"
    );
    assert!(p99 <= P99_ERROR_BOUND_MM, "error p99 {p99} mm");
    assert_eq!(d["stopped_by"], "duration");
    for stage in ["capture", "carve", "fit", "clay"] {
        assert_eq!(
            d["processes"][stage]["exits"],
            serde_json::json!(["exit code 0"]),
            "{stage} did not stop cleanly: {}",
            d["processes"][stage]
        );
    }
    assert!(clay.is_file(), "the clay was not exported");
    assert!(d["stale_files"].as_array().unwrap().is_empty());
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    std::fs::remove_file(&clay).unwrap();
}

/// The hand leaves every view for 6 frames of every 45 and comes back where the motion has
/// gone on. Nothing seen is not a loss of the pose: the tracker keeps the last one through the
/// empty frames and fits the hand's first frame back locally from it, so most returns need no
/// search (before, every return was a loss searched for: ≥ 3 of the ~5 in sight). A return
/// the local fit misses is searched beside the tracker, so poses keep coming while it runs
/// (marked searching, not trusted) — a search inside the pose path would give one late pose
/// per loss instead — and every pose marked trusted after a recovery is as accurate as
/// tracking elsewhere.
#[test]
fn losses_are_recovered_while_poses_keep_coming() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("loss");
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    std::fs::write(&cfg, "[capture]\ndropout_period = 45\ndropout_frames = 6\n").unwrap();
    let child = spawn_rig(&id, &["--duration", "9", cfg.to_str().unwrap()]);
    let d = json_of(child);
    let l = &d["losses"];
    eprintln!("losses {l}");
    let episodes = l["episodes"].as_u64().unwrap();
    let recovered = l["recovered"].as_u64().unwrap();
    // ~8 s after warm-up at 30 frames a second: 5 returns of the hand, at most two of them
    // searched for.
    assert!(episodes <= 2, "{episodes} returns searched for: {l}");
    assert!(
        recovered + 1 >= episodes,
        "{recovered} of {episodes} recovered"
    );
    assert!(
        l["by_reason"]["searching"].as_u64().unwrap_or(0) >= episodes,
        "no pose was published while a search ran: {l}"
    );
    assert!(
        l["by_reason"]["empty_model"].as_u64().unwrap_or(0) >= 3 * 6,
        "the empty scenes were not reported as such: {l}"
    );
    // One second at the most to find the hand again (searches take ~0.1 s here).
    assert!(l["longest_poses"].as_u64().unwrap() <= 30, "{l}");
    let p99 = d["truth_error_mm"]["p99"].as_f64().unwrap();
    assert!(p99 <= P99_ERROR_BOUND_MM, "error p99 {p99} mm");
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    let _ = std::fs::remove_file(&cfg);
    cleanup(&id);
}

/// Unthrottled (capture renders when carve asks, just in time for fit) the poses are as
/// accurate as at 30 Hz and come far faster; with the silhouettes off, fit waits for each
/// frame's octree and tracks on the voxels (the older, coarser fit) — both paths of the fit
/// stage.
#[test]
fn unthrottled_and_voxel_paths_track() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for (tag, toml, min_hz, p50_bound) in [
        (
            "fast",
            "[capture]\nrate_hz = 0\n",
            60.0,
            MEDIAN_ERROR_BOUND_MM,
        ),
        ("vox", "[fit]\nsilhouettes = false\n", 10.0, 8.0),
    ] {
        let id = run_id(tag);
        let cfg = std::env::temp_dir().join(format!("{id}.toml"));
        std::fs::write(&cfg, toml).unwrap();
        let child = spawn_rig(&id, &["--duration", "4", cfg.to_str().unwrap()]);
        let d = json_of(child);
        let hz = d["throughput_hz"].as_f64().unwrap();
        let p50 = d["truth_error_mm"]["p50"].as_f64().unwrap();
        let tracking = d["tracking_fraction"].as_f64().unwrap();
        eprintln!(
            "{tag}: {hz:.0} Hz, tracking {:.0} %, error p50 {p50:.2} mm, e2e p50 {:.1} ms",
            tracking * 100.0,
            d["latency_ms"]["end_to_end"]["p50"].as_f64().unwrap()
        );
        assert!(hz >= min_hz, "{tag}: {hz} Hz");
        assert!(tracking >= 0.7, "{tag}: tracking {tracking}");
        assert!(p50 > 0.0 && p50 <= p50_bound, "{tag}: error p50 {p50} mm");
        assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
        let _ = std::fs::remove_file(&cfg);
        cleanup(&id);
    }
}

#[test]
fn each_killed_process_is_restarted_poses_resume_and_the_clay_resumes_its_journal() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("kill");
    let child = spawn_rig(&id, &["--duration", "13"]);
    let sup = child.id();
    wait_for_children(sup, 4, Duration::from_secs(10));
    // Poses are flowing after ~3 s (start-up + tracking acquired); then each stage in turn.
    std::thread::sleep(Duration::from_secs(3));
    for stage in ["carve", "clay", "fit", "capture"] {
        let bin = format!("handclay-rig-{stage}");
        let old = *children(sup)
            .iter()
            .find(|p| comm(**p) == bin && alive(**p))
            .unwrap_or_else(|| panic!("no {stage} child"));
        // SAFETY: kill on the child's pid (alive: the supervisor has not reaped it).
        assert_eq!(unsafe { libc::kill(old as i32, libc::SIGKILL) }, 0);
        let t = Instant::now();
        let new = loop {
            let k = children(sup);
            if let Some(p) = k
                .iter()
                .find(|p| **p != old && comm(**p) == bin && alive(**p))
            {
                break *p;
            }
            assert!(
                t.elapsed() < Duration::from_secs(1),
                "{stage} not restarted within 1 s"
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        eprintln!(
            "{stage} {old} killed, {new} started after {:?}",
            t.elapsed()
        );
        std::thread::sleep(Duration::from_millis(1500));
    }
    let d = json_of(child);
    for stage in ["carve", "clay", "fit", "capture"] {
        assert_eq!(d["processes"][stage]["restarts"], 1, "{}", d["processes"]);
    }
    assert!(d["failure"].is_null());
    // The restarted clay resumed from the run's journal (its snapshot and the steps after it).
    let resumed = d["clay_resumed"].as_array().unwrap();
    assert_eq!(resumed.len(), 1, "{resumed:?}");
    assert!(
        resumed[0].as_str().unwrap().contains("journaled steps"),
        "{resumed:?}"
    );
    // Poses resumed: no pause of 2 s or more anywhere in the run, and poses after the kills.
    let gap = d["max_pose_gap_ms"].as_f64().unwrap();
    assert!(gap < 2000.0, "poses stopped for {gap} ms");
    assert!(d["poses"].as_u64().unwrap() > 100);
    assert!(d["stale_files"].as_array().unwrap().is_empty());
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    cleanup(&id);
}

#[test]
fn sigterm_to_the_supervisor_ends_every_child() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("term");
    let mut child = spawn_rig(&id, &[]);
    let sup = child.id();
    let kids = wait_for_children(sup, 4, Duration::from_secs(10));
    assert_eq!(kids.len(), 4, "children {kids:?}");
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: kill on our own child's pid.
    assert_eq!(unsafe { libc::kill(sup as i32, libc::SIGTERM) }, 0);
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "supervisor still running"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    for k in &kids {
        assert!(
            !alive(*k),
            "child {k} ({}) outlived the supervisor",
            comm(*k)
        );
    }
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    cleanup(&id);
}

#[test]
fn a_killed_supervisors_files_are_cleaned_by_the_next_start_and_a_run_id_is_never_shared() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("dead");
    let mut child = spawn_rig(&id, &[]);
    let sup = child.id();
    let kids = wait_for_children(sup, 4, Duration::from_secs(10));
    assert_eq!(kids.len(), 4, "children {kids:?}");
    std::thread::sleep(Duration::from_secs(1));
    // A second rig under the same run id is refused while the first runs.
    let out = Command::new(handclay())
        .args(["rig", "--duration", "1", "--run-id", &id])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("already running"), "{msg}");
    // SIGKILL the supervisor: the children follow it (PDEATHSIG), its files stay behind.
    child.kill().unwrap();
    child.wait().unwrap();
    let t = Instant::now();
    while kids.iter().any(|k| alive(*k)) && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        kids.iter().all(|k| !alive(*k)),
        "children outlived a killed supervisor"
    );
    let left = run_files(&id);
    assert!(!left.is_empty(), "a killed supervisor leaves its files");
    // The next start finds the dead run, removes its files and says so.
    assert_next_start_cleans(&id, "next");
}

#[test]
fn config_errors_are_reported_before_anything_starts() {
    let dir = std::env::temp_dir().join(format!("hctest{}cfg", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("[rig]\nlevle = 8\n", "levle"),
        ("[rig]\ncameras = \"missing-rig.toml\"\n", "rig.cameras"),
        (
            "[capture]\nsource = \"png\"\nfolder = \"no-such-folder\"\n",
            "capture.folder",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = Command::new(handclay())
            .args(["rig", "--duration", "1"])
            .arg(&p)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text} was accepted");
        assert!(
            err.contains(p.to_str().unwrap()) && err.contains(key),
            "{text}: {err}"
        );
        assert!(!err.contains("rig hcrig"), "something started: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
