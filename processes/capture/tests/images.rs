//! Colour image folders segmented into silhouettes (both layouts, background model and chroma
//! key), and V4L2 probing refusing what is not a camera.

use handclay_capture::camera::images::ImageFolderSource;
use handclay_capture::camera::source::{
    SegmentMethod, SegmentSettings, SegmentedSource, Segmenter,
};
use handclay_capture::camera::v4l_device::{list_devices, probe};
use handclay_capture::camera::DeviceError;
use handclay_capture::segment::Cleanup;
use handclay_capture::FrameSource;
use handclay_geometry::camera::Camera;
use handclay_geometry::image::{Mask, Rgb};
use std::path::{Path, PathBuf};

const W: u32 = 48;
const H: u32 = 36;

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hc-capture-images-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cameras(names: &[&str]) -> Vec<Camera> {
    let rig = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    let p = handclay_geometry::camera::rig_cameras(&rig).unwrap()[0].p;
    names
        .iter()
        .map(|n| Camera {
            name: n.to_string(),
            width: W,
            height: H,
            p,
        })
        .collect()
}

/// A checkered backdrop with a little deterministic noise; a skin-coloured block over
/// x0..x0+12, 10..24 when `x0` is given.
fn scene(x0: Option<u32>, seed: u32) -> Rgb {
    let mut img = Rgb::new(W, H, [0; 3]);
    for y in 0..H {
        for x in 0..W {
            let base = if (x / 6 + y / 6) % 2 == 0 {
                [60, 90, 160]
            } else {
                [150, 150, 150]
            };
            let n = ((x * 7 + y * 13 + seed * 31) % 5) as i32 - 2;
            let mut c = base.map(|v: i32| (v + n) as u8);
            if let Some(x0) = x0 {
                if (x0..x0 + 12).contains(&x) && (10..24).contains(&y) {
                    c = [205, 150, 120];
                }
            }
            img.put(x as i64, y as i64, c);
        }
    }
    img
}

fn block(x0: u32) -> Mask {
    let mut m = Mask::new(W, H);
    for y in 10..24 {
        for x in x0..x0 + 12 {
            m.data[(y * W + x) as usize] = 255;
        }
    }
    m
}

fn settings(method: SegmentMethod) -> SegmentSettings {
    SegmentSettings {
        cleanup: Cleanup {
            min_area: 20,
            ..Cleanup::default()
        },
        ..SegmentSettings::new(method)
    }
}

fn write(img: &Rgb, p: &Path) {
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    img.write_png(p).unwrap();
}

#[test]
fn sim_layout_is_segmented_against_its_background_frames() {
    let dir = tmp("sim");
    let cams = cameras(&["b", "a"]);
    for (i, c) in ["a", "b"].iter().enumerate() {
        write(
            &scene(Some(8 + 20 * i as u32), 0),
            &dir.join(format!("images/{c}.png")),
        );
        write(&scene(None, 1), &dir.join(format!("background/{c}.png")));
        write(&scene(None, 2), &dir.join(format!("background/{c}-1.png")));
    }
    let frames = ImageFolderSource::open(&dir, &cams).unwrap();
    let seg = Segmenter::new(
        &settings(SegmentMethod::Background(dir.join("background"))),
        &cams,
    )
    .unwrap();
    let mut src = SegmentedSource::new(frames, seg, &cams);
    assert_eq!(src.len(), 1);
    assert!(!src.is_live());
    let mut masks = Vec::new();
    for _ in 0..3 {
        let info = src.next_frame(&mut masks).unwrap();
        assert_eq!(info.index, 0);
        assert!(info.truth.is_none());
        // Camera order: "b" (block at 28) first.
        let iou_b = handclay_capture::segment::iou(&masks[0], &block(28)).unwrap();
        let iou_a = handclay_capture::segment::iou(&masks[1], &block(8)).unwrap();
        assert!(iou_a > 0.95 && iou_b > 0.95, "IoU a {iou_a}, b {iou_b}");
    }
    // A camera without empty frames is refused, naming it.
    std::fs::remove_file(dir.join("background/b.png")).unwrap();
    let e = Segmenter::new(
        &settings(SegmentMethod::Background(dir.join("background"))),
        &cams,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("camera 'b'") && e.contains("no empty frame b.png"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn per_camera_folders_play_in_order_with_a_chroma_key() {
    let dir = tmp("folders");
    let cams = cameras(&["a", "b"]);
    let key = [40u8, 75, 190];
    for c in ["a", "b"] {
        for (k, x0) in [4u32, 20, 30].iter().enumerate() {
            let mut img = Rgb::new(W, H, key);
            for y in 10..24 {
                for x in *x0..x0 + 12 {
                    img.put(x as i64, y as i64, [205, 150, 120]);
                }
            }
            write(&img, &dir.join(format!("{c}/{k:04}.png")));
        }
    }
    let frames = ImageFolderSource::open(&dir, &cams).unwrap();
    let seg = Segmenter::new(
        &settings(SegmentMethod::ChromaKey {
            key,
            tolerance: 0.1,
        }),
        &cams,
    )
    .unwrap();
    let mut src = SegmentedSource::new(frames, seg, &cams);
    assert_eq!(src.len(), 3);
    let mut masks = Vec::new();
    for (k, x0) in [4u32, 20, 30, 4].iter().enumerate() {
        let info = src.next_frame(&mut masks).unwrap();
        assert_eq!(info.index, k % 3);
        assert_eq!(masks[0], block(*x0), "frame {k}");
    }
    src.seek(2);
    src.next_frame(&mut masks).unwrap();
    assert_eq!(masks[1], block(30));
    // A wrong size is refused at open.
    write(&Rgb::new(W + 1, H, key), &dir.join("b/0001.png"));
    let e = ImageFolderSource::open(&dir, &cams)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("camera 'b'") && e.contains("expected 48x36"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_folder_of_neither_layout_says_what_it_expected() {
    let dir = tmp("neither");
    std::fs::create_dir_all(dir.join("images")).unwrap();
    let e = ImageFolderSource::open(&dir, &cameras(&["a", "b"]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("images/<camera>.png"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dev_null_is_not_a_v4l2_device() {
    let e = probe(Path::new("/dev/null")).unwrap_err();
    assert!(matches!(e, DeviceError::NotV4l2 { .. }), "{e:?}");
    assert!(
        e.to_string()
            .starts_with("not a V4L2 device (VIDIOC_QUERYCAP failed"),
        "{e}"
    );
    let e = probe(Path::new("/dev/no-such-video")).unwrap_err();
    assert!(e.to_string().contains("no such device"), "{e}");
    // Only video<N> nodes are listed, in number order.
    let dir = tmp("dev");
    for n in ["video10", "video2", "videox", "null"] {
        std::fs::write(dir.join(n), b"").unwrap();
    }
    let names: Vec<String> = list_devices(&dir)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["video2", "video10"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
