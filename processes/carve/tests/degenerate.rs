//! Degenerate input: clear errors or well-defined results, never a panic or NaN; and the
//! distance queries against brute force.

mod scene;

use handclay_carve::*;
use handclay_geometry::image::Mask;
use handclay_geometry::Point;

fn blank(cams: &[handclay_geometry::camera::Camera], v: u8) -> Vec<Mask> {
    cams.iter()
        .map(|c| Mask {
            width: c.width,
            height: c.height,
            data: vec![v; (c.width * c.height) as usize],
        })
        .collect()
}

#[test]
fn errors_are_clear() {
    let cams = scene::cameras("thesis4");
    let cfg = CarveConfig::default();
    assert_eq!(
        Carver::new(&[], cfg.clone()).err(),
        Some(CarveError::EmptyRig)
    );
    let bad_level = CarveConfig {
        level: 11,
        ..cfg.clone()
    };
    assert_eq!(
        Carver::new(&cams, bad_level).err(),
        Some(CarveError::Level(11))
    );
    let mut nan = cams.clone();
    nan[2].p[(1, 1)] = f64::NAN;
    assert!(matches!(
        Carver::new(&nan, cfg.clone()),
        Err(CarveError::NotFiniteCamera { index: 2, .. })
    ));
    let mut c = Carver::new(&cams, cfg.clone()).unwrap();
    assert_eq!(
        c.carve_into(&mut Octree::default()).err(),
        Some(CarveError::NoSilhouettes)
    );
    let m = blank(&cams, 0);
    assert!(matches!(
        c.set_silhouettes(&m[..3]),
        Err(CarveError::MaskCount {
            expected: 4,
            got: 3
        })
    ));
    let mut small = m.clone();
    small[1] = Mask::new(320, 240);
    assert!(matches!(
        c.set_silhouettes(&small),
        Err(CarveError::MaskSize { index: 1, .. })
    ));
    let mut short = m.clone();
    short[0].data.pop();
    assert!(matches!(
        c.set_silhouettes(&short),
        Err(CarveError::MaskData { index: 0, .. })
    ));
    let bad_root = CarveConfig {
        side: f64::NAN,
        ..cfg
    };
    assert!(matches!(
        Carver::new(&cams, bad_root),
        Err(CarveError::BadRoot { .. })
    ));
}

#[test]
fn empty_and_full_silhouettes() {
    let cams = scene::cameras("thesis4");
    for unknown in [false, true] {
        for v in Variant::ALL {
            let cfg = CarveConfig {
                level: 8,
                variant: v,
                unknown_outside: unknown,
                ..Default::default()
            };
            let mut c = Carver::new(&cams, cfg).unwrap();
            let o = c.carve(&blank(&cams, 0)).unwrap();
            assert_eq!(o.black_leaves(), 0);
            if unknown {
                // Cells straddling an image border stay GRAY: their unseen part is not carved.
                continue;
            }
            assert!(o.leaves.is_empty(), "empty silhouettes give an empty model");
            let mut vm = VoxelModel::new(o).unwrap();
            vm.build_field(8);
            assert!(vm.outer_distance(&Point::zeros()).is_none());
            assert_eq!(vm.inner_depth(&Point::zeros()).distance, 0.0);
            assert!(vm.is_empty() && !vm.is_outer(&Point::zeros()));
        }
    }
    // Full images: the model is the intersection of the view frusta inside the root cube.
    let cfg = CarveConfig {
        level: 7,
        ..Default::default()
    };
    let mut c = Carver::new(&cams, cfg).unwrap();
    let o = c.carve(&blank(&cams, 255)).unwrap();
    let (inner, outer) = o.volumes();
    assert!(inner > 0.0 && outer >= inner && outer <= 512f64.powi(3));
    let vm = VoxelModel::new(o).unwrap();
    assert!(vm.is_inner(&Point::zeros()));
    assert!(
        !vm.is_outer(&Point::new(250.0, 250.0, 250.0)),
        "a cube corner is outside every frustum"
    );
}

#[test]
fn hand_partly_outside_root_cube() {
    let cams = scene::cameras("thesis4");
    // A 128 mm root cube centred on the fingers: the wrist end sticks out of it.
    let masks = scene::masks(&cams, "Pose-H", [0.0; 3]);
    let cfg = CarveConfig {
        side: 128.0,
        centre: [60.0, 0.0, 0.0],
        level: 8,
        ..Default::default()
    };
    let mut c = Carver::new(&cams, cfg).unwrap();
    let o = c.carve(&masks).unwrap();
    assert!(o.black_leaves() > 0);
    let mut vm = VoxelModel::new(o).unwrap();
    vm.build_field(4);
    let far = vm.outer_distance(&Point::new(-150.0, 0.0, 0.0)).unwrap();
    assert!(far.distance.is_finite() && far.distance > 0.0 && far.direction.x > 0.5);
}

