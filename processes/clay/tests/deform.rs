//! Direct FFD, contact, wheel, constant volume, undo/redo, sessions, locality.

use handclay_clay::benchmark::locality;
use handclay_clay::contact::{swept_contact, Moved, Push};
use handclay_clay::ffd::System;
use handclay_clay::{session, Clay, ClayConfig, Primitive};
use handclay_geometry::mesh::Point;

fn clay(per_face: usize, levels: usize) -> Clay {
    Clay::new(ClayConfig::cube(per_face, levels)).unwrap()
}

fn top(c: &Clay) -> f64 {
    c.surface.bounds().1.z
}

fn sphere(x: f64, y: f64, z: f64, r: f64) -> Primitive {
    Primitive::Sphere {
        c: Point::new(x, y, z),
        r,
    }
}

/// Index of the data point nearest to p.
fn nearest(c: &Clay, p: Point) -> usize {
    (0..c.surface.data.len())
        .min_by(|&a, &b| {
            (c.surface.data[a] - p)
                .norm()
                .total_cmp(&(c.surface.data[b] - p).norm())
        })
        .unwrap()
}

/// Moves the data points nearest to `picks` on the top face; checks they reach their targets
/// and that nothing beyond the control points they touch changed.
fn check_ffd(truncate: f64, picks: &[(f64, f64)], tol: f64) {
    let mut c = clay(8, 2);
    c.ffd.truncate = truncate;
    let t = top(&c);
    let before = c.surface.data.clone();
    let control_before = c.surface.control.clone();
    let mut moved = Moved::default();
    for (i, &(x, y)) in picks.iter().enumerate() {
        moved.rows.push(nearest(&c, Point::new(x, y, t)) as u32);
        moved
            .delta
            .push(Point::new(0.3 * i as f64, -0.2, -3.0 - 0.5 * i as f64));
    }
    let rep = c.apply_moved(&moved).unwrap();
    assert_eq!(rep.system, Some(System::Rows));
    for (&r, d) in moved.rows.iter().zip(&moved.delta) {
        let target = before[r as usize] + d;
        let err = (c.surface.data[r as usize] - target).norm();
        assert!(err < tol, "row {r}: {err} mm from its target");
    }
    assert!(rep.residual < tol);
    // Only the control points the moved rows touch changed ...
    let changed = (0..c.surface.control.len())
        .filter(|&i| c.surface.control[i] != control_before[i])
        .count();
    assert!(
        changed > 0 && changed <= rep.columns,
        "{changed} vs {}",
        rep.columns
    );
    // ... so far points (the bottom half of the cube) are bit-identical,
    let mid = c.config.lattice.centre[2];
    let mut far = 0;
    for (a, b) in before.iter().zip(&c.surface.data) {
        if a.z < mid {
            assert_eq!(a, b);
            far += 1;
        }
    }
    assert!(far > 1000);
    // and the surface is still exactly A · control.
    let full = c.surface.subdivision.matrix.apply(&c.surface.control);
    assert_eq!(full, c.surface.data);
}

#[test]
fn ffd_meets_targets_and_leaves_far_points_alone() {
    // Points a lattice cell apart: well conditioned, exact with the default cut-off.
    check_ffd(
        handclay_clay::ffd::TRUNCATE,
        &[
            (0.0, 0.0),
            (20.0, 0.0),
            (0.0, 20.0),
            (-20.0, -20.0),
            (20.0, 20.0),
        ],
        1e-9,
    );
    // Neighbouring data points (2.5 mm apart): exact only without the cut-off.
    check_ffd(
        1e-9,
        &[(0.0, 0.0), (2.5, 0.0), (0.0, 2.5), (-2.5, -2.5), (5.0, 2.5)],
        1e-7,
    );
}

