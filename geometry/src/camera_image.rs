//! Simulated colour camera images: a shaded, skin-coloured hand over a textured backdrop, with
//! the hand's soft shadow on the backdrop and Gaussian sensor noise — and the empty backdrop —
//! so that segmentation (processes/capture's `segment`) is tested against exact silhouettes.
//!
//! The hand is point-sampled with the silhouette rule of [`crate::raster`] (no anti-aliasing):
//! its pixels are exactly the exact silhouette's, so a segmentation's errors are its own.

use crate::camera::Camera;
use crate::image::{Mask, Rgb};
use crate::mesh::Point;
use crate::raster::{clip_near, project_all, scan_triangle, signed_area};
use crate::rng::Rng;
use nalgebra::Vector3;

/// Skin albedo (linear 0..255 scale), a light Caucasian skin tone.
pub const SKIN: [f32; 3] = [205.0, 150.0, 120.0];
/// The key colour of the blue backdrop (the thesis's blue boards).
pub const KEY_BLUE: [u8; 3] = [40, 75, 190];

/// What is behind the hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backdrop {
    /// A room-like textured wall: 32-px squares of random cool colours and greys (hues away
    /// from skin, as a background model needs some colour contrast), a smooth brightness wave
    /// and a fixed per-pixel grain.
    Checker,
    /// A uniform blue board ([`KEY_BLUE`]) with a smooth brightness falloff, for chroma keying.
    KeyBlue,
}

/// The hand's soft shadow on the backdrop.
#[derive(Clone, Copy, Debug)]
pub struct Shadow {
    /// Where the shadow falls relative to the hand, as a fraction of the image's width and height.
    pub offset: (f64, f64),
    /// Blur radius in pixels (two box passes: a soft penumbra).
    pub blur: u32,
    /// Brightness factor under the full shadow (0.6: the key light is 40 % of the light).
    pub factor: f32,
}

impl Default for Shadow {
    fn default() -> Self {
        Shadow {
            offset: (0.03, 0.03),
            blur: 6,
            factor: 0.6,
        }
    }
}

/// The noise-free hand as one camera sees it: colour and coverage per pixel.
pub struct HandLayer {
    /// Row-major colours (only meaningful where `mask` is set).
    pub colour: Vec<[f32; 3]>,
    /// The hand's pixels: equal to the exact silhouette.
    pub mask: Mask,
}

fn hash(seed: u64, a: u64, b: u64) -> u64 {
    Rng::fork(seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15), b).next_u64()
}

fn hsv(h: f64, s: f64, v: f64) -> [f32; 3] {
    let c = v * s;
    let hp = (h / 60.0).rem_euclid(6.0);
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m].map(|u| (u * 255.0) as f32)
}

/// The noise-free backdrop of a `width` × `height` camera: the same for every frame of a seed.
pub fn backdrop(width: u32, height: u32, kind: Backdrop, seed: u64) -> Vec<[f32; 3]> {
    const CELL: u32 = 32;
    let mut out = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let (fx, fy) = (x as f64, y as f64);
            let base = match kind {
                Backdrop::Checker => {
                    let mut r = Rng::fork(seed, ((y / CELL) as u64) << 32 | (x / CELL) as u64);
                    let v = r.range(0.3, 0.8);
                    if r.chance(0.25) {
                        [v as f32 * 255.0; 3]
                    } else {
                        // Greens through blues to violets: 90°..300°, never skin's ~20°.
                        hsv(r.range(90.0, 300.0), r.range(0.25, 0.6), v)
                    }
                }
                Backdrop::KeyBlue => KEY_BLUE.map(f32::from),
            };
            let wave = match kind {
                Backdrop::Checker => 1.0 + 0.08 * (fx / 23.0).sin() * (fy / 17.0).cos(),
                Backdrop::KeyBlue => {
                    let (dx, dy) = (fx / width as f64 - 0.5, fy / height as f64 - 0.5);
                    1.1 - 0.5 * (dx * dx + dy * dy)
                }
            };
            let grain = 1.0
                + 0.04
                    * ((hash(seed, 1, (y as u64) << 32 | x as u64) >> 11) as f64
                        / (1u64 << 53) as f64
                        - 0.5);
            let k = (wave * grain) as f32;
            out.push(base.map(|c| c * k));
        }
    }
    out
}

