use super::*;

#[test]
fn embedded_default_is_valid_and_round_trips() {
    let c = RigConfig::embedded_default();
    assert_eq!(c.rig.cameras, "thesis4");
    assert_eq!(c.rig.level, 8);
    assert!(c.clay.enabled);
    let again = RigConfig::parse(&c.to_toml(), "round-trip", None).unwrap();
    assert_eq!(again, c);
}

#[test]
fn errors_name_file_key_and_expectation() {
    let e = RigConfig::parse("[rig]\nlevle = 8\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.toml") && e.contains("levle"), "{e}");
    let e = RigConfig::parse("[rig]\nlevel = 12\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rig.level") && e.contains("expected 4..=9"),
        "{e}"
    );
    let e = RigConfig::parse("[rig]\ncameras = \"nope.toml\"\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rig.cameras") && e.contains("no such file"),
        "{e}"
    );
    let e = RigConfig::parse(
        "[capture]\ndropout_period = 10\ndropout_frames = 10\n",
        "x.toml",
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("capture.dropout_frames"), "{e}");
    // The embedded default's losses are also a user file's default.
    let (a, b) = (
        RigConfig::parse("", "empty.toml", None).unwrap().capture,
        RigConfig::embedded_default().capture,
    );
    assert_eq!(
        (a.dropout_period, a.dropout_frames),
        (b.dropout_period, b.dropout_frames)
    );
    let e = RigConfig::parse("[capture]\nsource = \"png\"\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("capture.folder") && e.contains("missing"), "{e}");
    let e = RigConfig::parse("[fit]\ncpu = 999\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("fit.cpu"), "{e}");
    let e = RigConfig::parse("[clay]\nkind = \"clay\"\n", "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("kind") && e.contains("volume"), "{e}");
}

#[test]
fn png_folder_camera_count_must_match_the_rig() {
    let dir = std::env::temp_dir().join(format!("hc-rigcfg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let m = handclay_geometry::image::Mask::new(640, 480);
    for cam in ["front", "side", "top"] {
        std::fs::create_dir_all(dir.join(cam)).unwrap();
        m.write_png(&dir.join(cam).join("0000.png")).unwrap();
    }
    let text = format!(
        "[capture]\nsource = \"png\"\nfolder = \"{}\"\n",
        dir.display()
    );
    let e = RigConfig::parse(&text, "x.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("capture.folder") && e.contains("3 camera folders") && e.contains("4 cameras"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn camera_sources_name_the_key_camera_and_device() {
    let err = |text: &str| {
        RigConfig::parse(text, "x.toml", None)
            .unwrap_err()
            .to_string()
    };
    let key = "[capture]\nsource = \"v4l\"\n[capture.segment]\nchroma_key = [40, 75, 190]\n";
    let e = err(&format!("{key}[capture.v4l]\ndevices = [\"/dev/null\"]\n"));
    assert!(
        e.contains("capture.v4l.devices") && e.contains("1 devices for 4 cameras"),
        "{e}"
    );
    let four = "devices = [\"/dev/null\", \"/dev/zero\", \"/dev/full\", \"/dev/no-such-video\"]";
    let e = err(&format!("{key}[capture.v4l]\n{four}\n"));
    assert!(
        e.contains("capture.v4l.devices")
            && e.contains("camera 'front': /dev/null: not a V4L2 device"),
        "{e}"
    );
    let e = err(&format!("{key}[capture.v4l]\n{four}\nformat = \"h264\"\n"));
    assert!(e.contains("h264") && e.contains("mjpeg"), "{e}");
    let e = err(&format!("{key}[capture.v4l]\n{four}\ntimeout_ms = 5000\n"));
    assert!(e.contains("capture.v4l.timeout_ms"), "{e}");
    let e = err("[capture]\nsource = \"v4l\"\n");
    assert!(
        e.contains("capture.segment") && e.contains("missing"),
        "{e}"
    );
    let e = err("[capture]\nsource = \"images\"\n");
    assert!(e.contains("capture.folder") && e.contains("missing"), "{e}");
    let dir = std::env::temp_dir().join(format!("hc-rigcfg-images-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("background")).unwrap();
    let e = err(&format!(
        "[capture]\nsource = \"images\"\nfolder = \"{}\"\n[capture.segment]\nbackground = \"{}\"\n",
        dir.display(),
        dir.join("background").display()
    ));
    assert!(e.contains("capture.folder"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
    // The new tables survive the resolved config handed to the stages.
    let mut c = RigConfig::embedded_default();
    c.capture.v4l.devices = vec!["/dev/video0".into()];
    c.capture.v4l.fps = Some(60.0);
    c.capture.segment.chroma_key = Some([1, 2, 3]);
    c.capture.segment.model = handclay_capture::camera::settings::ModelSetting::Classic;
    c.capture.segment.relearn_at_start = true;
    let again: RigConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(again, c);
    // The adaptive model's keys: named when out of range, unknown ones refused.
    let seg = |extra: &str| {
        err(&format!(
            "[capture]\nsource = \"v4l\"\n[capture.segment]\nchroma_key = [40, 75, 190]\n{extra}\n[capture.v4l]\n{four}\n"
        ))
    };
    for (line, key) in [
        ("adapt_rate = 2.0", "capture.segment.adapt_rate"),
        ("min_shadow = -0.1", "capture.segment.min_shadow"),
        ("relearn_frames = 0", "capture.segment.relearn_frames"),
        ("unchanged = 0.0", "capture.segment.unchanged"),
    ] {
        let e = seg(line);
        assert!(e.contains(key), "{line}: {e}");
    }
    let e = seg("model = \"mog2\"");
    assert!(e.contains("mog2") && e.contains("adaptive"), "{e}");
}

#[test]
fn supervisor_times_and_start_orders_are_checked() {
    for (text, key) in [
        (
            "[supervisor]\nhang_ms = 9000000000000000000\n",
            "supervisor.hang_ms",
        ),
        (
            "[fit.restart]\nbackoff_ms = 9000000000000000000\n",
            "fit.restart.backoff_ms",
        ),
        (
            "[supervisor]\nstart_order = [\"fit\", \"fit\", \"carve\", \"capture\"]\n",
            "start_order",
        ),
        (
            "[supervisor]\nstart_order = [\"fit\", \"clay\", \"carve\", \"captur\"]\n",
            "'captur'",
        ),
    ] {
        let e = RigConfig::parse(text, "x.toml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{text}: {e}");
    }
    let c = RigConfig::parse(
        "[supervisor]\nstart_order = [\"capture\", \"carve\", \"fit\", \"clay\"]\n",
        "x.toml",
        None,
    )
    .unwrap();
    assert_eq!(c.supervisor.start_order[0], "capture");
}
