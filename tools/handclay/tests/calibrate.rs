//! `handclay calibrate render` then `handclay calibrate --images`: every camera of a rig
//! recovered from rendered images of the marker cube (thesis4, poly6, random cameras; no
//! noise and σ = 3), checked against the true P independently of the tool's own report; and
//! the refusals: a missing image, an image without the target, a camera seeing one face only,
//! a coplanar target.

mod command;

use command::*;
use handclay_config::rig::{CameraEntry, Intrinsics, LookAt, RigFile};
use handclay_config::target::TargetFile;
use handclay_geometry::calibration::target::Target;
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::rng::Rng;
use nalgebra::{Matrix3x4, Vector3};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    temp_folder("calibrate", name)
}

fn the_box() -> Target {
    Target::from_file(&TargetFile::load_or_named("box").unwrap())
}

/// RMS (px) of the target's corners projected by `got` against `truth`.
fn truth_rms(got: &Matrix3x4<f64>, truth: &Camera, target: &Target) -> f64 {
    let mut sq = 0.0;
    for (_, _, x) in target.corners() {
        let h = got * x.push(1.0);
        let (u, v, _) = truth.project(&x).unwrap();
        sq += (h.x / h.z - u).powi(2) + (h.y / h.z - v).powi(2);
    }
    (sq / (4 * target.markers.len()) as f64).sqrt()
}

/// Renders `rig` (a name or file), calibrates from the images, and checks every camera: its
/// detected corners reproject ≤ 0.5 px (RMS), and the true corners through the recovered P land
/// ≤ 0.5 px (RMS) from where the true P puts them. Returns the tool's text report.
fn recovers(rig: &str, noise: f64, dir: &Path) -> String {
    let imgs = dir.join("images");
    let noise_s = noise.to_string();
    ok(&[
        "calibrate",
        "render",
        "--rig",
        rig,
        "--target",
        "box",
        "--out",
        s(&imgs),
        "--noise",
        &noise_s,
    ]);
    let out = dir.join("calibrated.toml");
    let truth = imgs.join("truth.json");
    let j: serde_json::Value = serde_json::from_str(&ok(&[
        "calibrate",
        "--images",
        s(&imgs),
        "--target",
        "box",
        "--out",
        s(&out),
        "--truth",
        s(&truth),
        "--json",
    ]))
    .unwrap();
    let want = rig_cameras(&RigFile::load_or_named(rig).unwrap()).unwrap();
    let got = RigFile::load(&out).unwrap();
    assert_eq!(got.camera.len(), want.len());
    let target = the_box();
    for cam in &want {
        let entry = got.camera.iter().find(|c| c.name == cam.name).unwrap();
        assert_eq!((entry.width, entry.height), (cam.width, cam.height));
        let p = Camera::from_entry(entry).unwrap().p;
        let t = truth_rms(&p, cam, &target);
        let report = j["cameras"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == cam.name.as_str())
            .unwrap();
        let rms = report["rms_px"].as_f64().unwrap();
        assert!(rms <= 0.5, "{rig} σ={noise} {}: rms {rms}", cam.name);
        assert!(t <= 0.5, "{rig} σ={noise} {}: truth rms {t}", cam.name);
        // The tool's own truth figure is the same computation.
        let tool = report["truth_rms_px"].as_f64().unwrap();
        assert!((tool - t).abs() < 1e-6, "{tool} vs {t}");
        assert!(report["faces"].as_array().unwrap().len() >= 2);
    }
    // And the text report, for the figures.
    ok(&[
        "calibrate",
        "--images",
        s(&imgs),
        "--target",
        "box",
        "--out",
        s(&out),
        "--truth",
        s(&truth),
    ])
}

#[test]
fn thesis4_is_recovered_with_and_without_noise_and_its_rig_is_usable() {
    let d = tmp("thesis4");
    let report = recovers("thesis4", 0.0, &d);
    println!("{report}");
    for cam in ["front", "side", "top", "front45"] {
        assert!(report.contains(cam), "{report}");
    }
    // The calibrated rig drives the simulator like a shipped one.
    let sim = d.join("sim");
    ok(&[
        "sim",
        "--rig",
        s(&d.join("calibrated.toml")),
        "--out",
        s(&sim),
    ]);
    assert!(sim.join("front45.png").exists());
    println!("{}", recovers("thesis4", 3.0, &tmp("thesis4-noise")));
}

#[test]
fn poly6_is_recovered_with_noise() {
    println!("{}", recovers("poly6", 3.0, &tmp("poly6")));
}

