//! Fault injection against the supervised rig (issue 12): stages killed with SIGKILL at random
//! moments, a stage stopped with SIGSTOP (found by the hang deadline and replaced), a stage that
//! ignores the stop request and SIGTERM (ended by the ladder's SIGKILL), and the stages started
//! in other orders. Each run is bounded in time; the random-kill cycles and their seed come from
//! `HANDCLAY_KILL_CYCLES` / `HANDCLAY_KILL_SEED` (`scripts/faults.sh` runs 100).

mod harness;

use harness::*;
use std::time::{Duration, Instant};

/// A restarted process is back (a pose of a frame captured after its start; the clay: its
/// heartbeat) within this of its exit.
const RECOVERY_BOUND_MS: f64 = 1000.0;

/// Small deterministic generator (xorshift64*): the test's moments and victims from its seed.
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A rig config for fault runs: restarts enough for every cycle, the given extra lines.
fn fault_config(id: &str, extra: &str) -> std::path::PathBuf {
    let mut text = String::new();
    for stage in ["capture", "carve", "fit", "clay"] {
        text.push_str(&format!(
            "[{stage}.restart]\nwhen = \"on-failure\"\nmax_restarts = 1000\n"
        ));
    }
    text.push_str(extra);
    let path = std::env::temp_dir().join(format!("{id}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill on a pid the test just read from the supervisor's live children.
    assert_eq!(
        unsafe { libc::kill(pid as i32, sig) },
        0,
        "kill {pid} {sig}"
    );
}

/// Ends the rig with SIGTERM (its stop ladder) and returns its summary.
fn stop(child: std::process::Child) -> serde_json::Value {
    signal(child.id(), libc::SIGTERM);
    json_of(child)
}

#[test]
fn processes_killed_at_random_moments_are_back_within_a_second_and_lose_no_clay() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let cycles = env_u64("HANDCLAY_KILL_CYCLES", 8);
    let seed = env_u64("HANDCLAY_KILL_SEED", 0x5eed_0012);
    eprintln!("random kills: {cycles} cycles, seed {seed}");
    let id = run_id("chaos");
    let cfg = fault_config(&id, "");
    let child = spawn_rig(&id, &[cfg.to_str().unwrap()]);
    let sup = child.id();
    wait_for_children(sup, 4, Duration::from_secs(10));
    // Poses flowing and the hand tracked before the first kill.
    std::thread::sleep(Duration::from_secs(3));
    let mut draw = Draw(seed.max(1));
    let stages = ["capture", "carve", "fit", "clay"];
    let mut killed = [0u64; 4];
    for cycle in 0..cycles {
        // 0.6–1.6 s apart: every restart (0.1–0.3 s) is back before the next kill, so each
        // recovery is measured on its own.
        std::thread::sleep(Duration::from_millis(600 + draw.below(1000)));
        let k = draw.below(4) as usize;
        let t = Instant::now();
        let pid = loop {
            if let Some(p) = stage_child(sup, stages[k]) {
                break p;
            }
            assert!(
                t.elapsed() < Duration::from_secs(2),
                "cycle {cycle}: no live {} process",
                stages[k]
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        signal(pid, libc::SIGKILL);
        killed[k] += 1;
    }
    std::thread::sleep(Duration::from_millis(1500));
    let d = stop(child);
    for (k, stage) in stages.iter().enumerate() {
        let p = &d["processes"][stage];
        assert_eq!(p["restarts"], killed[k], "{stage}: {p}");
        assert_eq!(p["hangs"], 0, "{stage}: {p}");
    }
    assert!(d["failure"].is_null(), "{}", d["failure"]);
    let r = &d["recovery"];
    eprintln!(
        "recoveries {r}; killed (capture, carve, fit, clay) {killed:?}; clay steps lost {}; {} clay resumes: {}",
        d["clay_steps_lost"],
        killed[3],
        d["clay_resumed"]
    );
    assert_eq!(r["count"], cycles, "every restart came back: {r}");
    let max = r["max_ms"].as_f64().unwrap();
    assert!(max < RECOVERY_BOUND_MS, "a restart took {max} ms: {r}");
    // Nothing the clay published was lost by a restart, and it did sculpt (else the check
    // above is empty).
    assert_eq!(d["clay_steps_lost"], 0, "{}", d["clay_resumed"]);
    assert_eq!(
        d["clay_resumed"].as_array().unwrap().len() as u64,
        killed[3],
        "{}",
        d["clay_resumed"]
    );
    assert!(d["stale_files"].as_array().unwrap().is_empty());
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    let _ = std::fs::remove_file(&cfg);
    cleanup(&id);
}

#[test]
fn a_stopped_stage_is_found_by_its_deadline_and_one_ignoring_sigterm_is_killed_by_the_ladder() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("hang");
    let cfg = fault_config(
        &id,
        "[supervisor]\nhang_ms = 800\ngrace_ms = 500\nterm_ms = 500\n",
    );
    // The clay ignores the stop request and SIGTERM (fault injection in the stage runtime).
    let child = spawn_rig_with(
        &id,
        &[cfg.to_str().unwrap()],
        &[("HANDCLAY_FAULT", "clay:ignore-stop")],
    );
    let sup = child.id();
    wait_for_children(sup, 4, Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(3));
    // fit stops answering: it keeps its pid and its shared memory, but does nothing.
    let fit = stage_child(sup, "fit").expect("a fit process");
    signal(fit, libc::SIGSTOP);
    let t = Instant::now();
    let replaced = loop {
        if let Some(p) = stage_child(sup, "fit").filter(|p| *p != fit) {
            break p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(3),
            "the stopped fit was not replaced"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!(
        "fit {fit} stopped, {replaced} started after {:?}",
        t.elapsed()
    );
    assert!(!alive(fit), "the stopped fit still runs");
    std::thread::sleep(Duration::from_secs(2));
    let d = stop(child);
    let fit_report = &d["processes"]["fit"];
    assert_eq!(fit_report["hangs"], 1, "{fit_report}");
    assert_eq!(fit_report["restarts"], 1, "{fit_report}");
    let exits = fit_report["exits"].as_array().unwrap();
    assert!(
        exits[0].as_str().unwrap().starts_with("hung: killed"),
        "{exits:?}"
    );
    // Poses came back after the replacement.
    assert_eq!(d["recovery"]["count"], 1, "{}", d["recovery"]);
    // The clay ignored the stop request and SIGTERM: the ladder's SIGKILL ended it.
    assert_eq!(
        d["processes"]["clay"]["exits"],
        serde_json::json!(["signal 9"]),
        "{}",
        d["processes"]["clay"]
    );
    for stage in ["capture", "carve"] {
        assert_eq!(
            d["processes"][stage]["exits"],
            serde_json::json!(["exit code 0"]),
            "{stage}"
        );
    }
    assert!(d["stale_files"].as_array().unwrap().is_empty());
    assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
    let _ = std::fs::remove_file(&cfg);
    cleanup(&id);
}

#[test]
fn the_stages_start_in_any_order() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // Producers first (their first frames find nobody), and a shuffle; 0.4 s between starts.
    for order in [
        r#"["capture", "carve", "fit", "clay"]"#,
        r#"["fit", "capture", "clay", "carve"]"#,
    ] {
        let id = run_id("order");
        let cfg = fault_config(
            &id,
            &format!("[supervisor]\nstart_order = {order}\nstart_stagger_ms = 400\n"),
        );
        let d = json_of(spawn_rig(&id, &["--duration", "6", cfg.to_str().unwrap()]));
        eprintln!(
            "order {order}: {} poses, tracking {:.2}",
            d["poses"], d["tracking_fraction"]
        );
        assert!(d["poses"].as_u64().unwrap() >= 20, "order {order}: {d}");
        // The hand is tracked once all are up (a loaded machine's start-up takes its share).
        assert!(d["tracking_fraction"].as_f64().unwrap() >= 0.3, "{order}");
        for stage in ["capture", "carve", "fit", "clay"] {
            assert_eq!(
                d["processes"][stage]["exits"],
                serde_json::json!(["exit code 0"]),
                "order {order}: {stage} {}",
                d["processes"][stage]
            );
        }
        assert!(run_files(&id).is_empty(), "{:?}", run_files(&id));
        let _ = std::fs::remove_file(&cfg);
        cleanup(&id);
    }
}

/// `ipc-types/examples/slow_consumer.rs`, built by `cargo test --workspace` beside the binaries.
fn slow_consumer() -> std::path::PathBuf {
    let p = handclay()
        .parent()
        .unwrap()
        .join("examples")
        .join("slow_consumer");
    assert!(
        p.is_file(),
        "{} is not built: run `cargo test --workspace` (or `cargo build --examples -p handclay-ipc-types`)",
        p.display()
    );
    p
}

#[test]
fn a_consumer_still_attached_at_the_stop_is_named_and_its_leftovers_cleaned_by_the_next_start() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("attached");
    let rig = spawn_rig(&id, &["--duration", "5"]);
    wait_for_children(rig.id(), 4, Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(2));
    // A consumer that ignores the stop request: it holds each sample for a second and leaves
    // only when the supervisor is gone.
    let mut consumer = std::process::Command::new(slow_consumer())
        .args(["--rig-id", &id, "--sleep-ms", "1000"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let d = json_of(rig);
    let attached = d["attached_at_stop"].as_array().unwrap();
    assert_eq!(attached.len(), 1, "{attached:?}");
    assert!(
        attached[0].as_str().unwrap().contains("slow"),
        "{attached:?}"
    );
    assert!(d["stale_files"].as_array().unwrap().is_empty());
    assert!(consumer.wait().unwrap().success());
    // What the consumer left (iceoryx2's management segment) goes with the next start.
    assert_next_start_cleans(&id, "afterattached");
}
