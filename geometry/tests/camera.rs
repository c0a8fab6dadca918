//! Cameras: look-at construction, decomposition, and DLT calibration from exact and noisy
//! correspondences, refusing degenerate input.

use handclay_config::rig::{Intrinsics, LookAt, RigFile};
use handclay_geometry::camera::{calibrate_dlt, rig_cameras, Camera, CameraError, Correspondence};
use handclay_geometry::Point;
use nalgebra::Vector3;

fn test_camera() -> Camera {
    Camera::from_intrinsics_look_at(
        "c",
        640,
        480,
        &Intrinsics {
            fx: 700.0,
            fy: 690.0,
            cx: 330.0,
            cy: 235.0,
        },
        &LookAt {
            eye: [300.0, 200.0, 150.0],
            target: [0.0, 10.0, -5.0],
            up: [0.0, 0.0, 1.0],
        },
    )
    .unwrap()
}

/// A deterministic pseudo-random sequence (no extra crates): xorshift.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn box_points(cam: &Camera, n: usize, rng: &mut Rng) -> Vec<Correspondence> {
    (0..n)
        .map(|_| {
            let w = Vector3::new(
                rng.next() * 200.0 - 100.0,
                rng.next() * 200.0 - 100.0,
                rng.next() * 200.0 - 100.0,
            );
            let (u, v, _) = cam.project(&w).unwrap();
            Correspondence {
                world: w,
                pixel: (u, v),
            }
        })
        .collect()
}

fn normalised(p: &nalgebra::Matrix3x4<f64>) -> nalgebra::Matrix3x4<f64> {
    p / p[(2, 3)]
}

#[test]
fn look_at_projects_target_to_principal_point() {
    let cam = test_camera();
    let (u, v, d) = cam.project(&Point::new(0.0, 10.0, -5.0)).unwrap();
    assert!((u - 330.0).abs() < 1e-9 && (v - 235.0).abs() < 1e-9);
    let dist: f64 = (Vector3::new(300.0, 200.0, 150.0) - Vector3::new(0.0, 10.0, -5.0)).norm();
    assert!((d - dist).abs() < 1e-9);
    // World up appears up in the image (smaller v).
    let (_, v_up, _) = cam.project(&Point::new(0.0, 10.0, 20.0)).unwrap();
    assert!(v_up < v);
    // Behind the camera: None.
    assert!(cam.project(&Point::new(600.0, 390.0, 305.0)).is_none());
    let d = cam.decompose().unwrap();
    assert!((d.k[(0, 0)] - 700.0).abs() < 1e-9 && (d.k[(1, 1)] - 690.0).abs() < 1e-9);
    assert!((d.k[(0, 2)] - 330.0).abs() < 1e-9 && (d.k[(1, 2)] - 235.0).abs() < 1e-9);
    assert!((d.centre - Vector3::new(300.0, 200.0, 150.0)).norm() < 1e-9);
    assert!((d.r.determinant() - 1.0).abs() < 1e-12);
}

#[test]
fn dlt_recovers_known_camera_exactly() {
    let cam = test_camera();
    let pts = box_points(&cam, 12, &mut Rng(7));
    let (p, rms) = calibrate_dlt(&pts).unwrap();
    assert!(rms < 1e-6, "rms {rms}");
    let (a, b) = (normalised(&p), normalised(&cam.p));
    assert!((a - b).norm() / b.norm() < 1e-9, "{a} vs {b}");
    let d = Camera {
        name: "x".into(),
        width: 640,
        height: 480,
        p,
    }
    .decompose()
    .unwrap();
    assert!((d.centre - Vector3::new(300.0, 200.0, 150.0)).norm() < 1e-6);
}