#[test]
fn random_cameras_are_recovered() {
    // Six cameras at random around the cube (350..500 mm, random focal length, principal point,
    // roll and image size), each placed where it sees two faces at 60° or less.
    let target = the_box();
    let mut rng = Rng::new(7);
    let mut cams = Vec::new();
    while cams.len() < 6 {
        let dir = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()).normalize();
        let eye = dir * rng.range(350.0, 500.0);
        let good = target
            .faces
            .iter()
            .filter(|f| (eye - f.origin).normalize().dot(&f.normal) > 0.5)
            .count();
        if good < 2 {
            continue;
        }
        let (w, h) = if rng.chance(0.5) {
            (640, 480)
        } else {
            (800, 600)
        };
        let f = rng.range(650.0, 900.0);
        let roll = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss());
        let up = dir.cross(&roll);
        cams.push(CameraEntry {
            name: format!("r{}", cams.len()),
            width: w,
            height: h,
            intrinsics: Some(Intrinsics {
                fx: f,
                fy: f * rng.range(0.98, 1.02),
                cx: w as f64 / 2.0 + rng.range(-20.0, 20.0),
                cy: h as f64 / 2.0 + rng.range(-20.0, 20.0),
            }),
            look_at: Some(LookAt {
                eye: eye.into(),
                target: [rng.range(-10.0, 10.0), rng.range(-10.0, 10.0), 0.0],
                up: up.into(),
            }),
            projection: None,
        });
    }
    let d = tmp("random");
    let rig = RigFile {
        name: "random6".into(),
        description: None,
        camera: cams,
    };
    let path = d.join("random6.toml");
    std::fs::write(&path, rig.to_toml()).unwrap();
    println!("{}", recovers(s(&path), 3.0, &d));
}

#[test]
fn missing_images_images_without_the_target_and_one_face_are_refused_by_camera() {
    let d = tmp("refused");
    let imgs = d.join("images");
    ok(&["calibrate", "render", "--rig", "thesis4", "--out", s(&imgs)]);
    let out = d.join("rig.toml");
    let e = fails(&[
        "calibrate",
        "--images",
        s(&imgs),
        "--target",
        "box",
        "--out",
        s(&out),
        "--cameras",
        "front,back",
    ]);
    assert!(e.contains("camera 'back': no image"), "{e}");
    let e = fails(&[
        "calibrate",
        "--images",
        s(&d.join("nowhere")),
        "--target",
        "box",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("no such folder"), "{e}");
    // The cube moved far out of every view: no markers in any image.
    let far = d.join("far.toml");
    let text = TargetFile::load_or_named("box").unwrap().to_toml();
    let moved = text.replace(
        "translation = [0.0, 0.0, 0.0]",
        "translation = [0.0, 0.0, 5000.0]",
    );
    assert_ne!(moved, text);
    std::fs::write(&far, moved).unwrap();
    let empty = d.join("empty");
    ok(&[
        "calibrate",
        "render",
        "--rig",
        "thesis4",
        "--target",
        s(&far),
        "--out",
        s(&empty),
    ]);
    let e = fails(&[
        "calibrate",
        "--images",
        s(&empty),
        "--target",
        "box",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("camera 'front': no marker of the target was found"),
        "{e}"
    );
    assert!(e.contains("4 of 4 cameras could not be calibrated"), "{e}");
    assert!(!out.exists(), "a rig was written");
    // A camera squarely in front of one face sees one plane only: named and refused, the others
    // still reported.
    let target = the_box();
    let f = &target.faces[0];
    let centre = f.origin + f.right * 50.0 + f.up * 50.0;
    let eye = centre + f.normal * 400.0;
    let mut rig = RigFile::load_or_named("thesis4").unwrap();
    rig.camera.push(CameraEntry {
        name: "square".into(),
        width: 640,
        height: 480,
        intrinsics: Some(Intrinsics {
            fx: 700.0,
            fy: 700.0,
            cx: 320.0,
            cy: 240.0,
        }),
        look_at: Some(LookAt {
            eye: eye.into(),
            target: centre.into(),
            up: f.up.into(),
        }),
        projection: None,
    });
    let rig_path = d.join("five.toml");
    std::fs::write(&rig_path, rig.to_toml()).unwrap();
    let five = d.join("five");
    ok(&[
        "calibrate",
        "render",
        "--rig",
        s(&rig_path),
        "--out",
        s(&five),
    ]);
    let o = handclay(&[
        "calibrate",
        "--images",
        s(&five),
        "--target",
        "box",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let (stdout, e) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(e.contains("1 of 5 cameras"), "{e}");
    assert!(
        e.contains("camera 'square'") && e.contains("one plane"),
        "{e}"
    );
    assert!(stdout.contains("front45"), "{stdout}");
}

#[test]
fn a_coplanar_target_is_refused() {
    let d = tmp("coplanar");
    let flat = d.join("flat.toml");
    std::fs::write(
        &flat,
        "name = \"flat\"\n[[face]]\nname = \"a\"\norigin = [0.0, 0.0, 0.0]\n\
         right = [1.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nsize = [100.0, 100.0]\n\
         [[face.marker]]\nid = 0\ncentre = [25.0, 25.0]\nsize = 30.0\n\
         [[face.marker]]\nid = 1\ncentre = [75.0, 75.0]\nsize = 30.0\n",
    )
    .unwrap();
    let e = fails(&["calibrate", "render", "--target", s(&flat), "--out", s(&d)]);
    assert!(e.contains("flat.toml") && e.contains("non-coplanar"), "{e}");
    let e = fails(&[
        "calibrate",
        "--images",
        s(&d),
        "--target",
        s(&flat),
        "--out",
        s(&d.join("r.toml")),
    ]);
    assert!(e.contains("non-coplanar"), "{e}");
    let e = fails(&[
        "calibrate",
        "--images",
        s(&d),
        "--out",
        s(&d.join("r.toml")),
    ]);
    assert!(e.contains("--target"), "{e}");
}
