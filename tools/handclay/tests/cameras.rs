//! `handclay cameras`: an empty listing is not an error, a node that is not a camera is
//! listed with the reason, and `--device` refuses /dev/null by its capabilities.

mod command;

use command::{handclay, temp_folder};
use std::path::PathBuf;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn tmp(tag: &str) -> PathBuf {
    temp_folder("cameras", tag)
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

#[test]
fn grab_writes_a_configs_camera_images_in_the_background_layout() {
    let dir = tmp("grab");
    let scene = dir.join("scene");
    let o = handclay(&["sim", "--images", "--out", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // `source = "images"` stands in for cameras: grab reads it as the capture stage does.
    let cfg = dir.join("rig.toml");
    std::fs::write(
        &cfg,
        format!(
            "[capture]\nsource = \"images\"\nfolder = \"{}\"\n\n[capture.segment]\nbackground = \"{}\"\n",
            scene.display(),
            scene.join("background").display()
        ),
    )
    .unwrap();
    let out = dir.join("grabbed");
    let args = [
        "grab",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "2",
        "--interval-ms",
        "0",
    ];
    let o = handclay(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for cam in ["front", "side", "top", "front45"] {
        let pixels = |p: PathBuf| {
            let d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
            let mut r = d.read_info().unwrap();
            let mut buf = vec![0; r.output_buffer_size()];
            r.next_frame(&mut buf).unwrap();
            buf
        };
        let truth = pixels(scene.join("images").join(format!("{cam}.png")));
        assert_eq!(pixels(out.join(format!("{cam}.png"))), truth, "{cam}");
        assert_eq!(pixels(out.join(format!("{cam}-1.png"))), truth, "{cam}-1");
    }
    // A config without camera images is refused, naming the source.
    let sim_cfg = dir.join("sim.toml");
    std::fs::write(&sim_cfg, "[capture]\nsource = \"sim\"\n").unwrap();
    let o = handclay(&[
        "grab",
        "--config",
        sim_cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("no camera images to grab"),
        "{}",
        text(&o.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
