//! The stage binaries exist and answer `--help` (this test also makes `cargo test` build them
//! next to `handclay`, where the supervisor looks for them).

#[test]
fn every_stage_binary_runs() {
    for exe in [
        env!("CARGO_BIN_EXE_handclay-rig-capture"),
        env!("CARGO_BIN_EXE_handclay-rig-carve"),
        env!("CARGO_BIN_EXE_handclay-rig-fit"),
        env!("CARGO_BIN_EXE_handclay-rig-clay"),
    ] {
        let out = std::process::Command::new(exe)
            .arg("--help")
            .output()
            .unwrap();
        assert!(out.status.success(), "{exe}");
        assert!(String::from_utf8_lossy(&out.stdout).contains("--run-id"));
        let bad = std::process::Command::new(exe)
            .arg("--nonsense")
            .output()
            .unwrap();
        assert!(!bad.status.success(), "{exe} accepted an unknown argument");
    }
}
