//! What the tests that run a rig share: the binaries, run ids, the run's files, a rig started
//! with `--json` and its summary.
#![allow(dead_code)] // each test binary uses its own part

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The rigs run one at a time: two at once on 2 cores would measure each other.
pub static SERIAL: Mutex<()> = Mutex::new(());

pub fn handclay() -> PathBuf {
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_handclay"));
    let dir = exe.parent().unwrap();
    for b in [
        "handclay-rig-capture",
        "handclay-rig-carve",
        "handclay-rig-fit",
        "handclay-rig-clay",
    ] {
        assert!(
            dir.join(b).is_file(),
            "{b} is not built next to {}: run `cargo test --workspace` (or `cargo build -p handclay-rig-node`) first",
            exe.display()
        );
    }
    exe
}

pub fn run_id(tag: &str) -> String {
    format!("hctest{}{tag}", std::process::id())
}

/// Every file of a run (by its iceoryx2 prefix) in /dev/shm and /tmp/iceoryx2.
pub fn run_files(run_id: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, prefix, out);
            } else if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(p);
            }
        }
    }
    let prefix = format!("{run_id}_");
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), &prefix, &mut out);
    walk(Path::new("/tmp/iceoryx2"), &prefix, &mut out);
    out
}

pub fn spawn_rig(id: &str, extra: &[&str]) -> Child {
    spawn_rig_with(id, extra, &[])
}

/// With environment variables for the stages too (e.g. `HANDCLAY_FAULT`).
pub fn spawn_rig_with(id: &str, extra: &[&str], env: &[(&str, &str)]) -> Child {
    // The clay goes to the temp folder unless a test says where (the default is the cwd).
    let clay = std::env::temp_dir().join(format!("{id}-clay.obj"));
    Command::new(handclay())
        .envs(env.iter().copied())
        .args(["rig", "--json", "--run-id", id, "--export"])
        .arg(&clay)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("starting handclay rig")
}

pub fn json_of(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "handclay rig failed: {:?}",
        out.status
    );
    serde_json::from_slice(&out.stdout).expect("the summary is JSON")
}

/// Direct children of `pid` (all threads), from /proc.
pub fn children(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for t in rd.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("children")) {
                v.extend(s.split_whitespace().filter_map(|x| x.parse::<u32>().ok()));
            }
        }
    }
    v
}

/// The executable's file name (argv[0]; /proc/<pid>/comm is cut at 15 characters).
pub fn comm(pid: u32) -> String {
    let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let argv0 = cmd.split(|b| *b == 0).next().unwrap_or(&[]);
    let s = String::from_utf8_lossy(argv0).to_string();
    s.rsplit('/').next().unwrap_or("").to_string()
}

/// Alive = exists and is not a zombie.
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => {
            let state = s.rsplit(')').next().unwrap_or("").split_whitespace().next();
            state != Some("Z") && state != Some("X")
        }
        Err(_) => false,
    }
}

pub fn wait_for_children(sup: u32, n: usize, limit: Duration) -> Vec<u32> {
    let t = Instant::now();
    loop {
        let c = children(sup);
        if c.len() >= n || t.elapsed() > limit {
            return c;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run's clay and the logs the supervisor keeps after a restart.
pub fn cleanup(id: &str) {
    let tmp = std::env::temp_dir();
    let _ = std::fs::remove_file(tmp.join(format!("{id}-clay.obj")));
    let _ = std::fs::remove_dir_all(tmp.join(format!("handclay-{id}")));
}

/// The live process of `stage` under the supervisor `sup`.
pub fn stage_child(sup: u32, stage: &str) -> Option<u32> {
    let bin = format!("handclay-rig-{stage}");
    children(sup)
        .into_iter()
        .find(|p| comm(*p) == bin && alive(*p))
}

/// A short rig run under a new id (`tag`) must report the dead run `id` cleaned and leave none
/// of its files; then both runs' leftovers are removed.
pub fn assert_next_start_cleans(id: &str, tag: &str) {
    let next = run_id(tag);
    let report = json_of(spawn_rig(&next, &["--duration", "1"]));
    let cleaned = report["dead_runs_cleaned"].as_array().unwrap();
    assert!(
        cleaned.iter().any(|c| c.as_str().unwrap().contains(id)),
        "{cleaned:?}"
    );
    assert!(run_files(id).is_empty(), "{:?}", run_files(id));
    cleanup(id);
    cleanup(&next);
}
