use super::detect::{detect_markers, Detection};
use super::render::{render_target, TargetRender};
use super::target::Target;
use super::*;
use crate::camera::{calibrate_dlt, rig_cameras, Camera};
use crate::rigs;
use handclay_config::rig::{Intrinsics, LookAt};
use handclay_config::target::TargetFile;
use nalgebra::Vector3;

fn shipped_box() -> Target {
    Target::from_file(&TargetFile::load_or_named("box").unwrap())
}

fn thesis4() -> Vec<Camera> {
    let rig = rigs::shipped()
        .into_iter()
        .find(|r| r.name == "thesis4")
        .unwrap();
    rig_cameras(&rig).unwrap()
}

/// Largest distance of a detected corner from the true projection of its 3-D corner.
fn corner_error(cam: &Camera, target: &Target, found: &[Detection]) -> f64 {
    let mut worst: f64 = 0.0;
    for d in found {
        let m = target.marker(d.id).expect("a target id");
        for k in 0..4 {
            let (u, v, _) = cam.project(&m.corners[k]).unwrap();
            worst = worst.max((u - d.corners[k].0).hypot(v - d.corners[k].1));
        }
    }
    worst
}

/// Markers whose square faces the camera well enough to be read (cos > 0.3 and all corners
/// inside the image).
fn readable(cam: &Camera, target: &Target) -> Vec<u32> {
    let c = cam.centre().unwrap();
    target
        .markers
        .iter()
        .filter(|m| {
            let f = &target.faces[m.face];
            let mid = m.corners.iter().sum::<Vector3<f64>>() / 4.0;
            let cos = (c - mid).normalize().dot(&f.normal);
            let inside = m.corners.iter().all(|x| {
                let (u, v, _) = cam.project(x).unwrap();
                u > 2.0 && v > 2.0 && u < cam.width as f64 - 2.0 && v < cam.height as f64 - 2.0
            });
            cos > 0.3 && inside
        })
        .map(|m| m.id)
        .collect()
}

#[test]
fn markers_are_found_with_sub_pixel_corners_in_every_thesis4_camera() {
    let target = shipped_box();
    for cam in thesis4() {
        let img = render_target(&cam, &target, &TargetRender::default());
        let found = detect_markers(&img);
        let ids: Vec<u32> = found.iter().map(|d| d.id).collect();
        let want = readable(&cam, &target);
        for id in &want {
            assert!(
                ids.contains(id),
                "{}: marker {id} missed; found {ids:?}",
                cam.name
            );
        }
        // Nothing is found that is not there (every id is on a face the camera sees).
        let c = cam.centre().unwrap();
        for d in &found {
            let m = target.marker(d.id).unwrap();
            let f = &target.faces[m.face];
            assert!(
                (c - f.origin).dot(&f.normal) > 0.0,
                "{}: {}",
                cam.name,
                d.id
            );
        }
        let err = corner_error(&cam, &target, &found);
        assert!(err < 0.25, "{}: corner error {err:.3} px", cam.name);
    }
}

#[test]
fn cameras_are_recovered_from_rendered_images_with_and_without_noise() {
    let target = shipped_box();
    for noise in [0.0, 3.0] {
        for cam in thesis4() {
            let opts = TargetRender {
                noise,
                ..TargetRender::default()
            };
            let found = detect_markers(&render_target(&cam, &target, &opts));
            let fit = fit_camera(&target, &found).unwrap();
            assert!(fit.rms_px < 0.5, "{} σ={noise}: {fit:?}", cam.name);
            assert!(fit.faces.len() >= 2, "{}: {:?}", cam.name, fit.faces);
            assert!(fit.rejected.is_empty(), "{}: {:?}", cam.name, fit.rejected);
            // The true 3-D corners through the recovered P land where the true P puts them.
            let got = Camera {
                p: fit.p,
                ..cam.clone()
            };
            let mut sq = 0.0;
            for (_, _, x) in target.corners() {
                let (a, b) = (cam.project(&x).unwrap(), got.project(&x).unwrap());
                sq += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
            }
            let rms = (sq / (target.markers.len() * 4) as f64).sqrt();
            assert!(
                rms < 0.5,
                "{} σ={noise}: truth reprojects {rms:.3} px off",
                cam.name
            );
        }
    }
}

