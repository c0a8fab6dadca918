//! Running the `handclay` binary from a test: its output, a success or a clear failure (never
//! a panic), and a fresh temporary folder per test.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn handclay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handclay"))
        .args(args)
        .output()
        .expect("runs handclay")
}

/// Stdout of a run that must succeed.
pub fn ok(args: &[&str]) -> String {
    let o = handclay(args);
    assert!(
        o.status.success(),
        "handclay {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Stderr of a run that must fail with a message, not a panic.
pub fn fails(args: &[&str]) -> String {
    let o = handclay(args);
    assert!(!o.status.success(), "handclay {args:?} succeeded");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// An empty folder `handclay-SUITE-PID-NAME` in the temporary directory.
pub fn temp_folder(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handclay-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
