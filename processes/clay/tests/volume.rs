//! The volumetric clay (`handclay_clay::volume`): random sculpting leaves a closed, 2-manifold,
//! oriented solid free of self-intersection with its volume kept, checked by
//! `handclay_geometry::solid` (MeshLab and trimesh read its exports in
//! tools/handclay/tests/clay_check.rs); the surface clay on the same strokes beside it; a
//! fingertip's dent is held where the surface clay's lattice cannot hold it.
//!
//! `HANDCLAY_SCULPT_SEQUENCES` and `HANDCLAY_SCULPT_STEPS` (default 4 × 120) run longer: the
//! issue's 100 × 300; `HANDCLAY_SCULPT_FIRST` starts at another sequence (to rerun one).

use handclay_clay::volume::VolumeClay;
use handclay_clay::{Clay, ClayConfig, Primitive};
use handclay_geometry::mesh::Point;
use handclay_geometry::solid::check;

mod strokes;

use strokes::{env, sequence};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn random_sculpting_keeps_a_closed_solid_and_its_volume() {
    let (n, steps) = (
        env("HANDCLAY_SCULPT_SEQUENCES", 4),
        env("HANDCLAY_SCULPT_STEPS", 120),
    );
    let cfg = ClayConfig::default();
    let start = VolumeClay::new(cfg.clone()).unwrap();
    let (mut drift, mut surface_drift, mut worst_fold) = (Vec::new(), Vec::new(), 0.0f64);
    let first = env("HANDCLAY_SCULPT_FIRST", 0);
    for s in first..first + n {
        let seed = 0x5c01_u64 + s as u64;
        let centre = Point::from(cfg.lattice.centre);
        let seq = sequence(seed, steps, centre, cfg.lattice.half_size);
        let mut clay = start.clone();
        let mut surface = Clay::new(cfg.clone()).unwrap();
        let sv0 = surface.volume();
        let (mut cut, mut owed) = (0.0, 0.0f64);
        for (k, w) in seq.windows(2).enumerate() {
            let r = clay.step(&w[0], &w[1]).unwrap();
            cut += r.removed_mm3;
            owed = r.owed_mm3;
            if std::env::var("HANDCLAY_SCULPT_TRACE").is_ok() {
                eprintln!("step {k}: {r:?} volume {:.1}", clay.volume());
            }
            surface.step(&w[0], &w[1]).unwrap();
        }
        let mesh = clay.mesh();
        let c = check(&mesh.polygons());
        let d = c.volume / clay.start_volume - 1.0;
        let sd = surface.volume() / sv0 - 1.0;
        eprintln!(
            "sequence {s}: volume clay {} triangles, {} crossing, {} folded (largest turn {:.0}°), volume {:+.3} % ({:.0} mm³ cut and put back, {owed:.1} owed), thinnest wall {:?}; surface clay {:+.2} %",
            c.triangles,
            c.self_intersecting_triangles,
            c.folded_edges,
            c.max_fold_deg,
            d * 100.0,
            cut,
            c.thinnest_wall,
            sd * 100.0
        );
        assert!(c.is_solid(), "sequence {s}: not a solid: {c:?}");
        assert_eq!(c.non_manifold_edges + c.boundary_edges, 0, "{c:?}");
        // The mesh's own volume, not the clay's bookkeeping: within ±2 % (the bound;
        // doing nothing keeps 0 %, the surface clay drifts by the figure printed beside).
        assert!(d.abs() <= 0.02, "sequence {s}: volume {:+.2} %", d * 100.0);
        assert!((c.volume - clay.volume()).abs() <= 1e-6 * c.volume);
        drift.push(d.abs());
        surface_drift.push(sd.abs());
        worst_fold = worst_fold.max(c.max_fold_deg);
    }
    eprintln!(
        "{n} sequences of {steps} steps: |volume change| median {:.3} % (surface clay {:.2} %), largest turn between faces {worst_fold:.0}°",
        median(drift) * 100.0,
        median(surface_drift) * 100.0
    );
}