#[test]
fn swept_contact_catches_a_fast_sphere() {
    let c = clay(8, 2);
    let t = top(&c);
    let r = 10.0;
    // Moves 27 mm in one step: the end pose lies wholly below the top face.
    let prev = [sphere(0.0, 0.0, t + r + 5.0, r)];
    let cur = [sphere(0.0, 0.0, t - 12.0, r)];
    let (lo, hi) = c.surface.bounds();
    let pose_only = swept_contact(&c.surface.data, (lo, hi), &cur, &cur, Push::Nearest);
    assert!(
        pose_only.rows.is_empty(),
        "the end pose alone touches nothing"
    );
    let moved = swept_contact(&c.surface.data, (lo, hi), &prev, &cur, Push::Nearest);
    assert!(moved.rows.len() > 20, "{} moved", moved.rows.len());
    let centre = Point::new(0.0, 0.0, t - 12.0);
    for (&row, d) in moved.rows.iter().zip(&moved.delta) {
        let p = c.surface.data[row as usize] + d;
        assert!(
            (p - centre).norm() >= r - 1e-9,
            "never left inside the tool"
        );
        assert!(d.z < 0.0, "pushed down, never pulled");
    }
    // Every top-face point well inside the sphere's path was swept.
    for (i, p) in c.surface.data.iter().enumerate() {
        if (p.z - t).abs() < 1e-9 && p.x.hypot(p.y) < r - 1.0 {
            assert!(moved.rows.contains(&(i as u32)), "point {i} missed");
        }
    }
    // The point on the path's axis ends at the sphere's leading pole.
    let axis = nearest(&c, Point::new(0.0, 0.0, t));
    let k = moved.rows.iter().position(|&r| r as usize == axis).unwrap();
    let end = c.surface.data[axis] + moved.delta[k];
    assert!(
        (end - Point::new(0.0, 0.0, t - 22.0)).norm() < 1e-6,
        "{end:?}"
    );
}

#[test]
fn a_resting_sphere_pushes_points_radially() {
    let c = clay(8, 2);
    let t = top(&c);
    let centre = Point::new(1.0, -2.0, t + 6.0);
    let s = [Primitive::Sphere { c: centre, r: 8.0 }];
    let moved = swept_contact(&c.surface.data, c.surface.bounds(), &s, &s, Push::Nearest);
    // Inside: the top-face points within sqrt(8² − 6²) of the centre's foot.
    let inside: Vec<usize> = (0..c.surface.data.len())
        .filter(|&i| (c.surface.data[i] - centre).norm() < 8.0 - 1e-9)
        .collect();
    assert_eq!(moved.rows.len(), inside.len());
    assert!(inside.len() > 10);
    for (&row, d) in moved.rows.iter().zip(&moved.delta) {
        let x = c.surface.data[row as usize];
        let expect = centre + (x - centre).normalize() * 8.0;
        assert!((x + d - expect).norm() < 1e-12);
    }
}

#[test]
fn a_tool_that_misses_leaves_the_clay_bit_identical() {
    let mut c = clay(8, 2);
    let t = top(&c);
    // Press once, then rest there and move around well clear of the clay.
    let a = [sphere(0.0, 0.0, t + 12.0, 8.0)];
    let b = [sphere(0.0, 0.0, t + 4.0, 8.0)];
    assert!(c.step(&a, &b).unwrap().moved > 0);
    // Resting there, it keeps pushing what the lattice's fit left inside, then settles.
    let settled = (0..20).any(|_| c.step(&b, &b).unwrap().moved == 0);
    assert!(settled, "a resting tool settles");
    let (d0, p0) = (c.surface.data.clone(), c.surface.control.clone());
    let rep = c.step(&b, &b).unwrap();
    assert_eq!(rep.moved, 0, "a settled tool does not nudge the surface");
    let far = [
        (
            sphere(0.0, 0.0, t + 30.0, 8.0),
            sphere(60.0, 0.0, t + 30.0, 8.0),
        ),
        (
            sphere(100.0, 100.0, 0.0, 8.0),
            sphere(-100.0, 100.0, 0.0, 8.0),
        ),
    ];
    for (p, q) in far {
        let rep = c.step(&[p], &[q]).unwrap();
        assert_eq!(rep.moved, 0);
    }
    assert_eq!(c.surface.data, d0);
    assert_eq!(c.surface.control, p0);
}

