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
    /// A room's wall as real cameras see it: squares of random colours of every hue,
    /// skin-like ones (beige, wood, brick) in places, under a fine multi-scale texture.
    Room,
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
    /// Row-major colours (only meaningful where `coverage` > 0).
    pub colour: Vec<[f32; 3]>,
    /// The fraction of each pixel the hand covers (0 or 1 unless anti-aliased).
    pub coverage: Vec<f32>,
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

/// Smooth random texture in −1..1 of feature size `scale` pixels: random values on a lattice,
/// interpolated bilinearly with a smooth step.
fn value_noise(seed: u64, x: f64, y: f64, scale: f64) -> f64 {
    let (u, v) = (x / scale, y / scale);
    let (i, j) = (u.floor(), v.floor());
    let (fu, fv) = (u - i, v - j);
    let (su, sv) = (fu * fu * (3.0 - 2.0 * fu), fv * fv * (3.0 - 2.0 * fv));
    let at = |a: f64, b: f64| {
        let k = ((a as i64 as u64) << 32) ^ (b as i64 as u64 & 0xffff_ffff);
        (hash(seed, 3, k) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let top = at(i, j) * (1.0 - su) + at(i + 1.0, j) * su;
    let bottom = at(i, j + 1.0) * (1.0 - su) + at(i + 1.0, j + 1.0) * su;
    top * (1.0 - sv) + bottom * sv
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
                Backdrop::Room => {
                    let mut r = Rng::fork(seed, ((y / CELL) as u64) << 32 | (x / CELL) as u64);
                    let v = r.range(0.25, 0.85);
                    if r.chance(0.15) {
                        [v as f32 * 255.0; 3]
                    } else if r.chance(0.1) {
                        // Skin-like: hues of skin, less or more saturated than skin.
                        let sat = if r.chance(0.5) {
                            r.range(0.12, 0.28)
                        } else {
                            r.range(0.55, 0.75)
                        };
                        hsv(r.range(12.0, 40.0), sat, v)
                    } else {
                        hsv(r.range(0.0, 360.0), r.range(0.2, 0.7), v)
                    }
                }
            };
            let wave = match kind {
                Backdrop::Checker => 1.0 + 0.08 * (fx / 23.0).sin() * (fy / 17.0).cos(),
                Backdrop::Room => {
                    (1.0 + 0.08 * (fx / 23.0).sin() * (fy / 17.0).cos())
                        * (1.0
                            + 0.10 * value_noise(seed, fx, fy, 5.0)
                            + 0.07 * value_noise(seed ^ 7, fx, fy, 13.0))
                }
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

/// How the hand is lit and drawn. [`Lighting::flat`] is the project's original scene (a light
/// fixed to each camera, flat facets, no highlight, hard edges); [`Lighting::real`] is what real
/// cameras see: one light in the room, so each camera sees a lit and a dark side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction towards the light in world axes; None: above-left of each camera, behind it.
    pub light: Option<Vector3<f64>>,
    /// Brightness of a surface facing away from the light, as a fraction of one facing it
    /// (0.45 flat; 0.25 real: the dark side at a quarter of the bright side).
    pub ambient: f32,
    /// Peak of the Blinn–Phong highlight in grey levels at albedo 1 (0: none).
    pub specular: f32,
    pub shininess: f32,
    /// Normals interpolated across faces (smooth skin) rather than one per facet.
    pub smooth: bool,
    /// Sub-samples per pixel side for the hand's edges (1: point-sampled, hard edges; 4: a
    /// 4×4 anti-aliased coverage).
    pub supersample: u32,
}

impl Lighting {
    pub const fn flat() -> Self {
        Lighting {
            light: None,
            ambient: 0.45,
            specular: 0.0,
            shininess: 1.0,
            smooth: false,
            supersample: 1,
        }
    }

    /// A desk lamp above and to the side of the workspace (world z is up), smooth shaded skin
    /// with a highlight, anti-aliased edges.
    pub fn real() -> Self {
        Lighting {
            light: Some(Vector3::new(0.55, -0.35, 0.76).normalize()),
            ambient: 0.25,
            specular: 70.0,
            shininess: 18.0,
            smooth: true,
            supersample: 4,
        }
    }
}

/// The camera of `cam` with `s`×`s` sub-pixels per pixel (sub-pixel (i, j) covers
/// [i/s, (i+1)/s) × [j/s, (j+1)/s) of the original's pixels).
fn subsampled(cam: &Camera, s: u32) -> Camera {
    let mut c = cam.clone();
    let k = s as f64;
    for j in 0..4 {
        c.p[(0, j)] *= k;
        c.p[(1, j)] *= k;
    }
    c.width *= s;
    c.height *= s;
    c
}

/// Area-weighted vertex normals of a closed, outward-oriented surface.
fn vertex_normals(points: &[Point], triangles: &[[u32; 3]]) -> Vec<Vector3<f64>> {
    let mut n = vec![Vector3::zeros(); points.len()];
    for t in triangles {
        let (a, b, c) = (
            points[t[0] as usize],
            points[t[1] as usize],
            points[t[2] as usize],
        );
        let f = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += f;
        }
    }
    for v in &mut n {
        let l = v.norm();
        if l > 0.0 {
            *v /= l;
        }
    }
    n
}

/// Renders the hand surface (closed, outward-oriented) into colour and coverage under the
/// flat lighting (see [`render_lit_hand`]).
pub fn render_hand(cam: &Camera, points: &[Point], triangles: &[[u32; 3]], seed: u64) -> HandLayer {
    render_lit_hand(cam, points, triangles, seed, &Lighting::flat())
}

/// Renders the hand surface (closed, outward-oriented) into colour and coverage: Lambert
/// shading plus ambient light and an optional highlight, over skin with a slight per-pixel
/// grain; nearest surface wins. `mask` is always the point-sampled (exact) silhouette; with
/// `supersample` > 1 the colour and `coverage` come from the sub-pixels, so edge pixels blend
/// hand and backdrop as a real lens and sensor do.
pub fn render_lit_hand(
    cam: &Camera,
    points: &[Point],
    triangles: &[[u32; 3]],
    seed: u64,
    light: &Lighting,
) -> HandLayer {
    let s = light.supersample.max(1);
    let fine = if s > 1 {
        subsampled(cam, s)
    } else {
        cam.clone()
    };
    let (colour_s, mask_s) = shade(&fine, cam, points, triangles, light);
    let (w, h) = (cam.width, cam.height);
    let n = (w * h) as usize;
    let (mut colour, mut coverage, mask) = if s == 1 {
        let cov = mask_s.data.iter().map(|&m| f32::from(m != 0)).collect();
        (colour_s, cov, mask_s)
    } else {
        let mut colour = vec![[0.0f32; 3]; n];
        let mut coverage = vec![0.0f32; n];
        let fw = fine.width as usize;
        for (k, (c, cov)) in colour.iter_mut().zip(coverage.iter_mut()).enumerate() {
            let (x, y) = (k % w as usize, k / w as usize);
            let mut sum = [0.0f32; 3];
            let mut hits = 0u32;
            for dy in 0..s as usize {
                let row = (y * s as usize + dy) * fw + x * s as usize;
                for dx in 0..s as usize {
                    if mask_s.data[row + dx] != 0 {
                        let v = colour_s[row + dx];
                        sum = [sum[0] + v[0], sum[1] + v[1], sum[2] + v[2]];
                        hits += 1;
                    }
                }
            }
            if hits > 0 {
                *c = sum.map(|v| v / hits as f32);
                *cov = hits as f32 / (s * s) as f32;
            }
        }
        // The exact silhouette: the same surface point-sampled at pixel centres.
        let (_, mask) = shade(cam, cam, points, triangles, &Lighting::flat());
        (colour, coverage, mask)
    };
    for (k, c) in colour.iter_mut().enumerate() {
        if coverage[k] > 0.0 {
            let g = (hash(seed, 2, k as u64) >> 11) as f64 / (1u64 << 53) as f64;
            let g = 1.0 + 0.06 * (g as f32 - 0.5);
            *c = c.map(|v| v * g);
        }
    }
    // A point-sampled edge pixel the sub-pixels missed keeps the hand's colour there.
    for (c, &m) in coverage.iter_mut().zip(&mask.data) {
        if m != 0 && *c == 0.0 {
            *c = 1.0 / (s * s) as f32;
        }
    }
    HandLayer {
        colour,
        coverage,
        mask,
    }
}

/// Scan-converts the surface in `cam` (possibly a sub-sampled camera of `view`): per pixel the
/// nearest surface's shaded colour and the coverage mask.
fn shade(
    cam: &Camera,
    view: &Camera,
    points: &[Point],
    triangles: &[[u32; 3]],
    light: &Lighting,
) -> (Vec<[f32; 3]>, Mask) {
    let (w, h) = (cam.width, cam.height);
    let n = (w * h) as usize;
    let mut colour = vec![[0.0f32; 3]; n];
    let mut mask = Mask::new(w, h);
    let mut inv_depth = vec![0.0f64; n];
    let mut proj = Vec::new();
    project_all(cam, points, &mut proj);
    let (rot, centre) = match view.decompose() {
        Ok(d) => (d.r, d.centre),
        Err(_) => (nalgebra::Matrix3::identity(), Vector3::zeros()),
    };
    // Towards the light in world axes. The flat scene's light is above-left of each camera,
    // behind it (x right, y down, z forward): the shadow offset of [`Shadow`] agrees with it.
    let to_light = light
        .light
        .unwrap_or_else(|| rot.transpose() * Vector3::new(-0.5, -0.6, -1.0).normalize());
    let normals = if light.smooth {
        vertex_normals(points, triangles)
    } else {
        Vec::new()
    };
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
        let face = nrm / len;
        let to_eye = (centre - (pa + pb + pc) / 3.0).normalize();
        // Seen from behind (a hidden face, or one at a fold): light its visible side.
        let flip = if to_eye.dot(&face) < 0.0 { -1.0 } else { 1.0 };
        let vn = |i: usize| -> Vector3<f64> {
            if light.smooth {
                normals[t[i] as usize] * flip
            } else {
                face * flip
            }
        };
        let (na, nb, nc) = (vn(0), vn(1), vn(2));
        let half = (to_light + to_eye).normalize();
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
                        // The clipped triangle's corners are not the face's: shade smoothly
                        // only when unclipped (the near plane is far from the hand).
                        let nrm = if light.smooth && s == tri {
                            let v = na * (1.0 - l1 - l2) + nb * l1 + nc * l2;
                            v.normalize()
                        } else {
                            face * flip
                        };
                        let lambert = nrm.dot(&to_light).max(0.0) as f32;
                        let diffuse = light.ambient + (1.0 - light.ambient) * lambert;
                        let spec = if light.specular > 0.0 && lambert > 0.0 {
                            light.specular * (nrm.dot(&half).max(0.0) as f32).powf(light.shininess)
                        } else {
                            0.0
                        };
                        colour[k] = SKIN.map(|v| v * diffuse + spec);
                        mask.data[k] = 255;
                    }
                }
            })
        });
    }
    (colour, mask)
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

