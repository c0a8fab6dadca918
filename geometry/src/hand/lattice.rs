//! The hand's Catmull–Clark control lattice, generated from the hand file.
//!
//! The palm is a 3 × 4 × 1 box of quads (x rows × y columns × z layers). Each finger is the
//! extrusion of one quad of the palm's distal face through 4 rings (mid proximal phalanx, PIP,
//! DIP, past the tip) and a cap; the thumb is the extrusion of the proximal quad of the
//! palm's radial side through rings at the MP, mid proximal phalanx, IP and past the tip.
//! 33 + 4 · 17 + 17 = 118 quads, 120 points. Every control point is bound to one link; a ring at
//! a joint belongs to the distal link of that joint, so the knuckle turns with it.

use super::skeleton::{Skeleton, SkeletonPose, N_LINKS};
use crate::mesh::{Point, QuadMesh};
use handclay_config::hand::HandSpec;
use nalgebra::Vector3;
use std::collections::HashMap;

#[derive(Clone, Debug)]
pub struct Lattice {
    /// Rest positions in the hand frame (wrist at the origin, flat hand).
    pub mesh: QuadMesh,
    /// Link of each control point (see `LINK_NAMES`).
    pub link: Vec<u8>,
    /// Each control point in its link's frame.
    pub local: Vec<Point>,
}

struct Builder {
    mesh: QuadMesh,
    link: Vec<u8>,
}

impl Builder {
    fn point(&mut self, p: Point, link: usize) -> u32 {
        self.mesh.positions.push(p);
        self.link.push(link as u8);
        (self.mesh.positions.len() - 1) as u32
    }

    /// Replaces face `face` by a tube through `rings` (4 points each, corner j of every ring
    /// matching corner j of the face) closed by a cap.
    fn extrude(&mut self, face: usize, rings: &[Ring]) {
        let base = self.mesh.faces[face];
        self.mesh.faces.remove(face);
        let mut prev = base;
        for (ring, link) in rings {
            let cur = ring.map(|p| self.point(p, *link));
            for j in 0..4 {
                let k = (j + 1) % 4;
                self.mesh.faces.push([prev[j], prev[k], cur[k], cur[j]]);
            }
            prev = cur;
        }
        self.mesh.faces.push(prev);
    }
}

/// A ring of 4 control points and the link they are bound to.
type Ring = ([Point; 4], usize);

/// A ring of 4 points around `centre`, offset along `u` and `v` by the corner signs given.
fn ring(
    centre: Point,
    u: Vector3<f64>,
    v: Vector3<f64>,
    size: [f64; 2],
    signs: &[(f64, f64); 4],
) -> [Point; 4] {
    signs.map(|(su, sv)| centre + u * (su * size[0] / 2.0) + v * (sv * size[1] / 2.0))
}

