//! The shipped rigs, generated: `handclay rigs generate` writes them to `config/rigs/`, and a
//! test checks the files there are what this module generates.
//!
//! All cameras: 640×480, fx = fy = 700 px, principal point at the image centre, 400 mm from the
//! world origin (where the open hand's middle lies), looking at the origin. World: x along the
//! fingers of the home pose (towards the front camera), y towards the thumb, z up.
//! - thesis4: front (+x), side (+y, the thumb side), top (+z, image up = +x), and 45° above front.
//! - ortho3: front, side, top.
//! - polyN: one camera on every vertex of the regular polyhedron with N vertices (4 tetrahedron,
//!   6 octahedron, 8 cube, 12 icosahedron, 20 dodecahedron), circumradius 400 mm.
//! - fourth01…12 (thesis §5.4, poses not given there): front + side + top plus a fourth camera at
//!   elevation +45° and azimuth 0° (between front and top, the thesis's best), 90°, 180°, 270°;
//!   elevation 0° and azimuth 45°, 135°, 225°, 315°; elevation −45° and azimuth 0°, 90°, 180°, 270°.
//!   Azimuth turns from +x towards +y.

use handclay_config::rig::{CameraEntry, Intrinsics, LookAt, RigFile};
use nalgebra::Vector3;

pub const DISTANCE: f64 = 400.0;
pub const INTRINSICS: Intrinsics = Intrinsics {
    fx: 700.0,
    fy: 700.0,
    cx: 320.0,
    cy: 240.0,
};

fn camera(name: &str, dir: Vector3<f64>) -> CameraEntry {
    let d = dir.normalize();
    // Image up along world z, except for cameras looking (nearly) straight up or down.
    let up = if d.z.abs() > 0.99 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let eye = d * DISTANCE;
    let round = |v: f64| (v * 1e9).round() / 1e9;
    CameraEntry {
        name: name.to_string(),
        width: 640,
        height: 480,
        intrinsics: Some(INTRINSICS),
        look_at: Some(LookAt {
            eye: [round(eye.x), round(eye.y), round(eye.z)],
            target: [0.0, 0.0, 0.0],
            up,
        }),
        projection: None,
    }
}