#[test]
fn one_face_or_no_markers_is_refused_by_name() {
    let target = shipped_box();
    assert_eq!(
        fit_camera(&target, &[]).unwrap_err(),
        CalibrationError::NoMarkers
    );
    let cam = &thesis4()[0];
    let found = detect_markers(&render_target(cam, &target, &TargetRender::default()));
    let face0 = target.marker(found[0].id).unwrap().face;
    let one_face: Vec<Detection> = found
        .iter()
        .filter(|d| target.marker(d.id).unwrap().face == face0)
        .cloned()
        .collect();
    let e = fit_camera(&target, &one_face).unwrap_err();
    assert!(matches!(e, CalibrationError::Coplanar { .. }), "{e}");
    assert!(e.to_string().contains("non-coplanar"), "{e}");
    let e = fit_camera(&target, &found[..1]).unwrap_err();
    assert!(
        matches!(e, CalibrationError::TooFewMarkers { markers: 1, .. }),
        "{e}"
    );
    // An empty backdrop has no markers in it.
    let empty = Target {
        faces: Vec::new(),
        ..target.clone()
    };
    assert!(detect_markers(&render_target(cam, &empty, &TargetRender::default())).is_empty());
}

#[test]
fn normalised_dlt_works_where_p34_equal_one_cannot() {
    // The world origin on the camera's principal plane: p34 = 0 for the true P.
    let k = Intrinsics {
        fx: 700.0,
        fy: 700.0,
        cx: 320.0,
        cy: 240.0,
    };
    let look = LookAt {
        eye: [400.0, 0.0, 0.0],
        target: [400.0, 300.0, 0.0],
        up: [0.0, 0.0, 1.0],
    };
    let cam = Camera::from_intrinsics_look_at("c", 640, 480, &k, &look).unwrap();
    let mut pts = Vec::new();
    let mut rng = crate::rng::Rng::new(3);
    for _ in 0..40 {
        let x = Vector3::new(
            rng.range(300.0, 500.0),
            rng.range(250.0, 350.0),
            rng.range(-80.0, 80.0),
        );
        let (u, v, _) = cam.project(&x).unwrap();
        pts.push(Correspondence {
            world: x,
            pixel: (u, v),
        });
    }
    assert!(calibrate_dlt(&pts)
        .map(|(_, rms)| rms > 1.0)
        .unwrap_or(true));
    let (p, rms) = calibrate_dlt_normalised(&pts).unwrap();
    assert!(rms < 1e-6, "{rms}");
    let got = Camera { p, ..cam.clone() };
    let d = got.decompose().unwrap();
    assert!((d.k[(0, 0)] - 700.0).abs() < 1e-4, "{}", d.k);
    assert!((d.centre - Vector3::new(400.0, 0.0, 0.0)).norm() < 1e-4);
    // Noisy pixels: the refinement lowers the error below the algebraic solution's.
    for c in &mut pts {
        c.pixel.0 += rng.gauss() * 0.5;
        c.pixel.1 += rng.gauss() * 0.5;
    }
    let (p, rms) = calibrate_dlt_normalised(&pts).unwrap();
    let (_, again) = crate::camera::refine_projection(&p, &pts, 20);
    assert!(rms < 0.8 && (again - rms).abs() < 1e-6, "{rms} {again}");
    // Coplanar points are refused.
    let flat: Vec<Correspondence> = pts
        .iter()
        .map(|c| Correspondence {
            world: Vector3::new(c.world.x, c.world.y, 0.0),
            ..*c
        })
        .collect();
    assert!(matches!(
        calibrate_dlt_normalised(&flat),
        Err(CameraError::Coplanar(_))
    ));
}

#[test]
fn the_marker_reads_its_rotation_and_corners_in_order() {
    // A camera rolled by 90°, 180°, 270° about its axis sees each marker turned, yet the
    // corners must come back in the target's order (checked against the true projections).
    let target = shipped_box();
    for up in [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]] {
        let k = Intrinsics {
            fx: 700.0,
            fy: 700.0,
            cx: 320.0,
            cy: 240.0,
        };
        let look = LookAt {
            eye: [400.0, 0.0, 0.0],
            target: [0.0, 0.0, 0.0],
            up,
        };
        let cam = Camera::from_intrinsics_look_at("rolled", 640, 480, &k, &look).unwrap();
        let found = detect_markers(&render_target(&cam, &target, &TargetRender::default()));
        assert!(found.len() >= 4, "{up:?}: {}", found.len());
        assert!(corner_error(&cam, &target, &found) < 0.25, "{up:?}");
    }
}

