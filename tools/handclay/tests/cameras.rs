//! `handclay cameras`: an empty listing is not an error, a node that is not a camera is
//! listed with the reason, and `--device` refuses /dev/null by its capabilities.

use std::path::PathBuf;
use std::process::{Command, Output};

fn handclay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handclay"))
        .args(args)
        .output()
        .expect("runs handclay")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handclay-cameras-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn no_devices_is_a_listing_that_says_so() {
    let dir = tmp("empty");
    let d = dir.to_str().unwrap();
    let o = handclay(&["cameras", "--dev-dir", d]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        text(&o.stdout).trim(),
        format!("no cameras found ({d}/video* is empty)")
    );
    let o = handclay(&["cameras", "--json", "--dev-dir", d]);
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["cameras"], 0);
    assert_eq!(j["devices"], serde_json::json!([]));
    // The machine's own /dev: a listing, whatever it holds (this one has no cameras).
    let o = handclay(&["cameras"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let has_video = std::fs::read_dir("/dev")
        .unwrap()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().starts_with("video"));
    if !has_video {
        assert!(text(&o.stdout).contains("no cameras found (/dev/video* is empty)"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nodes_that_are_not_cameras_are_listed_with_the_reason() {
    let dir = tmp("nodes");
    std::fs::write(dir.join("video0"), b"").unwrap();
    let d = dir.to_str().unwrap();
    let o = handclay(&["cameras", "--dev-dir", d]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(
        out.contains("video0: not a camera: not a V4L2 device (VIDIOC_QUERYCAP failed"),
        "{out}"
    );
    assert!(out.contains("0 camera(s) of 1 video nodes"), "{out}");
    let o = handclay(&["cameras", "--json", "--dev-dir", d]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["cameras"], 0);
    assert!(j["devices"][0]["error"]
        .as_str()
        .unwrap()
        .starts_with("not a V4L2 device"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dev_null_is_refused_by_its_capabilities() {
    for extra in [&[][..], &["--json"][..]] {
        let mut args = vec!["cameras", "--device", "/dev/null"];
        args.extend_from_slice(extra);
        let o = handclay(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = text(&o.stderr);
        assert!(
            err.contains("/dev/null: not a V4L2 device (VIDIOC_QUERYCAP failed"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(o.stdout.is_empty());
    }
    let o = handclay(&["cameras", "--device", "/dev/no-such-video9"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("/dev/no-such-video9: open: no such device"));
}