/// One camera image: the backdrop (times the shadow, if any), the hand blended over it by its
/// coverage (if any), times the camera's per-channel `gain` (exposure and white balance: 1 for
/// the frames the background was learnt from), plus Gaussian noise of `sigma` grey levels per
/// channel, rounded and clamped to 8 bits (bright pixels saturate, as a sensor's do).
#[allow(clippy::too_many_arguments)]
pub fn compose(
    width: u32,
    height: u32,
    backdrop: &[[f32; 3]],
    hand: Option<&HandLayer>,
    shadow: Option<&[f32]>,
    gain: [f32; 3],
    sigma: f64,
    rng: &mut Rng,
) -> Rgb {
    let mut img = Rgb::new(width, height, [0; 3]);
    for (k, px) in img.data.chunks_exact_mut(3).enumerate() {
        let s = shadow.map_or(1.0, |s| s[k]);
        let wall = backdrop[k].map(|v| v * s);
        let c = match hand {
            Some(l) if l.coverage[k] > 0.0 => {
                let a = l.coverage[k];
                [0, 1, 2].map(|i| a * l.colour[k][i] + (1.0 - a) * wall[i])
            }
            _ => wall,
        };
        for ((o, v), g) in px.iter_mut().zip(c).zip(gain) {
            *o = ((v * g) as f64 + sigma * rng.gauss())
                .round()
                .clamp(0.0, 255.0) as u8;
        }
    }
    img
}

