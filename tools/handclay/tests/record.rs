//! Recording, replay, the live view and the robot bridge against a running rig (issue 10), all
//! real processes: a recorder, a second recorder killed with SIGKILL, the viewer and the
//! bridge attach to the default rig while it runs and detach again. The recordings are read
//! back by an independent reader (Python's `mcap` with its protobuf decoder, in .venv-tests)
//! and replayed; the viewer is checked by an independent WebSocket client.

mod harness;

use harness::*;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

fn python() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv-tests/bin/python");
    assert!(
        p.is_file(),
        "{} is missing: `bash scripts/setup.sh` creates it (Python's mcap and websockets)",
        p.display()
    );
    p
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scripts/check")
        .join(name)
}

fn read_back(file: &Path, lenient: bool) -> Value {
    let mut c = Command::new(python());
    c.arg(script("mcap_read.py")).arg(file);
    if lenient {
        c.arg("--lenient");
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "mcap_read.py {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn handclay_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(handclay());
    c.args(args).stdin(Stdio::null());
    c
}

fn finished(c: Child) -> Output {
    let out = c.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

fn wait_until(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t = Instant::now();
    while t.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

#[test]
fn record_view_bridge_attach_to_a_running_rig_and_the_recording_replays_identically() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("rec");
    let dir = std::env::temp_dir().join(format!("{id}-files"));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, k, r) = (
        dir.join("a.mcap"),
        dir.join("killed.mcap"),
        dir.join("replayed.mcap"),
    );
    let rig = spawn_rig(&id, &["--duration", "16", "--window", "4"]);
    let pid_file = std::env::temp_dir()
        .join(format!("handclay-{id}"))
        .join("supervisor.pid");
    assert!(
        wait_until(Duration::from_secs(10), || pid_file.is_file()),
        "the rig never started"
    );
    std::thread::sleep(Duration::from_secs(2));

    // Attach: a recorder (5 s), one to be killed, the viewer and the bridge.
    let rec = handclay_cmd(&[
        "record",
        "--rig-id",
        &id,
        "--duration",
        "5",
        "--json",
        "--out",
    ])
    .arg(&a)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let mut killed = handclay_cmd(&["record", "--rig-id", &id, "--topics", "all", "--out"])
        .arg(&k)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut view = handclay_cmd(&["view", "--rig-id", &id, "--port", "0", "--duration", "5"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bridge_log = dir.join("bridge.jsonl");
    let bridge_bin = handclay().with_file_name("handclay-robot-bridge");
    let mapping = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/gripper.toml");
    let bridge = Command::new(&bridge_bin)
        .args(["--rig-id", &id, "--duration", "3", "--json", "--mapping"])
        .arg(&mapping)
        .arg("--log")
        .arg(&bridge_log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", bridge_bin.display()));

    // The viewer: an independent WebSocket client sees the channels and receives messages.
    let port = {
        let mut lines = BufReader::new(view.stderr.take().unwrap()).lines();
        let mut port = None;
        for l in lines.by_ref().map_while(Result::ok) {
            if let Some(p) = l.split("ws://127.0.0.1:").nth(1) {
                port = p.split_whitespace().next().map(str::to_string);
                break;
            }
        }
        std::thread::spawn(move || for _ in lines {});
        port.expect("the viewer printed its address")
    };
    let ws = Command::new(python())
        .arg(script("ws_client.py"))
        .arg(&port)
        .args([
            "--topics",
            "/hand/joints,/hand/skeleton,/camera/0",
            "--seconds",
            "4",
        ])
        .output()
        .unwrap();
    assert!(
        ws.status.success(),
        "{}",
        String::from_utf8_lossy(&ws.stderr)
    );
    let ws: Value = serde_json::from_slice(&ws.stdout).unwrap();
    for (topic, schema) in [
        ("/hand/joints", "handclay.HandJoints"),
        ("/hand/skeleton", "foxglove.SceneUpdate"),
        ("/camera/0", "foxglove.RawImage"),
        ("/voxels", "foxglove.PointCloud"),
        ("/tf", "foxglove.FrameTransforms"),
    ] {
        assert_eq!(ws["advertised"][topic]["schemaName"], schema, "{ws}");
        if !topic.starts_with("/voxels") && topic != "/tf" {
            assert!(ws["received"][topic].as_u64().unwrap() >= 3, "{ws}");
        }
    }
    assert_eq!(ws["joints"]["dof"].as_object().unwrap().len(), 31, "{ws}");
    // `handclay topics` lists the rig's services (the bridge's own among them) with their
    // types, ports and rates.
    let t = handclay_cmd(&["topics", "--json", "--seconds", "0.5", "--rig-id", &id])
        .output()
        .unwrap();
    assert!(t.status.success(), "{}", String::from_utf8_lossy(&t.stderr));
    let t: Value = serde_json::from_slice(&t.stdout).unwrap();
    let topic = |suffix: &str| {
        t["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["service"].as_str().unwrap().ends_with(suffix))
            .cloned()
            .unwrap_or_else(|| panic!("no service …{suffix} in {t}"))
    };
    let pose = topic("/pose");
    assert_eq!(pose["types"][0], "handclay.HandPoseMsg.v5", "{pose}");
    assert_eq!(pose["publishers"], 1, "{pose}");
    assert!(pose["subscribers"].as_u64().unwrap() >= 4, "{pose}"); // clay, supervisor, recorders, bridge
    assert!(pose["rate_hz"].as_f64().unwrap() > 20.0, "{pose}");
    assert_eq!(
        topic("/robot/command")["types"][0],
        "handclay.RobotCommand.v1"
    );
    assert!(view.wait().unwrap().success());

    // Kill -9 one recorder mid-run: its file is readable to its last chunk.
    std::thread::sleep(Duration::from_millis(500));
    killed.kill().unwrap();
    let killed_at = unix_ns();
    killed.wait().unwrap();

    let bridge = finished(bridge);
    let b: Value = serde_json::from_slice(&bridge.stdout).unwrap();
    let lines = std::fs::read_to_string(&bridge_log)
        .unwrap()
        .lines()
        .count() as u64;
    // A command per pose it woke for (the newest of those waiting), at most one per pose.
    let (commands, poses_seen) = (
        b["commands"].as_u64().unwrap(),
        b["poses"].as_u64().unwrap(),
    );
    assert!(commands >= 20 && commands <= poses_seen, "{b}");
    assert_eq!(b["commands"].as_u64().unwrap(), lines);

    let rec = finished(rec);
    let report: Value = serde_json::from_slice(&rec.stdout).unwrap();
    let rig = json_of(rig);

    // The rig kept going while all of them attached and detached: a consumer that blocked it
    // would stop it for seconds. (Its rate beside consumers is measured by `bench rig` and
    // scripts/consumers.sh; here a loaded machine gave 27.3 Hz of 30 once, so only a stall
    // is asserted.)
    assert!(
        rig["throughput_hz"].as_f64().unwrap() > 20.0,
        "{}",
        rig["throughput_hz"]
    );
    assert!(rig["drops"].as_u64().unwrap() <= 5, "{}", rig["drops"]);
    eprintln!(
        "rig with recorder, killed recorder, viewer and bridge attached: {:.1} Hz, e2e p50 {:.1} p99 {:.1} ms, drops {}; recorder cpu {:.2} s over {:.1} s",
        rig["throughput_hz"].as_f64().unwrap(),
        rig["latency_ms"]["end_to_end"]["p50"].as_f64().unwrap(),
        rig["latency_ms"]["end_to_end"]["p99"].as_f64().unwrap(),
        rig["drops"],
        report["cpu_s"].as_f64().unwrap(),
        report["seconds"].as_f64().unwrap()
    );

    // The recording, read by the independent reader.
    let got = read_back(&a, false);
    assert_eq!(
        got["errors"].as_array().unwrap().len(),
        0,
        "{}",
        got["errors"]
    );
    let ch = &got["channels"];
    for (topic, schema, encoding) in [
        (
            "/handclay/frames",
            "handclay.FrameSetHeader.v2",
            "handclay.repr-c",
        ),
        (
            "/handclay/pose",
            "handclay.HandPoseMsg.v5",
            "handclay.repr-c",
        ),
        ("/camera/0", "foxglove.RawImage", "protobuf"),
        ("/camera/3", "foxglove.RawImage", "protobuf"),
        ("/voxels", "foxglove.PointCloud", "protobuf"),
        ("/hand/skeleton", "foxglove.SceneUpdate", "protobuf"),
        ("/hand/surface", "foxglove.SceneUpdate", "protobuf"),
        ("/tf", "foxglove.FrameTransforms", "protobuf"),
        ("/hand/joints", "handclay.HandJoints", "json"),
    ] {
        assert_eq!(ch[topic]["schema"], schema, "{topic}: {}", ch[topic]);
        assert_eq!(ch[topic]["message_encoding"], encoding, "{topic}");
    }
    let poses = ch["/handclay/pose"]["count"].as_u64().unwrap();
    assert!(
        (100..=170).contains(&poses),
        "{poses} poses in 5 s at 30 Hz"
    );
    // The online calibration's shapes (the shipped hand refined from keyframes: 2 keyframes
    // make the first batch), native and as JSON dimensions.
    assert_eq!(
        ch["/handclay/hand/shape"]["schema"], "handclay.HandShapeMsg.v1",
        "{}",
        ch["/handclay/hand/shape"]
    );
    assert!(ch["/handclay/hand/shape"]["count"].as_u64().unwrap() >= 1);
    let dims = got["dimensions"]
        .as_array()
        .expect("/hand/dimensions read back");
    let scale = dims.last().unwrap()["dimensions"]["scale"]
        .as_f64()
        .unwrap();
    assert!(
        (scale - 1.0).abs() < 0.02,
        "the shipped hand's scale {scale}"
    );
    assert_eq!(ch["/hand/joints"]["count"].as_u64().unwrap(), poses);
    // Every frame set the recorder saw has its images: the poses captured from its first image
    // on are one per image, or of a frame set it never saw. The poses of frame sets from before
    // its first (in flight when it attached, or overwritten in its 2-deep frame buffer while it
    // started: 11 once under the suite's load) have none, and it says how many.
    let images = ch["/camera/0"]["count"].as_u64().unwrap();
    let unseen_frames = report["frames_missed"].as_u64().unwrap();
    let without = report["poses_without_frames"].as_u64().unwrap();
    let before = report["poses_before_frames"].as_u64().unwrap();
    let first_image = got["first_log_time"]["/camera/0"].as_u64().unwrap();
    let times = got["joint_log_time"].as_object().unwrap();
    let before_first_image = times
        .values()
        .filter(|t| t.as_u64().unwrap() < first_image)
        .count() as u64;
    eprintln!(
        "{images} images, {poses} poses ({before_first_image} before the first image), \
         {unseen_frames} frame sets unseen"
    );
    // The recorder counts a pose as before its frames by sequence (older than the first frame
    // set it saw), the reader by log time (logged before the first image): a pose of an older
    // set may arrive just after that image, so the two differ by the frames in flight at the
    // attach at most (history 1 + up to 4; once 1 apart here).
    assert!(
        before_first_image <= before && before <= before_first_image + 5,
        "{before} poses before the recorder's first frame set, {before_first_image} logged before its first image: {report}"
    );
    // Frame sets it took but could not queue for the writer (behind, under load) are dropped
    // and counted too: no image, and not unseen.
    let queue_dropped = report["dropped"]["/handclay/frames"].as_u64().unwrap_or(0);
    assert!(
        images + unseen_frames + queue_dropped >= poses - before
            && without - before <= unseen_frames,
        "{images} images, {poses} poses ({before} before the first image), {unseen_frames} frame sets unseen, {queue_dropped} dropped: {report}"
    );
    assert!(
        before <= 15,
        "{before} poses before the first image (0.5 s of frames)"
    );
    assert!(got["metadata"]["handclay.rig"]["config"]
        .as_str()
        .unwrap()
        .contains("[fit]"));
    assert_eq!(report["dropped"].as_object().unwrap().len(), 0, "{report}");

    // Replay: every recorded pose refitted to the same 31 values.
    let rp = handclay_cmd(&["replay", "--json", "--out"])
        .arg(&r)
        .arg(&a)
        .output()
        .unwrap();
    assert!(
        rp.status.success(),
        "{}",
        String::from_utf8_lossy(&rp.stderr)
    );
    let rp: Value = serde_json::from_slice(&rp.stdout).unwrap();
    assert_eq!(rp["different"], 0, "{rp}");
    // Poses whose frame set is not in the file: exactly those the recorder counted (before its
    // first frame set, and of the sets it never saw: overwritten in its buffer while it waited
    // for CPU).
    let missing = rp["missing_frames"].as_u64().unwrap();
    let unseen = report["frames_missed"].as_u64().unwrap();
    assert_eq!(
        missing,
        report["poses_without_frames"].as_u64().unwrap(),
        "{rp}; the recorder: {report}"
    );
    assert!(
        unseen <= 10,
        "the recorder missed {unseen} frame sets at 30 Hz"
    );
    assert_eq!(rp["identical"].as_u64().unwrap() + missing, poses, "{rp}");
    let replayed = read_back(&r, false);
    let (live, again) = (
        got["joints"].as_object().unwrap(),
        replayed["joints"].as_object().unwrap(),
    );
    assert_eq!(again.len() as u64, poses - missing);
    for (seq, dof) in again {
        assert_eq!(
            Some(dof),
            live.get(seq),
            "pose {seq}: replayed /hand/joints differ"
        );
    }

    // A snapshot of one recorded frame: cameras, voxels, hand and clay in one PNG.
    let png = dir.join("snap.png");
    let seq = live.keys().next().unwrap().clone();
    let out = handclay_cmd(&["snapshot", "--seq", &seq, "--out"])
        .arg(&png)
        .arg(&a)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    assert!(
        info.width >= 3 * 640 && info.height >= 2 * 480,
        "{}x{}",
        info.width,
        info.height
    );
    let out = handclay_cmd(&["snapshot", "--seq", "999999", "--out"])
        .arg(&png)
        .arg(&a)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("no pose 999999"));

    // The killed recorder's file: the independent reader reads it to its last chunk, which is
    // less than a second old; replay names where it ends and salvages what is before.
    let got_k = read_back(&k, true);
    let last = got_k["last_log_time"]["/handclay/pose"]
        .as_u64()
        .expect("poses before the kill");
    let lost_s = killed_at.saturating_sub(last) as f64 * 1e-9;
    assert!(
        lost_s < 1.5,
        "the killed recording ends {lost_s:.2} s before the kill"
    );
    eprintln!("killed recorder: its file ends {lost_s:.2} s before the SIGKILL");
    let bad = handclay_cmd(&["replay"]).arg(&k).output().unwrap();
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        msg.contains("byte offset") && msg.contains("--salvage"),
        "{msg}"
    );
    let salvaged = handclay_cmd(&["replay", "--salvage", "--json"])
        .arg(&k)
        .output()
        .unwrap();
    assert!(
        salvaged.status.success(),
        "{}",
        String::from_utf8_lossy(&salvaged.stderr)
    );
    let s: Value = serde_json::from_slice(&salvaged.stdout).unwrap();
    assert!(
        s["identical"].as_u64().unwrap() > 30 && s["different"] == 0,
        "{s}"
    );

    // A truncated copy: a clear error naming the offset, no panic.
    let bytes = std::fs::read(&a).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let out = handclay_cmd(&["replay"]).arg(&cut).output().unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("bad record at byte offset"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn consumers_without_a_rig_or_with_bad_arguments_say_so() {
    let dir = std::env::temp_dir().join(format!("hcrecargs{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("x.mcap");
    let out = handclay_cmd(&["record", "--rig-id", "nosuchrig", "--out"])
        .arg(&f)
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("rig 'nosuchrig' is not running"), "{msg}");
    std::fs::write(&f, b"keep me").unwrap();
    let out = handclay_cmd(&["record", "--out"]).arg(&f).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    assert_eq!(std::fs::read(&f).unwrap(), b"keep me");
    let out = handclay_cmd(&["record", "--topics", "pose,bogus", "--rig-id", "x", "--out"])
        .arg(dir.join("y.mcap"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let out = handclay_cmd(&["replay"]).arg(&f).output().unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("not an MCAP file"), "{msg}");
    let out = handclay_cmd(&["replay", "--speed", "warp"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speed 'warp'"));
    // The rig's own recorder: checked before anything starts.
    let out = handclay_cmd(&["rig", "--duration", "1", "--record"])
        .arg(&f)
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(1) && msg.contains("exists"),
        "{msg}"
    );
    let cfg = dir.join("rig.toml");
    let rec = dir.join("r-{run}.mcap");
    std::fs::write(
        &cfg,
        format!(
            "[record]\nout = {:?}\ntopics = \"pose,bogus\"\n",
            rec.display().to_string()
        ),
    )
    .unwrap();
    let out = handclay_cmd(&["rig", "--duration", "1"])
        .arg(&cfg)
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(1) && msg.contains("[record] topics"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
