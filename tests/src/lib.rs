//! Helpers for handclay's cross-crate tests: fixture paths and point-set comparison.

use handclay_geometry::Point;
use std::collections::HashMap;
use std::path::PathBuf;

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

/// Reads "x y z" lines (comments with #).
pub fn read_points(path: &std::path::Path) -> Vec<Point> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let c: Vec<f64> = l.split_whitespace().map(|s| s.parse().unwrap()).collect();
            Point::new(c[0], c[1], c[2])
        })
        .collect()
}

/// The largest distance from a point of `a` to its nearest point of `b`, and whether the
/// nearest-point map is one-to-one (so the sets match as sets, not just cover each other).
pub fn match_point_sets(a: &[Point], b: &[Point], cell: f64) -> (f64, bool) {
    let key = |p: &Point| {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in b.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    let mut worst = 0.0f64;
    let mut used = vec![false; b.len()];
    let mut injective = a.len() == b.len();
    for p in a {
        let k = key(p);
        let mut best = (f64::INFINITY, usize::MAX);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = grid.get(&(k.0 + dx, k.1 + dy, k.2 + dz)) {
                        for &i in v {
                            let d = (b[i] - p).norm();
                            if d < best.0 {
                                best = (d, i);
                            }
                        }
                    }
                }
            }
        }
        worst = worst.max(best.0);
        if best.1 == usize::MAX || used[best.1] {
            injective = false;
        } else {
            used[best.1] = true;
        }
    }
    (worst, injective)
}