#[test]
fn dlt_from_noisy_correspondences() {
    let cam = test_camera();
    let mut rng = Rng(42);
    let mut pts = box_points(&cam, 60, &mut rng);
    let sigma = 0.5;
    for c in &mut pts {
        c.pixel.0 += rng.gauss() * sigma;
        c.pixel.1 += rng.gauss() * sigma;
    }
    let (p, rms) = calibrate_dlt(&pts).unwrap();
    println!(
        "noisy DLT: sigma {sigma} px per axis, RMS reprojection {rms:.3} px over {} points",
        pts.len()
    );
    // RMS of 2-D residuals after fitting 11 parameters: ≈ sigma·sqrt(2·(1 − 11/120)).
    assert!(rms > 0.4 * sigma && rms < 1.6 * sigma, "rms {rms}");
    let fitted = Camera {
        name: "x".into(),
        width: 640,
        height: 480,
        p,
    };
    let d = fitted.decompose().unwrap();
    assert!(
        (d.centre - Vector3::new(300.0, 200.0, 150.0)).norm() < 5.0,
        "centre {:?}",
        d.centre
    );
    // The fitted camera reprojects fresh points within a pixel or two of the true one.
    for c in box_points(&cam, 20, &mut Rng(99)) {
        let (u, v, _) = fitted.project(&c.world).unwrap();
        assert!((u - c.pixel.0).hypot(v - c.pixel.1) < 2.0);
    }
}

#[test]
fn dlt_refuses_degenerate_input() {
    let cam = test_camera();
    let pts = box_points(&cam, 12, &mut Rng(3));
    assert_eq!(
        calibrate_dlt(&pts[..5]).unwrap_err(),
        CameraError::TooFewPoints(5)
    );
    let mut nan = pts.clone();
    nan[4].world.y = f64::NAN;
    assert_eq!(calibrate_dlt(&nan).unwrap_err(), CameraError::NotFinite(4));
    let mut inf = pts.clone();
    inf[2].pixel.0 = f64::INFINITY;
    assert_eq!(calibrate_dlt(&inf).unwrap_err(), CameraError::NotFinite(2));
    // All points on the plane z = 7.
    let planar: Vec<Correspondence> = pts
        .iter()
        .map(|c| {
            let w = Vector3::new(c.world.x, c.world.y, 7.0);
            let (u, v, _) = cam.project(&w).unwrap();
            Correspondence {
                world: w,
                pixel: (u, v),
            }
        })
        .collect();
    assert!(matches!(
        calibrate_dlt(&planar),
        Err(CameraError::Coplanar(_))
    ));
    // Collinear.
    let line: Vec<Correspondence> = (0..8)
        .map(|i| {
            let w = Vector3::new(i as f64 * 10.0, i as f64 * 5.0, -(i as f64));
            let (u, v, _) = cam.project(&w).unwrap();
            Correspondence {
                world: w,
                pixel: (u, v),
            }
        })
        .collect();
    assert!(matches!(
        calibrate_dlt(&line),
        Err(CameraError::Coplanar(_))
    ));
    // Duplicated points: 6 rows but only 2 distinct 3-D points.
    let dup: Vec<Correspondence> = (0..6).map(|i| pts[i % 2]).collect();
    assert!(calibrate_dlt(&dup).is_err());
}

#[test]
fn shipped_rigs_are_what_the_generator_writes() {
    for rig in handclay_geometry::rigs::shipped() {
        let text = handclay_config::embedded::rig(&rig.name)
            .unwrap_or_else(|| panic!("{} not shipped", rig.name));
        let parsed = RigFile::parse(text, &rig.name).unwrap();
        assert_eq!(
            parsed, rig,
            "config/rigs/{}.toml differs from `handclay rigs generate`",
            rig.name
        );
        let cams = rig_cameras(&parsed).unwrap();
        // Every camera sees the origin at its image centre, 400 mm away.
        for c in &cams {
            let (u, v, d) = c.project(&Point::zeros()).unwrap();
            assert!(
                (u - 320.0).abs() < 1e-6 && (v - 240.0).abs() < 1e-6 && (d - 400.0).abs() < 1e-6
            );
        }
    }
    let counts: Vec<(String, usize)> = handclay_geometry::rigs::shipped()
        .iter()
        .map(|r| (r.name.clone(), r.camera.len()))
        .collect();
    for (n, k) in [
        ("thesis4", 4),
        ("ortho3", 3),
        ("poly4", 4),
        ("poly6", 6),
        ("poly8", 8),
        ("poly12", 12),
        ("poly20", 20),
        ("fourth12", 4),
    ] {
        assert!(counts.contains(&(n.to_string(), k)), "{n}");
    }
}