#[test]
fn wheel_without_tools_keeps_area_and_volume() {
    let mut c = clay(8, 2);
    let (a0, v0) = (c.surface.area(), c.surface.volume());
    let corner = c.surface.data[0];
    c.wheel_deg_per_step = 2.0;
    let far = [sphere(500.0, 0.0, 0.0, 5.0)];
    for _ in 0..45 {
        c.step(&far, &far).unwrap();
    }
    let (a1, v1) = (c.surface.area(), c.surface.volume());
    assert!(((a1 - a0) / a0).abs() < 1e-12, "area {a0} -> {a1}");
    assert!(((v1 - v0) / v0).abs() < 1e-12, "volume {v0} -> {v1}");
    // It did turn: 90° takes a corner of the cube to another corner's place.
    let o = Point::new(c.wheel_axis[0], c.wheel_axis[1], corner.z);
    let expect = o + nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        std::f64::consts::FRAC_PI_2,
    ) * (corner - o);
    assert!((c.surface.data[0] - expect).norm() < 1e-9);
}

/// 100 strokes of a sphere poking the clay at scattered places; returns the relative drift.
fn hundred_strokes(constant: bool) -> f64 {
    let mut cfg = ClayConfig::cube(8, 2);
    cfg.volume.constant = constant;
    let mut c = Clay::new(cfg).unwrap();
    let v0 = c.volume();
    let t = top(&c);
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..100 {
        let (x, y) = (30.0 * rnd(), 30.0 * rnd());
        let path = [
            sphere(x, y, t + 10.0, 7.0),
            sphere(x, y, t + 3.0, 7.0),
            sphere(x, y, t + 1.0, 7.0),
            sphere(x, y, t + 10.0, 7.0),
        ];
        c.begin_stroke();
        for w in path.windows(2) {
            c.step(&w[..1], &w[1..]).unwrap();
        }
        c.end_stroke();
    }
    (c.volume() - v0) / v0
}

#[test]
fn constant_volume_holds_over_100_strokes() {
    let free = hundred_strokes(false);
    let held = hundred_strokes(true);
    println!("volume drift per 100 strokes: free {free:.3e}, constant-volume {held:.3e}");
    assert!(
        free < -1e-3,
        "the pokes remove volume when not held: {free}"
    );
    assert!(held.abs() < 1e-8, "held within 1e-8: {held}");
}

