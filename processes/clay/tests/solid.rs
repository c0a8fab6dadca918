//! Random sculpting keeps the surface clay a solid (`solid_guard`): fingertip spheres and
//! finger capsules on random paths into and along the clay, checked after every sequence by
//! `handclay_geometry::solid` (which agrees with MeshLab, tools/handclay/tests/clay_check.rs).
//! The same sequences without the guard (`keep_solid = false`, the clay as it was) are run
//! beside them: they fold through themselves, so the check can fail.
//!
//! `HANDCLAY_SCULPT_SEQUENCES` and `HANDCLAY_SCULPT_STEPS` (default 8 × 120) run longer: the
//! issue's 100 × 300; `HANDCLAY_SCULPT_FIRST` starts at another sequence (to rerun one).

use handclay_clay::{Clay, ClayConfig};
use handclay_geometry::solid::{check, Polygons};

mod strokes;

use strokes::{env, sequence};

fn polygons(c: &Clay) -> Polygons {
    let m = c.mesh();
    Polygons {
        positions: m.positions,
        faces: m.faces.iter().map(|f| f.to_vec()).collect(),
    }
}

#[test]
fn random_sculpting_never_folds_the_clay_through_itself() {
    let (n, steps) = (
        env("HANDCLAY_SCULPT_SEQUENCES", 8),
        env("HANDCLAY_SCULPT_STEPS", 120),
    );
    let mut unguarded_bad = 0;
    let mut worst = (0usize, 0usize);
    let mut drift = Vec::new();
    let first = env("HANDCLAY_SCULPT_FIRST", 0);
    for s in first..first + n {
        let seed = 0x5c01_u64 + s as u64;
        let mut runs = Vec::new();
        for keep in [true, false] {
            let mut cfg = ClayConfig::default();
            cfg.solver.keep_solid = keep;
            let mut clay = Clay::new(cfg).unwrap();
            let (lo, hi) = clay.surface.bounds();
            let seq = sequence(seed, steps, (lo + hi) * 0.5, (hi.x - lo.x) * 0.5);
            let v0 = clay.volume();
            let start = clay.surface.data.clone();
            let (mut kept, mut touched) = (0.0, 0);
            for w in seq.windows(2) {
                let r = clay.step(&w[0], &w[1]).unwrap();
                if r.moved > 0 {
                    kept += r.kept;
                    touched += 1;
                }
            }
            let dent = start
                .iter()
                .zip(&clay.surface.data)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            runs.push((
                check(&polygons(&clay)),
                clay.volume() / v0 - 1.0,
                dent,
                kept / touched.max(1) as f64,
                touched,
            ));
        }
        let (g, u) = (&runs[0], &runs[1]);
        eprintln!(
            "sequence {s}: guarded {} crossing / {} folded, volume {:+.2} %, deepest move {:.1} mm, {:.0} % of each touching step kept; unguarded {} / {} ({:+.2} %)",
            g.0.self_intersecting_triangles,
            g.0.folded_edges,
            g.1 * 100.0,
            g.2,
            g.3 * 100.0,
            u.0.self_intersecting_triangles,
            u.0.folded_edges,
            u.1 * 100.0
        );
        assert!(
            g.0.closed && g.0.oriented && g.0.non_manifold_vertices == 0,
            "{:?}",
            g.0
        );
        worst.0 = worst.0.max(g.0.self_intersecting_triangles);
        worst.1 = worst.1.max(g.0.folded_edges);
        // The guard must not just refuse: where the tool pressed in for a while, the clay
        // still moved (the unguarded run's largest move is no yardstick: its spikes).
        if g.4 >= 10 {
            assert!(
                g.2 > 3.0,
                "guarded clay hardly moved: {:.1} mm, {:.0} % kept",
                g.2,
                g.3 * 100.0
            );
        }
        unguarded_bad += usize::from(u.0.self_intersecting_triangles > 0 || u.0.folded_edges > 0);
        drift.push(g.1);
    }
    eprintln!(
        "{n} sequences × {steps} steps: guarded worst {} crossing, {} folded; unguarded folded or crossed in {unguarded_bad}",
        worst.0, worst.1
    );
    assert_eq!(worst, (0, 0), "the guarded clay folded or crossed");
    assert!(
        unguarded_bad > 0,
        "no sequence folded even unguarded: the test cannot fail"
    );
}