#[test]
fn rig_files_reject_bad_input() {
    let ok = handclay_config::embedded::RIG_THESIS4;
    let e = RigFile::parse(
        &ok.replace("fx = 700.0", "fx = 700.0\nskew = 0.0"),
        "r.toml",
    )
    .unwrap_err();
    assert!(e.to_string().contains("skew"), "{e}");
    let e = RigFile::parse(&ok.replace("width = 640", "width = 0"), "r.toml").unwrap_err();
    assert!(e.to_string().contains("width"), "{e}");
    let e = RigFile::parse("name = \"x\"\ncamera = []\n", "r.toml").unwrap_err();
    assert!(e.to_string().contains("camera"), "{e}");
    // Eye on the target and up along the view are camera errors, not panics.
    let r = RigFile::parse(
        &ok.replace("eye = [400.0, 0.0, 0.0]", "eye = [0.0, 0.0, 0.0]"),
        "r.toml",
    )
    .unwrap();
    assert!(rig_cameras(&r).is_err());
    let r = RigFile::parse(
        &ok.replacen("up = [0.0, 0.0, 1.0]", "up = [1.0, 0.0, 0.0]", 1),
        "r.toml",
    )
    .unwrap();
    assert!(matches!(rig_cameras(&r), Err((0, CameraError::UpParallel))));
}

#[test]
fn cameras_that_overflow_are_refused() {
    // Found by fuzzing (thesis4.toml with `cx = 1e308`): every value finite, so the rig file
    // parses, but P = K [R | t] overflows to inf and the camera projected everything to NaN.
    let ok = handclay_config::embedded::RIG_THESIS4;
    for (from, to) in [
        ("cx = 320.0", "cx = 1e308"),
        ("cy = 240.0", "cy = -1e308"),
        ("eye = [400.0, 0.0, 0.0]", "eye = [1e308, 0.0, 0.0]"),
    ] {
        let r = RigFile::parse(&ok.replacen(from, to, 1), "r.toml").expect(to);
        // (At 1e308 the eye's distance itself overflows: that one is refused as UpParallel.)
        let e = rig_cameras(&r).unwrap_err();
        assert!(
            e == (0, CameraError::NotFiniteMatrix) || to.starts_with("eye"),
            "{to}: {e:?}"
        );
    }
    let big = "name = \"p\"\n[[camera]]\nname = \"a\"\nwidth = 64\nheight = 48\n\
        projection = [[1e308, 0.0, 32.0, 0.0], [0.0, 700.0, 24.0, 0.0], [0.0, 0.0, 1.0, 400.0]]\n";
    // A projection given outright is refused by the rig file, or else kept finite.
    if let Ok(r) = RigFile::parse(big, "r.toml") {
        assert!(rig_cameras(&r).map_or(true, |c| c[0].p.iter().all(|v| v.is_finite())));
    }
}

#[test]
fn a_zero_or_overflowing_projection_is_no_camera() {
    // Entries made in code skip the rig file's checks: the camera's own must hold alone.
    let entry = |p: [[f64; 4]; 3]| handclay_config::rig::CameraEntry {
        name: "c".into(),
        width: 64,
        height: 48,
        intrinsics: None,
        look_at: None,
        projection: Some(p),
    };
    assert_eq!(
        Camera::from_entry(&entry([[0.0; 4]; 3])),
        Err(CameraError::Singular)
    );
    let huge = [
        [1e200, 0.0, 0.0, 0.0],
        [0.0, 1e200, 0.0, 0.0],
        [0.0, 0.0, 1e200, 1e202],
    ];
    assert_eq!(Camera::from_entry(&entry(huge)), Err(CameraError::Singular));
    let ok = [
        [700.0, 0.0, 320.0, 0.0],
        [0.0, 700.0, 240.0, 0.0],
        [0.0, 0.0, 1.0, 400.0],
    ];
    assert!(Camera::from_entry(&entry(ok)).is_ok());
}