fn lerp2(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

impl Lattice {
    pub fn build(spec: &HandSpec, skeleton: &Skeleton) -> Self {
        let rest = skeleton.pose(&[0.0; 31]);
        let mut b = Builder {
            mesh: QuadMesh::default(),
            link: Vec::new(),
        };
        let (len, w, th) = (spec.palm.length, spec.palm.width, spec.palm.thickness);
        let xs = [0.0, len / 3.0, 2.0 * len / 3.0, len];
        let ys: Vec<f64> = (0..5).map(|i| w / 2.0 - i as f64 * w / 4.0).collect();
        let zs = [-th / 2.0, th / 2.0];
        let mut grid: HashMap<(usize, usize, usize), u32> = HashMap::new();
        for (k, &z) in zs.iter().enumerate() {
            for (j, &y) in ys.iter().enumerate() {
                for (i, &x) in xs.iter().enumerate() {
                    // Round the wrist end a little so the palm is not a brick.
                    let y = if i == 0 { y * 0.85 } else { y };
                    grid.insert((i, j, k), b.point(Point::new(x, y, z), 0));
                }
            }
        }
        let g = |i: usize, j: usize, k: usize| grid[&(i, j, k)];
        // Faces, counter-clockwise seen from outside. ys run from +y (thumb) to −y.
        let mut faces: Vec<[u32; 4]> = Vec::new();
        for j in 0..4 {
            for i in 0..3 {
                // Dorsal (z+): normal +z; x grows with i, y falls with j.
                faces.push([
                    g(i, j, 1),
                    g(i, j + 1, 1),
                    g(i + 1, j + 1, 1),
                    g(i + 1, j, 1),
                ]);
                // Palmar (z−).
                faces.push([
                    g(i, j, 0),
                    g(i + 1, j, 0),
                    g(i + 1, j + 1, 0),
                    g(i, j + 1, 0),
                ]);
            }
        }
        let mut distal = [0usize; 4];
        for (j, slot) in distal.iter_mut().enumerate() {
            *slot = faces.len();
            faces.push([g(3, j, 0), g(3, j, 1), g(3, j + 1, 1), g(3, j + 1, 0)]);
            faces.push([g(0, j, 0), g(0, j + 1, 0), g(0, j + 1, 1), g(0, j, 1)]);
        }
        let mut radial = 0;
        for i in 0..3 {
            if i == 0 {
                radial = faces.len();
            }
            faces.push([g(i, 0, 0), g(i, 0, 1), g(i + 1, 0, 1), g(i + 1, 0, 0)]);
            faces.push([g(i, 4, 0), g(i + 1, 4, 0), g(i + 1, 4, 1), g(i, 4, 1)]);
        }
        b.mesh.faces = faces;

        // Extrude from the highest face index down so earlier indices stay valid.
        let mut jobs: Vec<(usize, Vec<Ring>)> = Vec::new();
        for (f, &face) in distal.iter().enumerate() {
            let s = &spec.finger[f];
            let fr = &rest.frames[1 + f];
            let mp = fr[1].t;
            let axis = Vector3::x();
            let (u, v) = (Vector3::y(), Vector3::z());
            // Corner signs matching the distal face quad [(y_j, z−), (y_j, z+), (y_j+1, z+), (y_j+1, z−)].
            let signs = [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)];
            let total = s.proximal + s.middle + s.distal;
            let sec = |d: f64| lerp2(s.section.base, s.section.tip, (d / total).clamp(0.0, 1.0));
            let at = |d: f64| mp + axis * d;
            let l = 4 + 4 * f;
            let d_pip = s.proximal;
            let d_dip = s.proximal + s.middle;
            let rings = vec![
                (
                    ring(at(0.5 * s.proximal), u, v, sec(0.5 * s.proximal), &signs),
                    l + 1,
                ),
                (ring(at(d_pip), u, v, sec(d_pip), &signs), l + 2),
                (ring(at(d_dip), u, v, sec(d_dip), &signs), l + 3),
                // The cap stands past the tip: the limit surface lies inside its lattice.
                (
                    ring(
                        at(total + 0.25 * s.distal),
                        u,
                        v,
                        lerp2(sec(total), [0.0, 0.0], 0.45),
                        &signs,
                    ),
                    l + 3,
                ),
            ];
            jobs.push((face, rings));
        }
        {
            let t = &spec.thumb;
            let fr = &rest.frames[0];
            let (mp, ip, tip) = (fr[2].t, fr[4].t, fr[5].t);
            let axis = (tip - mp).normalize();
            // In-plane perpendicular with +x component matches the radial face's x ordering.
            let u = Vector3::new(axis.y, -axis.x, 0.0).normalize();
            let v = Vector3::z();
            // Radial face quad [(x_i, z−), (x_i, z+), (x_i+1, z+), (x_i+1, z−)].
            let signs = [(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)];
            let total = t.metacarpal + t.proximal + t.distal;
            let sec = |d: f64| lerp2(t.section.base, t.section.tip, (d / total).clamp(0.0, 1.0));
            let rings = vec![
                (ring(mp, u, v, sec(t.metacarpal), &signs), 2),
                (
                    ring(
                        mp + (ip - mp) * 0.5,
                        u,
                        v,
                        sec(t.metacarpal + 0.5 * t.proximal),
                        &signs,
                    ),
                    2,
                ),
                (ring(ip, u, v, sec(t.metacarpal + t.proximal), &signs), 3),
                (
                    ring(
                        tip + (tip - ip) * 0.25,
                        u,
                        v,
                        lerp2(sec(total), [0.0, 0.0], 0.45),
                        &signs,
                    ),
                    3,
                ),
            ];
            jobs.push((radial, rings));
        }
        jobs.sort_by_key(|j| std::cmp::Reverse(j.0));
        for (face, rings) in jobs {
            b.extrude(face, &rings);
        }
        let local = b
            .mesh
            .positions
            .iter()
            .zip(&b.link)
            .map(|(p, &l)| rest.links[l as usize].inverse().apply(p))
            .collect();
        Lattice {
            mesh: b.mesh,
            link: b.link,
            local,
        }
    }

    /// Control points for a posed skeleton (world coordinates).
    pub fn pose_into(&self, sk: &SkeletonPose, out: &mut Vec<Point>) {
        out.clear();
        out.extend(
            self.local
                .iter()
                .zip(&self.link)
                .map(|(p, &l)| sk.links[l as usize].apply(p)),
        );
    }

    /// Control points per link, for checks and fitting.
    pub fn points_of_link(&self, link: usize) -> impl Iterator<Item = usize> + '_ {
        debug_assert!(link < N_LINKS);
        self.link
            .iter()
            .enumerate()
            .filter(move |(_, &l)| l as usize == link)
            .map(|(i, _)| i)
    }
}
