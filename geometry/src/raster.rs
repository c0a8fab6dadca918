//! Triangle rasterisation: exact binary silhouettes and a small shaded z-buffer renderer.
//!
//! Silhouette rule: pixel (i, j) is inside when its centre (i + 0.5, j + 0.5) lies inside or on
//! the boundary of at least one projected triangle of the surface. Triangles that cross the
//! camera's plane are clipped against depth ≥ NEAR (mm) first, so nothing behind the camera is
//! ever projected.

use crate::camera::Camera;
use crate::image::{Mask, Rgb};
use crate::mesh::Point;
use nalgebra::Vector3;

/// Near clipping depth in mm.
pub const NEAR: f64 = 1.0;

/// Homogeneous image coordinates (u·w, v·w, w) with w the depth in mm, for every point, whatever
/// the scale and sign of the camera's P.
pub fn project_all(cam: &Camera, points: &[Point], out: &mut Vec<[f64; 3]>) {
    let p = cam.depth_p();
    out.clear();
    out.extend(points.iter().map(|x| {
        let h = p * x.push(1.0);
        [h.x, h.y, h.z]
    }));
}

/// Clips a triangle in homogeneous image coordinates against w ≥ NEAR; calls `emit` with each
/// resulting screen-space triangle (u, v, w).
#[inline]
pub(crate) fn clip_near(tri: [[f64; 3]; 3], mut emit: impl FnMut([[f64; 3]; 3])) {
    let inside = |h: &[f64; 3]| h[2] >= NEAR;
    let n_in = tri.iter().filter(|h| inside(h)).count();
    let to_screen = |h: [f64; 3]| [h[0] / h[2], h[1] / h[2], h[2]];
    if n_in == 3 {
        emit(tri.map(to_screen));
        return;
    }
    if n_in == 0 {
        return;
    }
    let mut poly: Vec<[f64; 3]> = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        if inside(&a) {
            poly.push(a);
        }
        if inside(&a) != inside(&b) {
            let t = (NEAR - a[2]) / (b[2] - a[2]);
            poly.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, NEAR]);
        }
    }
    for k in 1..poly.len() - 1 {
        emit([
            to_screen(poly[0]),
            to_screen(poly[k]),
            to_screen(poly[k + 1]),
        ]);
    }
}

/// Signed area of a screen triangle: negative when it faces the camera (counter-clockwise seen
/// from outside appears clockwise with v pointing down).
#[inline]
pub fn signed_area(t: &[[f64; 3]; 3]) -> f64 {
    (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])
}

/// Calls `span(j, i0, i1)` for each row j of pixels whose centres lie in the closed triangle,
/// i0..=i1 clipped to the image.
#[inline]
pub fn scan_triangle(t: [[f64; 3]; 3], w: u32, h: u32, mut span: impl FnMut(u32, u32, u32)) {
    let (a, b, c) = (t[0], t[1], t[2]);
    let area = signed_area(&t);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    let vmin = a[1].min(b[1]).min(c[1]);
    let vmax = a[1].max(b[1]).max(c[1]);
    let j0 = (vmin - 0.5).ceil().max(0.0);
    let j1 = (vmax - 0.5).floor().min(h as f64 - 1.0);
    if j0 > j1 {
        return;
    }
    let s = area.signum();
    // Edge functions E(x, y) = A x + B y + C, ≥ 0 inside; per row each gives a bound on x.
    let edge = |p: [f64; 3], q: [f64; 3]| {
        let (ea, eb) = (-(q[1] - p[1]) * s, (q[0] - p[0]) * s);
        (ea, eb, -(ea * p[0] + eb * p[1]))
    };
    let edges = [edge(a, b), edge(b, c), edge(c, a)];
    let umin = a[0].min(b[0]).min(c[0]);
    let umax = a[0].max(b[0]).max(c[0]);
    for j in j0 as u32..=j1 as u32 {
        let y = j as f64 + 0.5;
        let (mut lo, mut hi) = (umin, umax);
        let mut empty = false;
        for &(ea, eb, ec) in &edges {
            let r = -(eb * y + ec);
            if ea > 0.0 {
                lo = lo.max(r / ea);
            } else if ea < 0.0 {
                hi = hi.min(r / ea);
            } else if r > 0.0 {
                empty = true;
            }
        }
        if empty || lo > hi {
            continue;
        }
        let i0 = (lo - 0.5).ceil().max(0.0);
        let i1 = (hi - 0.5).floor().min(w as f64 - 1.0);
        if i0 <= i1 {
            span(j, i0 as u32, i1 as u32);
        }
    }
}

/// Reusable buffers for silhouette rendering.
#[derive(Default)]
pub struct SilhouetteRenderer {
    proj: Vec<[f64; 3]>,
    screen: Vec<[f64; 3]>,
}