#[test]
fn camera_looking_away() {
    let mut cams = scene::cameras("thesis4");
    let masks = scene::masks(&cams, "Pose-H", [0.0; 3]);
    // Turn the front camera round: the hand is behind it.
    let p = cams[0].p;
    cams[0].p.set_row(2, &(-p.row(2)));
    cams[0].p.set_row(0, &(-p.row(0)));
    for unknown in [false, true] {
        let cfg = CarveConfig {
            level: 7,
            unknown_outside: unknown,
            ..Default::default()
        };
        let mut c = Carver::new(&cams, cfg).unwrap();
        let o = c.carve(&masks).unwrap();
        let (i, v) = o.volumes();
        assert!(i.is_finite() && v.is_finite());
        if unknown {
            // That view sees nothing of the hand, so it cannot carve it.
            assert!(
                o.black_leaves() > 0,
                "unknown-outside keeps what the other views see"
            );
        }
    }
}

/// Outer distance and inner depth against brute force over all cells, on a small model.
#[test]
fn distance_queries_against_brute_force() {
    let cams = scene::cameras("thesis4");
    let masks = scene::masks(&cams, "Pose-D", [0.0; 3]);
    let mut c = Carver::new(
        &cams,
        CarveConfig {
            level: 6,
            ..Default::default()
        },
    )
    .unwrap();
    let mut vm = VoxelModel::new(c.carve(&masks).unwrap()).unwrap();
    vm.build_field(8);
    let s = vm.cell_size();
    let cells: Vec<[i64; 3]> = {
        let lo = vm.lo.map(|v| v as i64);
        let mut v = Vec::new();
        for z in lo[2]..lo[2] + vm.dims[2] as i64 {
            for y in lo[1]..lo[1] + vm.dims[1] as i64 {
                for x in lo[0]..lo[0] + vm.dims[0] as i64 {
                    v.push([x, y, z]);
                }
            }
        }
        v
    };
    let box_dist = |p: &Point, c: [i64; 3]| {
        let lo = vm.cell_min(c);
        let q = Point::new(
            p.x.clamp(lo.x, lo.x + s),
            p.y.clamp(lo.y, lo.y + s),
            p.z.clamp(lo.z, lo.z + s),
        );
        (q - p).norm()
    };
    let stride = vm.field().unwrap().stride() as f64;
    for k in 0..400u64 {
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let f = |sh: u32| ((h >> sh) & 0xffff) as f64 / 65535.0;
        let p = Point::new(
            -130.0 + 240.0 * f(0),
            -80.0 + 180.0 * f(16),
            -60.0 + 120.0 * f(32),
        );
        let truth = cells
            .iter()
            .filter(|&&c| vm.cell_outer(c))
            .map(|&c| box_dist(&p, c))
            .fold(f64::MAX, f64::min);
        let n = vm.outer_distance(&p).unwrap();
        assert!(n.distance.is_finite() && n.direction.iter().all(|v| v.is_finite()));
        if vm.is_outer(&p) {
            assert_eq!(n.distance, 0.0);
            continue;
        }
        // Exact within the finest neighbours; otherwise within one field cell's diagonal.
        let tol = if truth < s {
            1e-9
        } else {
            stride * s * 3f64.sqrt()
        };
        assert!(
            n.distance + 1e-9 >= truth && n.distance <= truth + tol,
            "p {p:?}: {} vs brute force {truth}",
            n.distance
        );
        assert!((n.direction.norm() - 1.0).abs() < 1e-9);
        // Walking the distance along the direction reaches the model (its cell boundary).
        let q = p + n.direction * (n.distance + 1e-6);
        let qc = vm.cell_of(&q);
        assert!(
            vm.cell_outer(qc) || (n.distance > s),
            "direction does not lead to the model"
        );
        let d = vm.inner_depth(&p);
        assert_eq!(d.distance, 0.0, "outside points have no depth");
    }
    // Inner depth: inside inner cells, depth ≤ brute-force distance to the nearest non-inner
    // cell + tolerance, and > 0.
    let mut checked = 0;
    for &c in cells.iter().filter(|&&c| vm.cell_inner(c)).step_by(3) {
        let p = vm.cell_min(c) + Point::repeat(s * 0.37);
        let truth = cells
            .iter()
            .filter(|&&q| !vm.cell_inner(q))
            .map(|&q| box_dist(&p, q))
            .fold(f64::MAX, f64::min);
        let d = vm.inner_depth(&p);
        assert!(
            d.distance > 0.0 && d.distance <= truth + stride * s * 3f64.sqrt() + 1e-9,
            "depth {} vs {truth}",
            d.distance
        );
        checked += 1;
    }
    assert!(checked > 10);
}
