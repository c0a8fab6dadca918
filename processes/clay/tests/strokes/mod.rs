//! The random sculpting strokes tests/solid.rs and tests/volume.rs both run.

use handclay_clay::Primitive;
use handclay_geometry::mesh::Point;
use handclay_geometry::rng::Rng;

/// A count from the environment (e.g. `HANDCLAY_SCULPT_SEQUENCES`), else `default`.
pub fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A random stroke: a fingertip sphere or a finger capsule starting above the clay (centre
/// `centre`, half-size `half`), pressed in and dragged along and through it — mostly straight,
/// sometimes turning, pulled back towards the clay when it strays (push only).
pub fn sequence(seed: u64, steps: usize, centre: Point, half: f64) -> Vec<Vec<Primitive>> {
    let mut rng = Rng::new(seed);
    let mut pos = centre + Point::new(rng.range(-half, half), rng.range(-half, half), half + 10.0);
    let mut dir = Point::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 0.2),
    );
    let r = rng.range(5.0, 9.0);
    let capsule = rng.range(0.0, 1.0) < 0.4;
    (0..steps)
        .map(|_| {
            if rng.range(0.0, 1.0) < 0.1 {
                dir = Point::new(
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 0.5),
                );
            }
            pos += dir.normalize() * rng.range(1.0, 4.0) + (centre - pos) * 0.02;
            vec![if capsule {
                Primitive::Capsule {
                    a: pos,
                    b: pos + Point::new(-25.0, 0.0, 12.0),
                    r,
                }
            } else {
                Primitive::Sphere { c: pos, r }
            }]
        })
        .collect()
}