impl SilhouetteRenderer {
    /// Renders the silhouette of the closed, outward-oriented surface (`points`, `triangles`)
    /// into `mask`, which is resized to the camera's image and cleared.
    ///
    /// Only triangles facing the camera are drawn: along any ray that meets a closed surface
    /// from outside, crossings into and out of it balance, so some crossing faces the camera and
    /// the union of front-facing triangles is the whole silhouette (even where the skin folds
    /// into itself). The test suite checks this against a renderer that draws everything.
    pub fn render(
        &mut self,
        cam: &Camera,
        points: &[Point],
        triangles: &[[u32; 3]],
        mask: &mut Mask,
    ) {
        mask.width = cam.width;
        mask.height = cam.height;
        mask.data.clear();
        mask.data.resize((cam.width * cam.height) as usize, 0);
        project_all(cam, points, &mut self.proj);
        self.screen.clear();
        self.screen
            .extend(self.proj.iter().map(|h| [h[0] / h[2], h[1] / h[2], h[2]]));
        let (w, h) = (cam.width, cam.height);
        let data = &mut mask.data;
        let mut fill = |j: u32, i0: u32, i1: u32| {
            let row = (j * w) as usize;
            data[row + i0 as usize..=row + i1 as usize].fill(255);
        };
        for t in triangles {
            let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
            if self.proj[a][2] >= NEAR && self.proj[b][2] >= NEAR && self.proj[c][2] >= NEAR {
                let tri = [self.screen[a], self.screen[b], self.screen[c]];
                if signed_area(&tri) < 0.0 {
                    scan_triangle(tri, w, h, &mut fill);
                }
            } else {
                clip_near([self.proj[a], self.proj[b], self.proj[c]], |s| {
                    if signed_area(&s) < 0.0 {
                        scan_triangle(s, w, h, &mut fill);
                    }
                });
            }
        }
    }
}

/// A shaded z-buffer view: several meshes can be drawn into the same image.
pub struct ShadedView {
    pub image: Rgb,
    /// 1/depth per pixel (0 = empty): larger is nearer.
    inv_depth: Vec<f64>,
    proj: Vec<[f64; 3]>,
}

impl ShadedView {
    pub fn new(cam: &Camera, background: [u8; 3]) -> Self {
        ShadedView {
            image: Rgb::new(cam.width, cam.height, background),
            inv_depth: vec![0.0; (cam.width * cam.height) as usize],
            proj: Vec::new(),
        }
    }

    /// Draws triangles with flat Lambert shading lit from the camera; `color(t)` per triangle.
    pub fn draw(
        &mut self,
        cam: &Camera,
        points: &[Point],
        triangles: &[[u32; 3]],
        color: impl Fn(usize) -> [u8; 3],
    ) {
        project_all(cam, points, &mut self.proj);
        let centre = cam.centre().unwrap_or_else(|_| Vector3::zeros());
        let (w, h) = (cam.width, cam.height);
        for (ti, t) in triangles.iter().enumerate() {
            let (pa, pb, pc) = (
                points[t[0] as usize],
                points[t[1] as usize],
                points[t[2] as usize],
            );
            let n = (pb - pa).cross(&(pc - pa));
            let nn = n.norm();
            if nn == 0.0 {
                continue;
            }
            let to_cam = (centre - (pa + pb + pc) / 3.0).normalize();
            let lambert = (n / nn).dot(&to_cam).abs();
            let shade = 0.25 + 0.75 * lambert;
            let base = color(ti);
            let c = base.map(|v| (v as f64 * shade).round().min(255.0) as u8);
            let tri = [
                self.proj[t[0] as usize],
                self.proj[t[1] as usize],
                self.proj[t[2] as usize],
            ];
            let inv = &mut self.inv_depth;
            let img = &mut self.image.data;
            clip_near(tri, |s| {
                let (a, b, cc) = (s[0], s[1], s[2]);
                let area = signed_area(&s);
                if area == 0.0 {
                    return;
                }
                scan_triangle(s, w, h, |j, i0, i1| {
                    let y = j as f64 + 0.5;
                    for i in i0..=i1 {
                        let x = i as f64 + 0.5;
                        // Barycentric weights; 1/w is affine in screen space.
                        let l1 = ((x - a[0]) * (cc[1] - a[1]) - (y - a[1]) * (cc[0] - a[0])) / area;
                        let l2 = ((b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])) / area;
                        let l0 = 1.0 - l1 - l2;
                        let iz = l0 / a[2] + l1 / b[2] + l2 / cc[2];
                        let k = (j * w + i) as usize;
                        if iz > inv[k] {
                            inv[k] = iz;
                            img[k * 3..k * 3 + 3].copy_from_slice(&c);
                        }
                    }
                })
            });
        }
    }

    /// Projects a point for overlays (None behind the camera).
    pub fn to_pixel(cam: &Camera, p: &Point) -> Option<(f64, f64)> {
        cam.project(p).map(|(u, v, _)| (u, v))
    }
}

/// Splits quads into triangles along their 0–2 diagonal.
pub fn quads_to_triangles(faces: &[[u32; 4]]) -> Vec<[u32; 3]> {
    faces
        .iter()
        .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
        .collect()
}
