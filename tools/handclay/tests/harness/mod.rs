//! What the tests that run a rig share: the binaries, run ids, the run's files, a rig started
//! with `--json` and its summary.
#![allow(dead_code)] // each test binary uses its own part

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;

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
    // The clay goes to the temp folder unless a test says where (the default is the cwd).
    let clay = std::env::temp_dir().join(format!("{id}-clay.obj"));
    Command::new(handclay())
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
