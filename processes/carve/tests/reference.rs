//! Carving against a dense brute-force carve of the same silhouettes, on several rigs.

mod scene;

use handclay_carve::*;
use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use handclay_geometry::Point;

/// Whether world point `x` projects into a silhouette pixel of view (cam, mask).
fn in_sil(cam: &Camera, m: &Mask, x: &Point) -> Option<bool> {
    let (u, v, _) = cam.project(x)?;
    let (i, j) = (u.floor(), v.floor());
    if i < 0.0 || j < 0.0 || i >= m.width as f64 || j >= m.height as f64 {
        return None;
    }
    Some(m.get(i as u32, j as u32))
}

/// Whether every pixel of the bounding box of the 8 projected corners of a cell is silhouette.
fn box_inside(cam: &Camera, m: &Mask, lo: &Point, s: f64) -> bool {
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for k in 0..8 {
        let c = lo + Point::new((k & 1) as f64, ((k >> 1) & 1) as f64, (k >> 2) as f64) * s;
        let Some((u, v, _)) = cam.project(&c) else {
            return false;
        };
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
    }
    let (i0, j0, i1, j1) = (u0.floor(), v0.floor(), u1.floor(), v1.floor());
    if i0 < 0.0 || j0 < 0.0 || i1 >= m.width as f64 || j1 >= m.height as f64 {
        return false;
    }
    for j in j0 as u32..=j1 as u32 {
        for i in i0 as u32..=i1 as u32 {
            if !m.get(i, j) {
                return false;
            }
        }
    }
    true
}

/// The dense reference at `level`: every cell whose centre is inside all silhouettes must be
/// in the outer model; every inner cell must have its projected box inside every silhouette.
fn check_against_dense(rig: &str, pose: &str, level: u8, offset: [f64; 3]) -> (usize, usize) {
    let cams = scene::cameras(rig);
    let masks = scene::masks(&cams, pose, offset);
    let cfg = CarveConfig {
        level,
        ..Default::default()
    };
    let mut c = Carver::new(&cams, cfg.clone()).unwrap();
    let model = VoxelModel::new(c.carve(&masks).unwrap()).unwrap();
    let n = 1i64 << level;
    let s = cfg.side / n as f64;
    let o = cfg.origin();
    let (mut centre_in, mut inner) = (0, 0);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let lo = Point::new(
                    o[0] + x as f64 * s,
                    o[1] + y as f64 * s,
                    o[2] + z as f64 * s,
                );
                let centre = lo + Point::repeat(s / 2.0);
                let all_in = cams
                    .iter()
                    .zip(&masks)
                    .all(|(c, m)| in_sil(c, m, &centre) == Some(true));
                if all_in {
                    centre_in += 1;
                    assert!(
                        model.cell_outer([x, y, z]),
                        "{rig} {pose} L{level}: cell {x},{y},{z} has its centre inside every silhouette but is not in the outer model"
                    );
                }
                if model.cell_inner([x, y, z]) {
                    inner += 1;
                    for (cam, m) in cams.iter().zip(&masks) {
                        assert!(
                            box_inside(cam, m, &lo, s),
                            "{rig} {pose} L{level}: inner cell {x},{y},{z} is not inside {}",
                            cam.name
                        );
                    }
                }
            }
        }
    }
    assert!(centre_in > 0 && inner > 0, "{rig} {pose}: degenerate scene");
    (centre_in, inner)
}

#[test]
fn thesis4_against_dense_reference() {
    let (a, b) = check_against_dense("thesis4", "Pose-H", 7, [0.0; 3]);
    assert!(
        b as f64 > 0.2 * a as f64,
        "inner model suspiciously small: {b} of {a}"
    );
    check_against_dense("thesis4", "Pose-G", 6, [3.3, -1.7, 2.9]);
}

#[test]
fn poly12_against_dense_reference() {
    check_against_dense("poly12", "Pose-C", 6, [0.0; 3]);
}

#[test]
fn ortho3_against_dense_reference() {
    check_against_dense("ortho3", "flat", 6, [1.0, 2.0, -3.0]);
}

#[test]
fn poly8_camera_inside_root_cube() {
    // poly8's cameras sit inside the 512 mm root cube: octants straddle the camera planes.
    check_against_dense("poly8", "Pose-B", 6, [0.0; 3]);
}

/// All six variants (the four of Table 3.4, and the two with summed-area tables) give identical
/// octrees.
#[test]
fn all_variants_identical() {
    for (rig, pose, levels, unknown) in [
        ("thesis4", "Pose-H", &[6u8, 7, 8][..], false),
        ("thesis4", "Pose-D", &[8][..], true),
        ("poly12", "Pose-A", &[7][..], false),
        ("ortho3", "flat", &[7][..], true),
        ("poly8", "Pose-F", &[7][..], false),
    ] {
        let cams = scene::cameras(rig);
        let masks = scene::masks(&cams, pose, [0.0; 3]);
        for &level in levels {
            let mut first: Option<Octree> = None;
            for v in Variant::ALL {
                let cfg = CarveConfig {
                    level,
                    variant: v,
                    unknown_outside: unknown,
                    ..Default::default()
                };
                let mut c = Carver::new(&cams, cfg).unwrap();
                // Twice: the second carve reads the table built by the first.
                let o1 = c.carve(&masks).unwrap();
                let o2 = c.carve(&masks).unwrap();
                assert_eq!(o1, o2, "{rig} L{level} {v:?}: second carve differs");
                // On two threads, split at level 3: the same octree, leaf for leaf, and counts.
                let stats = c.last_stats();
                let mut o3 = Octree::default();
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(2)
                    .build()
                    .unwrap();
                let pstats = pool.install(|| c.carve_into_parallel(&mut o3)).unwrap();
                assert_eq!(o1, o3, "{rig} L{level} {v:?}: the parallel carve differs");
                assert_eq!(
                    stats, pstats,
                    "{rig} L{level} {v:?}: parallel counts differ"
                );
                match &first {
                    None => first = Some(o1),
                    Some(f) => assert!(
                        *f == o1,
                        "{rig} {pose} L{level} unknown={unknown}: {v:?} differs from no speed-up ({} vs {} leaves)",
                        o1.leaves.len(),
                        f.leaves.len()
                    ),
                }
            }
        }
    }
}
