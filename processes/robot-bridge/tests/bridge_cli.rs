//! The bridge binary's command line: help, and clear refusals before it attaches to anything.
//! (Having an integration test also makes `cargo test --workspace` build the binary, which
//! handclay's record test starts beside a running rig.)

use std::process::Command;

fn bridge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handclay-robot-bridge"))
}

#[test]
fn help_and_bad_input_are_answered_clearly() {
    let out = bridge().arg("--help").output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("--mapping"));
    let dir = std::env::temp_dir().join(format!("hcbridge{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "robot = 'r'\n[[joint]]\nname = 'a'\nsource = 'dof:elbow'\nmin = 0\nmax = 1\n",
    )
    .unwrap();
    let out = bridge().arg("--mapping").arg(&bad).output().unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("unknown DOF 'elbow'"), "{msg}");
    let good = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/robots/gripper.toml"
    );
    let out = bridge()
        .args(["--mapping", good, "--rig-id", "nosuchrig"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{msg}");
    assert!(msg.contains("rig 'nosuchrig' is not running"), "{msg}");
    let out = bridge()
        .args(["--mapping", "/no/such/file.toml"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/file.toml"));
    let _ = std::fs::remove_dir_all(&dir);
}