/// Renders the hand surface (closed, outward-oriented) into colour and coverage: flat Lambert
/// shading from a key light above and left of the camera plus ambient light, over skin with a
/// slight per-pixel grain; nearest surface wins.
pub fn render_hand(cam: &Camera, points: &[Point], triangles: &[[u32; 3]], seed: u64) -> HandLayer {
    let (w, h) = (cam.width, cam.height);
    let n = (w * h) as usize;
    let mut colour = vec![[0.0f32; 3]; n];
    let mut mask = Mask::new(w, h);
    let mut inv_depth = vec![0.0f64; n];
    let mut proj = Vec::new();
    project_all(cam, points, &mut proj);
    let (rot, centre) = match cam.decompose() {
        Ok(d) => (d.r, d.centre),
        Err(_) => (nalgebra::Matrix3::identity(), Vector3::zeros()),
    };
    // Towards the light in camera axes (x right, y down, z forward): from above-left, behind
    // the camera; the shadow offset of [`Shadow`] (down-right) is consistent with it.
    let light = Vector3::new(-0.5, -0.6, -1.0).normalize();
    for t in triangles {
        let (pa, pb, pc) = (
            points[t[0] as usize],
            points[t[1] as usize],
            points[t[2] as usize],
        );
        let nrm = (pb - pa).cross(&(pc - pa));
        let len = nrm.norm();
        if len == 0.0 {
            continue;
        }
        let mut n_cam = rot * (nrm / len);
        // Seen from behind (a hidden face, or one at a fold): light its visible side.
        if (centre - (pa + pb + pc) / 3.0).dot(&(nrm / len)) < 0.0 {
            n_cam = -n_cam;
        }
        let shade = (0.45 + 0.55 * n_cam.dot(&light).max(0.0)) as f32;
        let tri = [
            proj[t[0] as usize],
            proj[t[1] as usize],
            proj[t[2] as usize],
        ];
        clip_near(tri, |s| {
            let (a, b, c) = (s[0], s[1], s[2]);
            let area = signed_area(&s);
            if area == 0.0 {
                return;
            }
            scan_triangle(s, w, h, |j, i0, i1| {
                let y = j as f64 + 0.5;
                for i in i0..=i1 {
                    let x = i as f64 + 0.5;
                    // Barycentric weights; 1/depth is affine in screen space.
                    let l1 = ((x - a[0]) * (c[1] - a[1]) - (y - a[1]) * (c[0] - a[0])) / area;
                    let l2 = ((b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])) / area;
                    let iz = (1.0 - l1 - l2) / a[2] + l1 / b[2] + l2 / c[2];
                    let k = (j * w + i) as usize;
                    if iz > inv_depth[k] {
                        inv_depth[k] = iz;
                        colour[k] = SKIN.map(|v| v * shade);
                        mask.data[k] = 255;
                    }
                }
            })
        });
    }
    for (k, c) in colour.iter_mut().enumerate() {
        if mask.data[k] != 0 {
            let g = (hash(seed, 2, k as u64) >> 11) as f64 / (1u64 << 53) as f64;
            let g = 1.0 + 0.06 * (g as f32 - 0.5);
            *c = c.map(|v| v * g);
        }
    }
    HandLayer { colour, mask }
}

/// Brightness factor per pixel of the hand's shadow: the silhouette moved by `shadow.offset`,
/// blurred, 1 where unshadowed and `shadow.factor` under the full shadow.
pub fn shadow_map(mask: &Mask, shadow: &Shadow) -> Vec<f32> {
    let (w, h) = (mask.width as i64, mask.height as i64);
    let dx = (shadow.offset.0 * w as f64).round() as i64;
    let dy = (shadow.offset.1 * h as f64).round() as i64;
    let mut cover = vec![0.0f32; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = (x - dx, y - dy);
            if sx >= 0 && sy >= 0 && sx < w && sy < h && mask.data[(sy * w + sx) as usize] != 0 {
                cover[(y * w + x) as usize] = 1.0;
            }
        }
    }
    for _ in 0..2 {
        cover = box_blur(&cover, w as usize, h as usize, shadow.blur as usize);
    }
    cover
        .iter()
        .map(|c| 1.0 - (1.0 - shadow.factor) * c)
        .collect()
}