/// A fingertip (8 mm across) pressed 3 mm into the top face and lifted: the volumetric clay
/// keeps a dent of about that depth where it pressed and leaves the face round it as it was
/// (the surface clay's figures beside: its 12.5 mm lattice moves the face round the dent too).
#[test]
fn a_fingertip_sized_dent_is_held() {
    let cfg = ClayConfig::default();
    let c = Point::from(cfg.lattice.centre);
    let top = c.z + cfg.lattice.half_size;
    let tip = |z: f64| {
        vec![Primitive::Sphere {
            c: Point::new(c.x + 3.0, c.y - 2.0, z + 4.0),
            r: 4.0,
        }]
    };
    let path: Vec<Vec<Primitive>> = (0..=10)
        .map(|i| tip(top + 2.0 - 0.5 * i as f64))
        .chain((0..=10).map(|i| tip(top - 3.0 + 0.5 * i as f64)))
        .collect();
    let mut volume = VolumeClay::new(cfg.clone()).unwrap();
    let mut surface = Clay::new(cfg.clone()).unwrap();
    let s_top = surface
        .surface
        .data
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    for w in path.windows(2) {
        volume.step(&w[0], &w[1]).unwrap();
        surface.step(&w[0], &w[1]).unwrap();
    }
    // The lowest point of the top face near the press, below the untouched top.
    let at = Point::new(c.x + 3.0, c.y - 2.0, 0.0);
    let dent = |pts: &[Point], top: f64, within: f64| {
        top - pts
            .iter()
            .filter(|p| {
                p.z > top - 20.0 && ((p.x - at.x).powi(2) + (p.y - at.y).powi(2)).sqrt() < within
            })
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min)
    };
    let mesh = volume.mesh();
    let v_dent = dent(&mesh.positions, top, 2.0);
    let s_dent = dent(&surface.surface.data, s_top, 2.0);
    // Beyond the fingertip and its rim the face is as it was.
    let far = |pts: &[Point], top: f64| {
        pts.iter()
            .filter(|p| {
                let r = ((p.x - at.x).powi(2) + (p.y - at.y).powi(2)).sqrt();
                p.z > top - 5.0 && r > 16.0 && (p.x - c.x).abs() < 25.0 && (p.y - c.y).abs() < 25.0
            })
            .map(|p| (p.z - top).abs())
            .fold(0.0, f64::max)
    };
    let (v_far, s_far) = (far(&mesh.positions, top), far(&surface.surface.data, s_top));
    let check = check(&mesh.polygons());
    eprintln!(
        "pressed 3.0 mm with a fingertip 8 mm across: volumetric clay's dent {v_dent:.2} mm, the face 16+ mm off moved ≤ {v_far:.2} mm; surface clay's dent {s_dent:.2} mm, its face 16+ mm off moved ≤ {s_far:.2} mm; volume {:+.3} %",
        (check.volume / volume.start_volume - 1.0) * 100.0
    );
    assert!((2.5..=3.3).contains(&v_dent), "dent {v_dent} mm");
    assert!(v_far <= 0.3, "the face moved {v_far} mm away from the dent");
    assert!(check.is_solid(), "{check:?}");
}

#[test]
fn bad_tools_and_configs_are_errors() {
    let mut clay = VolumeClay::new(ClayConfig::default()).unwrap();
    let ok = vec![Primitive::Sphere {
        c: Point::zeros(),
        r: 5.0,
    }];
    let nan = vec![Primitive::Sphere {
        c: Point::new(f64::NAN, 0.0, 0.0),
        r: 5.0,
    }];
    assert!(clay.step(&ok, &nan).is_err());
    assert!(clay.step(&ok, &[]).is_err());
    let mut cfg = ClayConfig::default();
    cfg.sdf.cell_mm = 0.0;
    assert!(VolumeClay::new(cfg).is_err());
    let text = handclay_clay::config::DEFAULT_TOML.replace("cell_mm = 1.25", "cell_mm = -1");
    let e = ClayConfig::parse(&text, "t.toml").unwrap_err().to_string();
    assert!(e.contains("sdf.cell_mm"), "{e}");
    // A tool far from the clay changes nothing.
    let far = vec![Primitive::Sphere {
        c: Point::new(0.0, 0.0, 500.0),
        r: 5.0,
    }];
    let before = clay.grid().phi.clone();
    let r = clay.step(&far, &far).unwrap();
    assert_eq!((r.cuts, r.points_cut), (0, 0));
    assert_eq!(clay.grid().phi, before);
}
