//! Camera images of a calibration target for the simulated rig: each face a white, Lambert-lit
//! rectangle with its markers, in front of the textured backdrop of [`crate::camera_image`],
//! anti-aliased by supersampling (so the detector's sub-pixel corners have something to find)
//! and with Gaussian sensor noise.

use super::target::Target;
use crate::camera::Camera;
use crate::camera_image::{backdrop, Backdrop};
use crate::image::Rgb;
use crate::raster::NEAR;
use crate::rng::Rng;
use nalgebra::{Matrix3, Vector3};

/// How a target image is rendered.
#[derive(Clone, Copy, Debug)]
pub struct TargetRender {
    /// Sub-samples per pixel side (4: 16 samples per pixel, edges in 1/16 steps of coverage).
    pub supersample: u32,
    /// Gaussian sensor noise σ in grey levels per channel.
    pub noise: f64,
    /// Seed of the backdrop texture and the noise.
    pub seed: u64,
}

impl Default for TargetRender {
    fn default() -> Self {
        TargetRender {
            supersample: 4,
            noise: 0.0,
            seed: 1,
        }
    }
}

/// The colour of the target's white under full light (a slightly warm paper).
const PAPER: [f64; 3] = [250.0, 246.0, 238.0];

struct VisibleFace {
    /// Image (u, v, 1) → face (x·w, y·w, w).
    to_face: Matrix3<f64>,
    /// Face (x, y, 1) → depth in mm.
    depth: Vector3<f64>,
    face: usize,
    width: f64,
    height: f64,
    shade: f64,
}

/// Renders `target` as `cam` sees it over the backdrop; the image is `cam`'s size.
pub fn render_target(cam: &Camera, target: &Target, opts: &TargetRender) -> Rgb {
    let (w, h) = (cam.width, cam.height);
    let wall = backdrop(w, h, Backdrop::Checker, opts.seed);
    let p = cam.depth_p();
    let centre = cam.centre().unwrap_or_else(|_| Vector3::zeros());
    // Light from above and a little from the side, so the faces differ in brightness.
    let light = Vector3::new(0.3, 0.2, 1.0).normalize();
    let faces: Vec<VisibleFace> = target
        .faces
        .iter()
        .enumerate()
        .filter(|(_, f)| (centre - f.origin).dot(&f.normal) > 0.0)
        .filter_map(|(fi, f)| {
            // Face plane (x, y, 1) → image: P · [right | up | origin].
            let mut m = Matrix3::zeros();
            m.set_column(0, &(p.fixed_view::<3, 3>(0, 0) * f.right));
            m.set_column(1, &(p.fixed_view::<3, 3>(0, 0) * f.up));
            m.set_column(2, &(p * f.origin.push(1.0)));
            Some(VisibleFace {
                to_face: m.try_inverse()?,
                depth: m.row(2).transpose(),
                face: fi,
                width: f.width,
                height: f.height,
                shade: 0.5 + 0.5 * f.normal.dot(&light).max(0.0),
            })
        })
        .collect();
    let k = opts.supersample.max(1);
    let inv = 1.0 / (k * k) as f64;
    let mut rng = Rng::fork(opts.seed, 0x7a67);
    let mut img = Rgb::new(w, h, [0; 3]);
    for j in 0..h {
        for i in 0..w {
            let idx = (j * w + i) as usize;
            let mut acc = [0.0f64; 3];
            for sy in 0..k {
                for sx in 0..k {
                    let u = i as f64 + (sx as f64 + 0.5) / k as f64;
                    let v = j as f64 + (sy as f64 + 0.5) / k as f64;
                    let c =
                        sample(target, &faces, u, v).unwrap_or_else(|| wall[idx].map(f64::from));
                    for (a, c) in acc.iter_mut().zip(c) {
                        *a += c;
                    }
                }
            }
            for (ch, a) in acc.iter().enumerate() {
                let v = a * inv + opts.noise * rng.gauss();
                img.data[idx * 3 + ch] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    img
}

/// The colour seen at image point (u, v): the nearest face hit, or None (backdrop).
fn sample(target: &Target, faces: &[VisibleFace], u: f64, v: f64) -> Option<[f64; 3]> {
    let mut best: Option<(f64, [f64; 3])> = None;
    for f in faces {
        let q = f.to_face * Vector3::new(u, v, 1.0);
        if q.z.abs() < 1e-300 {
            continue;
        }
        let (x, y) = (q.x / q.z, q.y / q.z);
        if !(0.0..=f.width).contains(&x) || !(0.0..=f.height).contains(&y) {
            continue;
        }
        let depth = f.depth.dot(&Vector3::new(x, y, 1.0));
        if depth < NEAR || best.is_some_and(|(d, _)| d <= depth) {
            continue;
        }
        let r = target.reflectance(f.face, x, y) * f.shade;
        best = Some((depth, PAPER.map(|c| c * r)));
    }
    best.map(|(_, c)| c)
}