#[test]
fn occluded_markers_are_lost_alone_and_noise_finds_nothing() {
    let target = shipped_box();
    let cam = &thesis4()[2];
    let mut img = render_target(cam, &target, &TargetRender::default());
    let all = detect_markers(&img);
    // A grey bar (a finger, a stand) across the middle of the image.
    let (w, h) = (img.width as usize, img.height as usize);
    for y in h / 2 - 25..h / 2 + 25 {
        for x in 0..w {
            img.data[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[90, 80, 70]);
        }
    }
    let some = detect_markers(&img);
    assert!(
        some.len() < all.len() && some.len() >= 4,
        "{} of {}",
        some.len(),
        all.len()
    );
    for d in &some {
        let before = all.iter().find(|a| a.id == d.id).expect("no new ids");
        for k in 0..4 {
            let (a, b) = (before.corners[k], d.corners[k]);
            assert!((a.0 - b.0).hypot(a.1 - b.1) < 0.05, "{}: {a:?} {b:?}", d.id);
        }
    }
    let fit = fit_camera(&target, &some).unwrap();
    assert!(fit.rms_px < 0.5, "{fit:?}");
    // Random images of every size (down to 1×1) find nothing and do not panic.
    let mut rng = crate::rng::Rng::new(5);
    for (w, h) in [(1, 1), (3, 40), (16, 16), (97, 31), (320, 240)] {
        let mut img = crate::image::Rgb::new(w, h, [0; 3]);
        for v in img.data.iter_mut() {
            *v = (rng.next_u64() & 0xff) as u8;
        }
        assert!(detect_markers(&img).is_empty(), "{w}x{h}");
    }
}

#[test]
fn mutated_target_files_are_refused_or_render_and_detect_without_panicking() {
    // Every number of the shipped box, one at a time, replaced by an extreme value: the parser
    // refuses it or the target renders and is searched (tiny camera, no supersampling).
    let text = handclay_config::target::SHIPPED[0].1;
    let k = Intrinsics {
        fx: 70.0,
        fy: 70.0,
        cx: 32.0,
        cy: 24.0,
    };
    let look = LookAt {
        eye: [400.0, 0.0, 0.0],
        target: [0.0, 0.0, 0.0],
        up: [0.0, 0.0, 1.0],
    };
    let cam = Camera::from_intrinsics_look_at("tiny", 64, 48, &k, &look).unwrap();
    let numbers: Vec<(usize, usize)> = text
        .match_indices(|ch: char| ch.is_ascii_digit())
        .map(|(i, _)| i)
        .filter(|&i| {
            i == 0 || !text.as_bytes()[i - 1].is_ascii_digit() && text.as_bytes()[i - 1] != b'.'
        })
        .map(|i| {
            let end = text[i..]
                .find(|ch: char| !(ch.is_ascii_digit() || ch == '.'))
                .map_or(text.len(), |e| i + e);
            (i, end)
        })
        .filter(|&(i, _)| {
            text[..i]
                .rfind('\n')
                .is_some_and(|l| !text[l..i].contains('#'))
        })
        .collect();
    assert!(numbers.len() > 100, "{}", numbers.len());
    let (mut refused, mut rendered) = (0, 0);
    for &(i, end) in &numbers {
        for bad in [
            "1e308",
            "0.0",
            "-0.0",
            "1e-300",
            "nan",
            "-inf",
            "4294967295",
        ] {
            let mutated = format!("{}{bad}{}", &text[..i], &text[end..]);
            match TargetFile::parse(&mutated, "m.toml") {
                Err(_) => refused += 1,
                Ok(f) => {
                    let t = Target::from_file(&f);
                    let img = render_target(
                        &cam,
                        &t,
                        &TargetRender {
                            supersample: 1,
                            ..Default::default()
                        },
                    );
                    let found = detect_markers(&img);
                    let _ = fit_camera(&t, &found);
                    rendered += 1;
                }
            }
        }
    }
    assert!(refused > 0 && rendered > 0, "{refused} {rendered}");
}
