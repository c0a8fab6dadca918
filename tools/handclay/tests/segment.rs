//! `handclay sim --images` then `handclay segment`: silhouettes from rendered camera images
//! (textured backdrop, soft shadow, sensor noise σ = 3) against the exact silhouettes.

mod command;

use command::*;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    temp_folder("segment", name)
}

/// RGB8 pixels of a PNG written by `sim --images`.
fn rgb(p: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", p.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn grey(p: &Path) -> Vec<u8> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    buf.truncate(info.buffer_size());
    buf
}

/// `sim --images` into `dir`, then `segment --json` against its silhouettes: IoU per camera.
fn sim_and_segment(dir: &Path, sim_args: &[&str], seg_args: &[&str]) -> Vec<(String, f64)> {
    let mut args = vec!["sim", "--images", "--out", s(dir)];
    args.extend_from_slice(sim_args);
    ok(&args);
    let (bg, img, out) = (dir.join("background"), dir.join("images"), dir.join("seg"));
    let mut args = vec![
        "segment",
        "--images",
        s(&img),
        "--out",
        s(&out),
        "--truth",
        s(dir),
        "--json",
    ];
    if !seg_args.contains(&"--chroma-key") {
        args.extend_from_slice(&["--background", s(&bg)]);
    }
    args.extend_from_slice(seg_args);
    let v: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
    let ious: Vec<(String, f64)> = v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["camera"].as_str().unwrap().to_string(),
                c["iou"].as_f64().unwrap(),
            )
        })
        .collect();
    eprintln!("{sim_args:?} {seg_args:?}: {ious:?}");
    for (cam, _) in &ious {
        // The written silhouette is the 0/255 greyscale `carve` reads.
        let m = grey(&out.join(format!("{cam}.png")));
        assert!(m.iter().all(|&v| v == 0 || v == 255));
        assert!(m.iter().filter(|&&v| v == 255).count() > 500, "{cam}");
    }
    ious
}

/// Pixels outside the true silhouette where the camera image is at most 75 % as bright as the
/// empty frame: the hand's shadow (noise alone never darkens a pixel by a quarter).
fn shadowed_pixels(dir: &Path, cam: &str) -> usize {
    let (w, h, img) = rgb(&dir.join(format!("images/{cam}.png")));
    let (bw, bh, bg) = rgb(&dir.join(format!("background/{cam}.png")));
    assert_eq!((w, h), (bw, bh));
    let truth = grey(&dir.join(format!("{cam}.png")));
    (0..(w * h) as usize)
        .filter(|&k| {
            let sum = |d: &[u8]| d[k * 3..k * 3 + 3].iter().map(|&v| v as f64).sum::<f64>();
            truth[k] == 0 && sum(&img) < 0.75 * sum(&bg)
        })
        .count()
}