/// A live frame's exposure and white balance against the background frames': an overall
/// factor within 1 ± `amount` and a per-channel tint, each channel within 1 ± `amount`.
pub fn exposure_gain(amount: f64, rng: &mut Rng) -> [f32; 3] {
    if amount <= 0.0 {
        return [1.0; 3];
    }
    let overall = 1.0 + rng.range(-amount, amount);
    [0; 3].map(|_| {
        let g = overall * (1.0 + rng.range(-0.3 * amount, 0.3 * amount));
        g.clamp(1.0 - amount, 1.0 + amount) as f32
    })
}

/// Everything about a simulated camera image but the hand's shape: backdrop, light, the hand's
/// cast shadow, the live frames' exposure change and the sensor noise.
#[derive(Clone, Copy, Debug)]
pub struct Scene {
    pub backdrop: Backdrop,
    pub lighting: Lighting,
    pub shadow: Shadow,
    /// Largest exposure / white-balance change of a live frame against the empty frames.
    pub exposure: f64,
    /// Sensor noise σ in grey levels.
    pub noise: f64,
}

impl Scene {
    /// The project's original scene: flat light, hard edges, a fixed exposure.
    pub fn flat(backdrop: Backdrop, noise: f64) -> Self {
        Scene {
            backdrop,
            lighting: Lighting::flat(),
            shadow: Shadow::default(),
            exposure: 0.0,
            noise,
        }
    }

