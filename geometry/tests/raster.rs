//! The silhouette renderer against pixel centres tested by hand, and against a brute-force
//! per-pixel rasteriser on the hand.

use handclay_config::rig::{Intrinsics, LookAt};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_geometry::raster::{quads_to_triangles, SilhouetteRenderer};
use handclay_geometry::Point;

fn cam(w: u32, h: u32, f: f64, eye: [f64; 3]) -> Camera {
    Camera::from_intrinsics_look_at(
        "t",
        w,
        h,
        &Intrinsics {
            fx: f,
            fy: f,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
        },
        &LookAt {
            eye,
            target: [0.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
        },
    )
    .unwrap()
}

/// Is (x, y) inside the closed 2-D triangle? Written independently of the renderer.
fn in_triangle(p: (f64, f64), a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> Option<bool> {
    let e = 1e-9;
    if p.0 < a.0.min(b.0).min(c.0) - e
        || p.0 > a.0.max(b.0).max(c.0) + e
        || p.1 < a.1.min(b.1).min(c.1) - e
        || p.1 > a.1.max(b.1).max(c.1) + e
    {
        return Some(false);
    }
    let cross = |o: (f64, f64), q: (f64, f64), r: (f64, f64)| {
        (q.0 - o.0) * (r.1 - o.1) - (q.1 - o.1) * (r.0 - o.0)
    };
    let (d1, d2, d3) = (cross(a, b, p), cross(b, c, p), cross(c, a, p));
    let scale = 1e-9 * (1.0 + p.0.abs() + p.1.abs()).powi(2);
    if d1.abs() < scale || d2.abs() < scale || d3.abs() < scale {
        return None; // on an edge to rounding: either answer is right
    }
    let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    Some(!(neg && pos))
}

#[test]
fn square_silhouette_matches_projected_corners() {
    let c = cam(64, 48, 50.0, [100.0, 0.0, 0.0]);
    // A square in the plane x = 0 (facing the camera): a closed surface is not needed for a
    // silhouette of triangles.
    let s = 20.0;
    let pts = vec![
        Point::new(0.0, -s, -s),
        Point::new(0.0, s, -s),
        Point::new(0.0, s, s),
        Point::new(0.0, -s, s),
    ];
    let tris = quads_to_triangles(&[[0, 1, 2, 3]]);
    let mut mask = Mask::new(0, 0);
    SilhouetteRenderer::default().render(&c, &pts, &tris, &mut mask);
    // Projected by hand: u = cx + f·(−y)/depth (image right is world −y for this camera), v = cy − f·z/depth.
    let (u0, u1) = (32.0 - 50.0 * s / 100.0, 32.0 + 50.0 * s / 100.0);
    let (v0, v1) = (24.0 - 50.0 * s / 100.0, 24.0 + 50.0 * s / 100.0);
    for j in 0..48 {
        for i in 0..64 {
            let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
            let want = x >= u0 && x <= u1 && y >= v0 && y <= v1;
            assert_eq!(mask.get(i, j), want, "pixel ({i},{j})");
        }
    }
    assert_eq!(mask.count(), 20 * 20);
}

#[test]
fn hand_silhouette_matches_brute_force() {
    let model = HandModel::default_adult();
    let mut pose = model.flat_pose();
    pose.dof[7] = 50.0; // index MP flexion
    pose.dof[13] = 40.0; // middle PIP
    let posed = model.pose(&pose, 1);
    let tris = quads_to_triangles(model.faces(1));
    for eye in [[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [150.0, -200.0, 300.0]] {
        let c = cam(160, 120, 175.0, eye);
        let mut mask = Mask::new(0, 0);
        SilhouetteRenderer::default().render(&c, &posed.surface, &tris, &mut mask);
        let proj: Vec<(f64, f64)> = posed
            .surface
            .iter()
            .map(|p| c.project(p).map(|(u, v, _)| (u, v)).unwrap())
            .collect();
        let mut checked = 0;
        for j in 0..120 {
            for i in 0..160 {
                let p = (i as f64 + 0.5, j as f64 + 0.5);
                let mut inside = Some(false);
                for t in &tris {
                    let (a, b, cc) = (
                        proj[t[0] as usize],
                        proj[t[1] as usize],
                        proj[t[2] as usize],
                    );
                    if ((b.0 - a.0) * (cc.1 - a.1) - (b.1 - a.1) * (cc.0 - a.0)).abs() < 1e-9 {
                        continue; // zero area: covers no pixel centre's neighbourhood
                    }
                    match in_triangle(
                        p,
                        proj[t[0] as usize],
                        proj[t[1] as usize],
                        proj[t[2] as usize],
                    ) {
                        Some(true) => {
                            inside = Some(true);
                            break;
                        }
                        None => inside = None,
                        Some(false) => {}
                    }
                }
                if let Some(want) = inside {
                    assert_eq!(mask.get(i, j), want, "eye {eye:?} pixel ({i},{j})");
                    checked += 1;
                }
            }
        }
        assert!(
            checked > 19_100 && mask.count() > 500,
            "checked {checked}, inside {}",
            mask.count()
        );
    }
}

#[test]
fn triangles_behind_the_camera_are_clipped() {
    let c = cam(64, 48, 50.0, [100.0, 0.0, 0.0]);
    // A triangle (wound to face the camera) with one corner behind it (x > 100): its front part covers the image
    // centre (the centre ray meets it at x = 33.3, barycentric (0.44, 0.11) from a).
    let pts = vec![
        Point::new(0.0, -50.0, -50.0),
        Point::new(0.0, -50.0, 50.0),
        Point::new(300.0, 400.0, 0.0),
    ];
    let mut mask = Mask::new(0, 0);
    SilhouetteRenderer::default().render(&c, &pts, &[[0, 2, 1]], &mut mask);
    assert!(mask.get(32, 24), "the visible part is drawn");
    // Entirely behind: nothing.
    let behind: Vec<Point> = pts
        .iter()
        .map(|p| Point::new(p.x + 400.0, p.y, p.z))
        .collect();
    SilhouetteRenderer::default().render(&c, &behind, &[[0, 2, 1]], &mut mask);
    assert_eq!(mask.count(), 0);
}

/// A camera written as its DLT calibration (p34 = 1, what `handclay calibrate` produces), or
/// with P scaled by any non-zero factor of either sign, renders exactly the masks of the same
/// camera in K[R|t] form: the near plane is in mm of depth whatever P's scale.
#[test]
fn calibrated_and_rescaled_cameras_render_the_same_masks() {
    use handclay_geometry::camera::{calibrate_dlt, Correspondence};
    let model = HandModel::default_adult();
    let posed = model.pose(&model.flat_pose(), 2);
    let tris = quads_to_triangles(model.faces(2));
    for eye in [[400.0, 0.0, 0.0], [0.0, 0.0, 400.0], [230.0, 210.0, 250.0]] {
        let krt = if eye[0] != 0.0 || eye[1] != 0.0 {
            cam(640, 480, 700.0, eye)
        } else {
            Camera::from_intrinsics_look_at(
                "top",
                640,
                480,
                &Intrinsics {
                    fx: 700.0,
                    fy: 700.0,
                    cx: 320.0,
                    cy: 240.0,
                },
                &LookAt {
                    eye,
                    target: [0.0, 0.0, 0.0],
                    up: [1.0, 0.0, 0.0],
                },
            )
            .unwrap()
        };
        // DLT from exact correspondences on a box around the hand.
        let mut pts = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..3 {
                    let w = Point::new(
                        -120.0 + 80.0 * i as f64,
                        -90.0 + 60.0 * j as f64,
                        -60.0 + 60.0 * k as f64,
                    );
                    let (u, v, _) = krt.project(&w).unwrap();
                    pts.push(Correspondence {
                        world: w,
                        pixel: (u, v),
                    });
                }
            }
        }
        let (p, rms) = calibrate_dlt(&pts).unwrap();
        assert!(rms < 1e-6);
        let mut reference = Mask::new(0, 0);
        SilhouetteRenderer::default().render(&krt, &posed.surface, &tris, &mut reference);
        assert!(reference.count() > 1000, "the hand is in view");
        for (label, pm) in [
            ("dlt p34 = 1", p),
            ("x 1e-3", krt.p * 1e-3),
            ("x -2.5", krt.p * -2.5),
        ] {
            let c = Camera {
                p: pm,
                ..krt.clone()
            };
            let (u0, v0, d0) = krt.project(&posed.surface[0]).unwrap();
            let (u1, v1, d1) = c.project(&posed.surface[0]).unwrap();
            assert!((u0 - u1).abs() < 1e-6 && (v0 - v1).abs() < 1e-6, "{label}");
            assert!((d0 - d1).abs() < 1e-6, "{label}: depth {d1} vs {d0}");
            let mut m = Mask::new(0, 0);
            SilhouetteRenderer::default().render(&c, &posed.surface, &tris, &mut m);
            let differ = m
                .data
                .iter()
                .zip(&reference.data)
                .filter(|(a, b)| a != b)
                .count();
            // Exact correspondences give P to ~1e-12: at most a pixel whose centre sits on an edge.
            assert!(differ <= 2, "{label} at {eye:?}: {differ} pixels differ");
        }
    }
}