#[test]
fn pose_h_on_thesis4_with_shadow_and_noise_segments_to_098() {
    let d = tmp("pose-h");
    let ious = sim_and_segment(&d, &["--pose", "Pose-H", "--rig", "thesis4"], &[]);
    assert_eq!(ious.len(), 4);
    for (cam, iou) in &ious {
        assert!(*iou >= 0.98, "{cam}: IoU {iou}");
        assert!(shadowed_pixels(&d, cam) > 300, "{cam}: no shadow to resist");
    }
    // Three empty frames per camera, each its own noise draw.
    let a = rgb(&d.join("background/front.png")).2;
    let b = rgb(&d.join("background/front-1.png")).2;
    assert!(d.join("background/front-2.png").is_file());
    assert_ne!(a, b);
    // The same seed renders the same images.
    let again = tmp("pose-h-again");
    ok(&["sim", "--images", "--pose", "Pose-H", "--out", s(&again)]);
    assert_eq!(
        rgb(&d.join("images/top.png")).2,
        rgb(&again.join("images/top.png")).2
    );
    // The IoU is measured against the truth: another pose's silhouettes score far lower.
    ok(&["sim", "--pose", "Pose-C", "--out", s(&again)]);
    let o = ok(&[
        "segment",
        "--background",
        s(&d.join("background")),
        "--images",
        s(&d.join("images")),
        "--out",
        s(&d.join("seg")),
        "--truth",
        s(&again),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert!(v["min_iou"].as_f64().unwrap() < 0.95, "{o}");
}

#[test]
fn a_random_pose_on_poly6_with_one_empty_frame_segments_to_098() {
    let d = tmp("poly6");
    let poses = d.join("poses.toml");
    std::fs::write(
        &poses,
        "[[pose]]\nname = \"mixed\"\nthumb_cm_flex = 20.0\nthumb_ip = 15.0\n\
         index_mp_flex = 25.0\nindex_pip = 10.0\nmiddle_pip = 40.0\nmiddle_dip = 26.7\n\
         ring_mp_abd = -5.0\nlittle_mp_flex = 45.0\nlittle_pip = 20.0\nlittle_dip = 13.3\n\
         wrist_rx = 15.0\nwrist_rz = -20.0\nwrist_tx = 12.0\n",
    )
    .unwrap();
    let ious = sim_and_segment(
        &d,
        &[
            "--pose",
            "mixed",
            "--poses",
            s(&poses),
            "--rig",
            "poly6",
            "--seed",
            "7",
            "--background-frames",
            "1",
        ],
        &[],
    );
    assert_eq!(ious.len(), 6);
    for (cam, iou) in &ious {
        assert!(*iou >= 0.98, "{cam}: IoU {iou}");
    }
}

#[test]
fn chroma_key_on_the_blue_board_segments_to_098() {
    let d = tmp("blue");
    let ious = sim_and_segment(
        &d,
        &["--pose", "Pose-G", "--rig", "ortho3", "--backdrop", "blue"],
        &["--chroma-key", "40,75,190"],
    );
    assert_eq!(ious.len(), 3);
    for (cam, iou) in &ious {
        assert!(*iou >= 0.98, "{cam}: IoU {iou}");
        assert!(shadowed_pixels(&d, cam) > 300, "{cam}: no shadow to resist");
    }
}

#[test]
fn missing_files_sizes_and_non_pngs_are_clear_errors() {
    let d = tmp("errors");
    ok(&["sim", "--images", "--rig", "ortho3", "--out", s(&d)]);
    let (bg, img, out) = (d.join("background"), d.join("images"), d.join("seg"));
    let seg = |extra: &[&str]| {
        let mut a = vec![
            "segment",
            "--background",
            s(&bg),
            "--images",
            s(&img),
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        fails(&a)
    };
    let cam = std::fs::read_dir(&img)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .min()
        .unwrap();
    let stem = cam.trim_end_matches(".png").to_string();
    // A camera with no empty frame.
    std::fs::rename(bg.join(&cam), d.join("moved.png")).unwrap();
    let e = seg(&[]);
    assert!(
        e.contains(&format!("camera '{stem}'")) && e.contains("no empty frame"),
        "{e}"
    );
    // An empty frame of another size.
    let small = png::Encoder::new(std::fs::File::create(bg.join(&cam)).unwrap(), 8, 6);
    let mut small = {
        let mut enc = small;
        enc.set_color(png::ColorType::Rgb);
        enc.write_header().unwrap()
    };
    small.write_image_data(&[90; 8 * 6 * 3]).unwrap();
    drop(small);
    let e = seg(&[]);
    assert!(e.contains("8x6") && e.contains("640x480"), "{e}");
    std::fs::rename(d.join("moved.png"), bg.join(&cam)).unwrap();
    // A camera image that is not a PNG.
    std::fs::write(img.join("extra.png"), b"\xff\xd8\xff\xe0 a JPEG").unwrap();
    let e = seg(&[]);
    assert!(e.contains("extra.png") && e.contains("JPEG"), "{e}");
    std::fs::remove_file(img.join("extra.png")).unwrap();
    // No images, no background, a bad key, a missing truth.
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = fails(&[
        "segment",
        "--background",
        s(&bg),
        "--images",
        s(&empty),
        "--out",
        s(&out),
    ]);
    assert!(e.contains("no camera images"), "{e}");
    let e = fails(&["segment", "--images", s(&img), "--out", s(&out)]);
    assert!(e.contains("--background"), "{e}");
    let e = fails(&[
        "segment",
        "--images",
        s(&img),
        "--out",
        s(&out),
        "--chroma-key",
        "1,2",
    ]);
    assert!(e.contains("R,G,B"), "{e}");
    let e = seg(&["--truth", s(&empty)]);
    assert!(e.contains(&format!("{stem}.png")), "{e}");
    // And with everything in place it works.
    ok(&[
        "segment",
        "--background",
        s(&bg),
        "--images",
        s(&img),
        "--out",
        s(&out),
    ]);
}