fn spherical(el_deg: f64, az_deg: f64) -> Vector3<f64> {
    let (el, az) = (el_deg.to_radians(), az_deg.to_radians());
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

fn ortho() -> Vec<CameraEntry> {
    vec![
        camera("front", Vector3::x()),
        camera("side", Vector3::y()),
        camera("top", Vector3::z()),
    ]
}

pub fn polyhedron_vertices(n: usize) -> Vec<Vector3<f64>> {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let ip = 1.0 / phi;
    let mut v: Vec<Vector3<f64>> = Vec::new();
    let signs = [1.0, -1.0];
    match n {
        4 => {
            v = vec![
                Vector3::new(1.0, 1.0, 1.0),
                Vector3::new(1.0, -1.0, -1.0),
                Vector3::new(-1.0, 1.0, -1.0),
                Vector3::new(-1.0, -1.0, 1.0),
            ]
        }
        6 => {
            for k in 0..3 {
                for s in signs {
                    let mut e = Vector3::zeros();
                    e[k] = s;
                    v.push(e);
                }
            }
        }
        8 => {
            for a in signs {
                for b in signs {
                    for c in signs {
                        v.push(Vector3::new(a, b, c));
                    }
                }
            }
        }
        12 => {
            for a in signs {
                for b in signs {
                    v.push(Vector3::new(0.0, a, b * phi));
                    v.push(Vector3::new(a, b * phi, 0.0));
                    v.push(Vector3::new(a * phi, 0.0, b));
                }
            }
        }
        20 => {
            v = polyhedron_vertices(8);
            for a in signs {
                for b in signs {
                    v.push(Vector3::new(0.0, a * ip, b * phi));
                    v.push(Vector3::new(a * ip, b * phi, 0.0));
                    v.push(Vector3::new(a * phi, 0.0, b * ip));
                }
            }
        }
        _ => panic!("no regular polyhedron with {n} vertices"),
    }
    v.into_iter().map(|x| x.normalize()).collect()
}

/// The 12 fourth-camera positions as (elevation°, azimuth°).
pub const FOURTH_POSITIONS: [(f64, f64); 12] = [
    (45.0, 0.0),
    (45.0, 90.0),
    (45.0, 180.0),
    (45.0, 270.0),
    (0.0, 45.0),
    (0.0, 135.0),
    (0.0, 225.0),
    (0.0, 315.0),
    (-45.0, 0.0),
    (-45.0, 90.0),
    (-45.0, 180.0),
    (-45.0, 270.0),
];

/// Every shipped rig, by file name (without `.toml`).
pub fn shipped() -> Vec<RigFile> {
    let mut rigs = Vec::new();
    let mut thesis = ortho();
    thesis.push(camera("front45", spherical(45.0, 0.0)));
    rigs.push(RigFile {
        name: "thesis4".into(),
        description: Some(
            "the thesis's rig: front, side, top and 45° above front, 400 mm, 640×480".into(),
        ),
        camera: thesis,
    });
    rigs.push(RigFile {
        name: "ortho3".into(),
        description: Some("the three orthogonal views: front, side, top".into()),
        camera: ortho(),
    });
    for n in [4, 6, 8, 12, 20] {
        let cams = polyhedron_vertices(n)
            .iter()
            .enumerate()
            .map(|(i, d)| camera(&format!("v{i:02}"), *d))
            .collect();
        rigs.push(RigFile {
            name: format!("poly{n}"),
            description: Some(format!(
                "cameras on the {n} vertices of a regular polyhedron, 400 mm"
            )),
            camera: cams,
        });
    }
    for (i, (el, az)) in FOURTH_POSITIONS.iter().enumerate() {
        let mut cams = ortho();
        cams.push(camera("fourth", spherical(*el, *az)));
        rigs.push(RigFile {
            name: format!("fourth{:02}", i + 1),
            description: Some(format!(
                "front, side, top and a fourth camera at elevation {el}°, azimuth {az}°"
            )),
            camera: cams,
        });
    }
    rigs
}

/// A random rig: `n` cameras on the upper hemisphere (elevation 0°…80°) at 380–460 mm, looking
/// at the workspace's centre (within ±20 mm), no two closer than `min_separation_deg`
/// (relaxed when the hemisphere cannot hold that many).
pub fn random_hemisphere(n: usize, min_separation_deg: f64, rng: &mut crate::rng::Rng) -> RigFile {
    let mut dirs: Vec<Vector3<f64>> = Vec::new();
    let mut sep = min_separation_deg.to_radians().cos();
    let mut tries = 0;
    while dirs.len() < n {
        // Uniform on the spherical cap z ∈ [sin 0°, sin 80°].
        let z = rng.range(0.0, 80f64.to_radians().sin());
        let az = rng.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).sqrt();
        let d = Vector3::new(r * az.cos(), r * az.sin(), z);
        if dirs.iter().all(|e| e.dot(&d) < sep) {
            dirs.push(d);
        }
        tries += 1;
        if tries % 2000 == 0 {
            // Too tight for n cameras: relax by 2°.
            sep = (sep.acos() - 2f64.to_radians()).max(0.0).cos();
        }
    }
    let round = |v: f64| (v * 1e6).round() / 1e6;
    let camera = dirs
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let dist = rng.range(380.0, 460.0);
            let target = [
                round(rng.range(-20.0, 20.0)),
                round(rng.range(-20.0, 20.0)),
                round(rng.range(-20.0, 20.0)),
            ];
            let eye = d * dist + Vector3::from(target);
            CameraEntry {
                name: format!("r{i:02}"),
                width: 640,
                height: 480,
                intrinsics: Some(INTRINSICS),
                look_at: Some(LookAt {
                    eye: [round(eye.x), round(eye.y), round(eye.z)],
                    target,
                    up: [0.0, 0.0, 1.0],
                }),
                projection: None,
            }
        })
        .collect();
    RigFile {
        name: format!("random{n}"),
        description: Some(format!("{n} random cameras on the upper hemisphere")),
        camera,
    }
}