    /// All of what real scenes have on: a room's wall with skin-like hues in places, one lamp
    /// (the dark side at 25 %), highlights, anti-aliased edges, a deeper cast shadow, exposure
    /// and white balance within ±20 % of the empty frames', noise σ 5.
    pub fn real() -> Self {
        Scene {
            backdrop: Backdrop::Room,
            lighting: Lighting::real(),
            shadow: Shadow {
                factor: 0.5,
                ..Shadow::default()
            },
            exposure: 0.2,
            noise: 5.0,
        }
    }
}

/// One camera's simulated images of `scene`: the live frame with the hand, `background_frames`
/// empty frames (each its own noise draw, at the learnt exposure), and the exact silhouette.
/// Deterministic per `seed`.
pub fn camera_views(
    cam: &Camera,
    points: &[Point],
    triangles: &[[u32; 3]],
    scene: &Scene,
    seed: u64,
    background_frames: usize,
) -> (Rgb, Vec<Rgb>, Mask) {
    let (w, h) = (cam.width, cam.height);
    let wall = backdrop(w, h, scene.backdrop, seed);
    let hand = render_lit_hand(cam, points, triangles, seed, &scene.lighting);
    let shadow = shadow_map(&hand.mask, &scene.shadow);
    let mut rng = Rng::fork(seed, 0);
    let gain = exposure_gain(scene.exposure, &mut Rng::fork(seed, 0x6761_696e));
    let live = compose(
        w,
        h,
        &wall,
        Some(&hand),
        Some(&shadow),
        gain,
        scene.noise,
        &mut rng,
    );
    let empty = (0..background_frames)
        .map(|k| {
            let mut rng = Rng::fork(seed, 1 + k as u64);
            compose(w, h, &wall, None, None, [1.0; 3], scene.noise, &mut rng)
        })
        .collect();
    (live, empty, hand.mask)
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
            [1.0; 3],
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