/// Separable box blur of radius `r` (edges clamped).
fn box_blur(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    if r == 0 {
        return src.to_vec();
    }
    let pass = |src: &[f32], n: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![0.0f32; src.len()];
        let norm = 1.0 / (2 * r + 1) as f32;
        for l in 0..lines {
            let mut acc = 0.0f32;
            let sample = |i: i64| src[at(l, i.clamp(0, n as i64 - 1) as usize)];
            for i in -(r as i64)..=r as i64 {
                acc += sample(i);
            }
            for i in 0..n {
                out[at(l, i)] = acc * norm;
                acc += sample(i as i64 + r as i64 + 1) - sample(i as i64 - r as i64);
            }
        }
        out
    };
    let rows = pass(src, w, h, &|l, i| l * w + i);
    pass(&rows, h, w, &|l, i| i * w + l)
}

/// One camera image: the backdrop (times the shadow, if any), the hand over it (if any), and
/// Gaussian noise of `sigma` grey levels per channel, rounded and clamped to 8 bits.
pub fn compose(
    width: u32,
    height: u32,
    backdrop: &[[f32; 3]],
    hand: Option<&HandLayer>,
    shadow: Option<&[f32]>,
    sigma: f64,
    rng: &mut Rng,
) -> Rgb {
    let mut img = Rgb::new(width, height, [0; 3]);
    for (k, px) in img.data.chunks_exact_mut(3).enumerate() {
        let c = match hand {
            Some(l) if l.mask.data[k] != 0 => l.colour[k],
            _ => {
                let s = shadow.map_or(1.0, |s| s[k]);
                backdrop[k].map(|v| v * s)
            }
        };
        for (o, v) in px.iter_mut().zip(c) {
            *o = (v as f64 + sigma * rng.gauss()).round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::HandModel;
    use crate::raster::{quads_to_triangles, SilhouetteRenderer};
    use crate::rigs;

    #[test]
    fn hand_pixels_are_the_exact_silhouette_and_the_shadow_darkens_only_the_backdrop() {
        let model = HandModel::new(handclay_config::hand::HandSpec::default_adult());
        let posed = model.pose(&model.flat_pose(), 2);
        let tris = quads_to_triangles(model.faces(2));
        let rig = rigs::shipped().into_iter().next().unwrap();
        let cams = crate::camera::rig_cameras(&rig).unwrap();
        let cam = &cams[0];
        let layer = render_hand(cam, &posed.surface, &tris, 1);
        let mut exact = Mask::new(0, 0);
        SilhouetteRenderer::default().render(cam, &posed.surface, &tris, &mut exact);
        assert!(exact.count() > 1000);
        assert_eq!(layer.mask, exact);
        let shadow = shadow_map(&layer.mask, &Shadow::default());
        let lo = shadow.iter().cloned().fold(1.0f32, f32::min);
        assert!((lo - 0.6).abs() < 1e-3, "full shadow {lo}");
        let bd = backdrop(cam.width, cam.height, Backdrop::Checker, 1);
        let img = compose(
            cam.width,
            cam.height,
            &bd,
            Some(&layer),
            Some(&shadow),
            0.0,
            &mut Rng::new(1),
        );
        let shadowed = (0..bd.len()).filter(|&k| exact.data[k] == 0 && shadow[k] < 0.7);
        let mut n = 0;
        for k in shadowed {
            let got = img.data[k * 3 + 1] as f32;
            assert!((got - bd[k][1] * shadow[k]).abs() <= 0.5 + 1e-3);
            n += 1;
        }
        assert!(n > 500, "{n} shadowed backdrop pixels");
    }
}