#[test]
fn undo_redo_and_session_round_trip() {
    let mut c = clay(4, 2);
    let t = top(&c);
    let initial = c.surface.data.clone();
    c.begin_stroke();
    c.step(
        &[sphere(5.0, 0.0, t + 9.0, 8.0)],
        &[sphere(5.0, 0.0, t + 3.0, 8.0)],
    )
    .unwrap();
    assert!(c.end_stroke());
    c.begin_stroke();
    c.step(
        &[sphere(-15.0, 5.0, t + 9.0, 8.0)],
        &[sphere(-15.0, 5.0, t + 2.0, 8.0)],
    )
    .unwrap();
    assert!(c.end_stroke());
    let pressed = c.surface.data.clone();
    // A stroke that touches nothing records nothing.
    c.begin_stroke();
    assert!(!c.end_stroke());

    let text = session::to_string(&c);
    let mut loaded = session::from_str(&text, "test").unwrap();
    assert_eq!(loaded.surface.data, pressed);
    assert_eq!(loaded.target_volume, c.target_volume);
    assert!(loaded.undo() && loaded.undo());
    assert!(!loaded.undo());
    assert_eq!(loaded.surface.data, initial);
    assert!(loaded.redo() && loaded.redo());
    assert_eq!(loaded.surface.data, pressed);
    assert!(session::from_str("{\"format\":1}", "bad.json").is_err());
    // A session whose config asks for 40 subdivision levels is refused, not allocated.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["config"]["lattice"]["levels"] = 40.into();
    let e = session::from_str(&v.to_string(), "huge.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("lattice.levels"), "{e}");
}

#[test]
fn finer_lattices_deform_more_locally() {
    // Same data density (16 × 16 quads per face): plain cube at 4 levels, 4 per face (2 × 2)
    // at 3, 16 per face (4 × 4) at 2.
    // The plain cube's surface is a rounded blob of less area, so compare the moved fraction.
    let cases = [(1, 4), (2, 3), (4, 2)];
    let mut areas = Vec::new();
    for (n, l) in cases {
        let m = locality(n, l, 10.0, 5.0).unwrap();
        println!(
            "{0}x{0} per face, {1} levels: {2:.0} mm² of {3:.0} moved > 0.1 mm ({4} points)",
            n, l, m.moved_area, m.total_area, m.moved_points
        );
        areas.push(m.moved_area / m.total_area);
    }
    assert!(areas[0] > areas[1] && areas[1] > areas[2], "{areas:?}");
    assert!(areas[2] > 0.0);
}

#[test]
fn many_moved_points_get_the_least_squares_pseudo_inverse() {
    // A palm-sized patch: far more moved data points than control points they touch.
    let c = clay(8, 2);
    let t = top(&c);
    let a = &c.surface.subdivision.matrix;
    let rows: Vec<u32> = (0..c.surface.data.len() as u32)
        .filter(|&i| {
            let p = c.surface.data[i as usize];
            (p.z - t).abs() < 1e-9 && p.x.abs() < 12.0 && p.y.abs() < 12.0
        })
        .collect();
    let delta: Vec<Point> = rows
        .iter()
        .map(|&r| {
            let p = c.surface.data[r as usize];
            Point::new(0.0, 0.0, -2.0 - 0.01 * p.x * p.x)
        })
        .collect();
    let mut ffd = handclay_clay::ffd::DirectFfd::with_truncate(1e-7);
    let (dp, system) = ffd.solve(a, &rows, &delta).unwrap();
    assert_eq!(
        system,
        System::Columns,
        "{} rows, {} columns",
        rows.len(),
        dp.columns.len()
    );
    // Reference: nalgebra's SVD pseudo-inverse of the dense k × m block.
    let (k, m) = (rows.len(), dp.columns.len());
    let mut b = nalgebra::DMatrix::<f64>::zeros(k, m);
    let mut d = nalgebra::DMatrix::<f64>::zeros(k, 3);
    for (i, &r) in rows.iter().enumerate() {
        for (col, w) in a.row(r as usize) {
            let j = dp.columns.iter().position(|&x| x == col).unwrap();
            b[(i, j)] = w;
        }
        for j in 0..3 {
            d[(i, j)] = delta[i][j];
        }
    }
    let x = b.svd(true, true).solve(&d, 1e-12).unwrap();
    for i in 0..m {
        for j in 0..3 {
            assert!((x[(i, j)] - dp.delta[i][j]).abs() < 1e-6, "column {i}");
        }
    }
}

#[test]
fn wheel_turns_a_band_under_a_static_finger() {
    let mut c = clay(8, 2);
    c.wheel_deg_per_step = 4.0;
    let (cx, cy, cz) = (
        c.config.lattice.centre[0],
        c.config.lattice.centre[1],
        c.config.lattice.centre[2],
    );
    // A vertical finger whose inner edge is 44 mm from the axis, over z = cz ± 10.
    let finger = [Primitive::Capsule {
        a: Point::new(cx + 51.0, cy, cz - 10.0),
        b: Point::new(cx + 51.0, cy, cz + 10.0),
        r: 7.0,
    }];
    let radius = |c: &Clay, lo: f64, hi: f64| {
        c.surface
            .data
            .iter()
            .filter(|p| p.z > lo && p.z < hi)
            .map(|p| (p.x - cx).hypot(p.y - cy))
            .fold(0.0, f64::max)
    };
    let (band0, low0) = (
        radius(&c, cz - 5.0, cz + 5.0),
        radius(&c, cz - 40.0, cz - 30.0),
    );
    for _ in 0..180 {
        c.step(&finger, &finger).unwrap();
    }
    let (band, low) = (
        radius(&c, cz - 5.0, cz + 5.0),
        radius(&c, cz - 40.0, cz - 30.0),
    );
    println!("band radius {band0:.1} -> {band:.1} mm, below the finger {low0:.1} -> {low:.1} mm");
    assert!(
        band0 > 53.0 && band < 46.0,
        "the corners are turned off the band"
    );
    assert!(
        (low - low0).abs() < 2.0,
        "the clay well below the finger keeps its corners"
    );
}
