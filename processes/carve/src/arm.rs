//! The seen forearm as a model: a tapered elliptic tube fitted to the silhouettes beyond the
//! wrist, drawn into each view to say which silhouette pixels may be arm.
//!
//! Why not the visual hull beyond the wrist plane (what the cut used first): with four cameras
//! the hull there also holds phantom volume where a finger's rays in one view cross the arm's
//! in the others, and its projection marks those fingers' pixels unknown — ~1 500 pixels of the
//! hand alone per view on `eval random --forearm-deg -30..30` (seed 11), most of them more
//! than 3 px from the arm. Given the arm's own pixels instead (`eval random --arm-known`) the
//! fit from scratch is as good as with no arm at all. A tube fitted to the hull's own section
//! is no better: that section is a polygon round the arm's, 6 % wider and 20 % thicker.
//!
//! So the tube's axis is guessed from the hull (the line through its sections' centres past
//! the plane) and then the tube is fitted to the silhouettes, three times, each time read
//! across the axis the last fit found: across the projected axis, each view's
//! silhouette has two edges; each edge's ray and the arm's axis span a plane tangent to the
//! arm. The section (an ellipse, its centre drifting and its size growing linearly along the
//! axis) is the one whose tangent planes those are, by Gauss–Newton. Where the hand is seen over
//! the arm an edge is the hand's: such samples are wider than the rest of their view's and are
//! dropped, and the fit is repeated without the samples it explains worst.

use crate::forearm::WristPlane;
use crate::octree::Octree;
use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use handclay_geometry::raster::SilhouetteRenderer;
use handclay_geometry::Point;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, SymmetricEigen, Vector2, Vector3};

/// The tube starts this far into the hand's side of the wrist plane (mm): the arm meets the
/// hand inside the palm, and a bent wrist swings the arm's rim across the plane.
pub const INTO_HAND_MM: f64 = 10.0;
/// The search for where the hand begins along the tube ([`ArmTube::hand_start`]): from this
/// far past the plane towards the hand, to this far before it, in these steps (mm); a view's
/// silhouette wider than the tube by this much on a side is the hand's.
const START_FROM_MM: f64 = 20.0;
const START_TO_MM: f64 = -70.0;
const START_STEP_MM: f64 = 5.0;
const WIDER_MM: f64 = 7.0;
/// And runs this far past it (mm): further than any view sees of a forearm at the workspace.
const LENGTH_MM: f64 = 400.0;
/// Where along the axis the silhouettes are read (mm past the plane): near the wrist the
/// hand is often seen over the arm; far along it the arm may have left the views.
const SAMPLES_MM: std::ops::RangeInclusive<i32> = 25..=185;
const SAMPLE_STEP_MM: usize = 10;
/// A sample wider than this times its view's narrow ones holds the hand too.
const WIDER_THAN_ARM: f64 = 1.3;
/// The drawn section is the fitted one times this, plus [`GROW_PX`] in the image: an arm is
/// no perfect ellipse, and a pixel of arm left "surely hand" is one the fit must explain.
const SLACK: f64 = 1.04;
/// And more the further from the hand (per mm along the axis): a sliver of the far arm left
/// "surely hand" pulls the hand along its whole length, while unknown pixels where no hand
/// can be cost nothing.
const FAR_SLACK_PER_MM: f64 = 0.0015;
/// Pixels the drawn tube is grown by in every view (segmentation noise along the arm's
/// outline: without it 1 px of noise leaves slivers of arm that the hand is pulled towards —
/// `eval random --forearm-deg -30..30 --noise-px 1 --arm-known`, seed 11, 30.3 mm median with
/// the arm's exact pixels, 0.43 mm grown by 2).
pub const GROW_PX: u32 = 2;

/// The priors' values and spreads: the section's quadratic form (mm², a 25 mm round section
/// give or take ~10 mm), the axis's drift off the hull's (per mm), the taper (per mm).
const PRIOR_Q: f64 = 625.0;
const PRIOR_Q_SIGMA: f64 = 300.0;
const PRIOR_DRIFT: f64 = 0.1;
const PRIOR_TAPER: f64 = 0.002;

/// The arm's tube. Along the axis at `s` mm from `origin` the section's centre is
/// `c0 + s·c1` in (u, v) and its ellipse is `(1 + k·s)² · q`: {x : xᵀ q⁻¹ x ≤ 1}.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmTube {
    pub origin: Vector3<f64>,
    /// Along the arm, away from the hand.
    pub axis: Vector3<f64>,
    pub u: Vector3<f64>,
    pub v: Vector3<f64>,
    pub q: Matrix2<f64>,
    pub c0: Vector2<f64>,
    pub c1: Vector2<f64>,
    pub k: f64,
    /// Where the drawn tube starts (mm along the axis; negative: on the hand's side).
    pub start: f64,
}

/// One tangent plane of the arm read from a view: its unit normal in (u, v), its distance
/// from the axis guess at `s`.
#[derive(Clone, Copy, Debug)]
struct Tangent {
    s: f64,
    n: Vector2<f64>,
    h: f64,
}

impl ArmTube {
    /// The tube of the arm beyond `plane`, from the whole views' hull `octree` and the
    /// silhouettes `masks` (one per camera); None when too little is seen of it to fit one
    /// (the caller then falls back to the hull's projection).
    pub fn fit(
        octree: &Octree,
        plane: &WristPlane,
        cameras: &[Camera],
        masks: &[Mask],
    ) -> Option<ArmTube> {
        let (centre, axis) = hull_axis(octree, plane)?;
        let mut tube = ArmTube::along(plane, centre, axis)?;
        // The views are read across the axis guess: read again across the fitted axis (a
        // guess off by 20–30° scans the arm obliquely and off its middle).
        for pass in 0..3 {
            let tangents = read_tangents(cameras, masks, &tube);
            tube.solve_trimmed(tangents)?;
            if pass < 2 {
                tube = tube.recentred(plane)?;
            }
        }
        if !tube.plausible() {
            return None;
        }
        tube.start = tube.hand_start(cameras, masks);
        Some(tube)
    }

    /// Where the drawn tube starts: walking from [`START_FROM_MM`] towards the hand in steps
    /// of [`START_STEP_MM`], the first place where some view's silhouette is wider than the
    /// tube by more than [`WIDER_MM`] on a side is the hand (the palm, or fingers over the
    /// arm); the tube is drawn from [`INTO_HAND_MM`] before the last place still arm, if that
    /// is further towards the hand than the plane's own start. The hull's plane is a guess:
    /// for a curled hand it lies up to 60 mm along the arm, and the arm between it and the
    /// wrist was left for the hand to explain. Never started later than the plane's: a tube
    /// narrower than the arm near the wrist reads as "hand" there too (tried: dev seeds 21 /
    /// 31, 1.17 → 1.37 and 3.26 → 4.06 mm median). With no hand found by [`START_TO_MM`] the
    /// plane's start stands.
    fn hand_start(&self, cameras: &[Camera], masks: &[Mask]) -> f64 {
        let views: Vec<Option<ViewGeometry>> = cameras.iter().map(ViewGeometry::of).collect();
        let mut last_arm = None;
        let mut s = START_FROM_MM;
        while s >= START_TO_MM {
            let p = self.origin + self.axis * s;
            let mut seen = false;
            let mut hand = false;
            for ((view, cam), mask) in views.iter().zip(cameras).zip(masks) {
                let Some(view) = view else { continue };
                let Some((pair, _)) = view.tangents(cam, mask, &p, &self.axis, &self.u, &self.v, s)
                else {
                    continue;
                };
                seen = true;
                // residual = the tube's support − the silhouette's: negative where wider.
                if pair.iter().any(|t| self.residual(t) < -WIDER_MM) {
                    hand = true;
                }
            }
            if hand {
                break;
            }
            if seen {
                last_arm = Some(s);
            }
            s -= START_STEP_MM;
        }
        match last_arm {
            Some(a) if s >= START_TO_MM => (a - INTO_HAND_MM).min(self.start),
            _ => self.start,
        }
    }

    /// A round tube of the priors' size along `axis` through `centre`, its origin where the
    /// axis meets `plane`.
    fn along(plane: &WristPlane, centre: Vector3<f64>, axis: Vector3<f64>) -> Option<Self> {
        let along = axis.dot(&plane.normal);
        if along < 0.3 {
            return None;
        }
        let t = (plane.point - centre).dot(&plane.normal) / along;
        let u = perpendicular(&axis);
        Some(ArmTube {
            origin: centre + axis * t,
            axis,
            u,
            v: axis.cross(&u),
            q: Matrix2::identity() * PRIOR_Q,
            c0: Vector2::zeros(),
            c1: Vector2::zeros(),
            k: 0.0,
            start: -INTO_HAND_MM,
        })
    }

    /// The same tube with its fitted centre line as the axis.
    fn recentred(&self, plane: &WristPlane) -> Option<Self> {
        let centre = self.origin + self.u * self.c0.x + self.v * self.c0.y;
        let axis = (self.axis + self.u * self.c1.x + self.v * self.c1.y).normalize();
        ArmTube::along(plane, centre, axis)
    }

    /// Fitted, then refitted without the tangents it explains worst (a hand's edge that
    /// passed the width test).
    fn solve_trimmed(&mut self, mut kept: Vec<Tangent>) -> Option<()> {
        for round in 0..2 {
            if kept.len() < 10 {
                return None;
            }
            self.solve(&kept)?;
            if round == 0 {
                let mut r: Vec<f64> = kept.iter().map(|t| self.residual(t).abs()).collect();
                r.sort_by(f64::total_cmp);
                let cut = (r[r.len() * 3 / 4] * 2.5).max(1.5);
                kept.retain(|t| self.residual(t).abs() <= cut);
            }
        }
        Some(())
    }

    fn residual(&self, t: &Tangent) -> f64 {
        let g = (t.n.transpose() * self.q * t.n)[0].max(1.0).sqrt();
        (1.0 + self.k * t.s) * g + t.n.dot(&(self.c0 + self.c1 * t.s)) - t.h
    }

    /// Gauss–Newton (damped) on the tangents' residuals; None when it breaks down.
    fn solve(&mut self, ts: &[Tangent]) -> Option<()> {
        type V8 = SVector<f64, 8>;
        for _ in 0..20 {
            let mut jtj = SMatrix::<f64, 8, 8>::zeros();
            let mut jtr = V8::zeros();
            for t in ts {
                let (a, b) = (t.n.x, t.n.y);
                let g = (t.n.transpose() * self.q * t.n)[0].max(1.0).sqrt();
                let f = 1.0 + self.k * t.s;
                let r = self.residual(t);
                let j = V8::from_column_slice(&[
                    f * a * a / (2.0 * g),
                    f * a * b / g,
                    f * b * b / (2.0 * g),
                    a,
                    b,
                    a * t.s,
                    b * t.s,
                    g * t.s,
                ]);
                jtj += j * j.transpose();
                jtr += j * r;
            }
            // Weak priors for what a short or one-sided view of the arm leaves open: a round
            // section of 25 mm, no taper, the hull's axis.
            let mut prior = |i: usize, value: f64, sigma: f64| {
                jtj[(i, i)] += 1.0 / (sigma * sigma);
                jtr[i] += value / (sigma * sigma);
            };
            prior(0, self.q[(0, 0)] - PRIOR_Q, PRIOR_Q_SIGMA);
            prior(1, self.q[(0, 1)], PRIOR_Q_SIGMA);
            prior(2, self.q[(1, 1)] - PRIOR_Q, PRIOR_Q_SIGMA);
            prior(5, self.c1.x, PRIOR_DRIFT);
            prior(6, self.c1.y, PRIOR_DRIFT);
            prior(7, self.k, PRIOR_TAPER);
            for i in 0..8 {
                jtj[(i, i)] = jtj[(i, i)] * 1.01 + 1e-9;
            }
            let d = jtj.try_inverse()? * jtr;
            if !d.iter().all(|x| x.is_finite()) {
                return None;
            }
            self.q[(0, 0)] -= d[0];
            self.q[(0, 1)] -= d[1];
            self.q[(1, 0)] = self.q[(0, 1)];
            self.q[(1, 1)] -= d[2];
            self.c0 -= Vector2::new(d[3], d[4]);
            self.c1 -= Vector2::new(d[5], d[6]);
            self.k -= d[7];
            if d.norm() < 1e-3 {
                break;
            }
        }
        Some(())
    }

    /// A forearm's section at the wrist: half-axes of 10–80 mm, growing or shrinking by at
    /// most half over 100 mm, its centre within 40 mm of the hull's axis there.
    fn plausible(&self) -> bool {
        let e = SymmetricEigen::new(self.q);
        e.eigenvalues.iter().all(|&l| (100.0..6400.0).contains(&l))
            && self.k.abs() < 0.005
            && self.c0.norm() < 40.0
            && self.c1.norm() < 0.4
    }

    /// The section at `s`: centre in (u, v), and its half-axes with their directions.
    fn section(&self, s: f64) -> (Vector2<f64>, [(f64, Vector2<f64>); 2]) {
        let e = SymmetricEigen::new(self.q);
        let f = (1.0 + self.k * s).max(0.2) * (SLACK + s.max(0.0) * FAR_SLACK_PER_MM);
        let axis = |i: usize| {
            (
                e.eigenvalues[i].max(0.0).sqrt() * f,
                Vector2::new(e.eigenvectors[(0, i)], e.eigenvectors[(1, i)]),
            )
        };
        (self.c0 + self.c1 * s, [axis(0), axis(1)])
    }

    /// The tube's surface: rings from `start` to `LENGTH_MM` past the plane.
    pub fn mesh(&self) -> (Vec<Point>, Vec<[u32; 3]>) {
        const AROUND: usize = 32;
        let rings: Vec<f64> = std::iter::once(self.start)
            .chain((0..=8).map(|i| i as f64 * LENGTH_MM / 8.0))
            .collect();
        let mut pts = Vec::with_capacity(rings.len() * AROUND + 2);
        for &s in &rings {
            let (c, [(a, ea), (b, eb)]) = self.section(s);
            for j in 0..AROUND {
                let th = j as f64 / AROUND as f64 * std::f64::consts::TAU;
                let p2 = c + ea * (a * th.cos()) + eb * (b * th.sin());
                pts.push(self.origin + self.axis * s + self.u * p2.x + self.v * p2.y);
            }
        }
        let centre = |s: f64| {
            let c = self.c0 + self.c1 * s;
            self.origin + self.axis * s + self.u * c.x + self.v * c.y
        };
        let caps = pts.len() as u32;
        pts.push(centre(rings[0]));
        pts.push(centre(LENGTH_MM));
        let at = |k: usize, j: usize| (k * AROUND + j % AROUND) as u32;
        let last = rings.len() - 1;
        let mut tris = Vec::with_capacity(2 * AROUND * (rings.len() + 1));
        for k in 0..last {
            for j in 0..AROUND {
                let (a, b, c, d) = (at(k, j), at(k, j + 1), at(k + 1, j + 1), at(k + 1, j));
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
        }
        for j in 0..AROUND {
            tris.push([caps, at(0, j + 1), at(0, j)]);
            tris.push([caps + 1, at(last, j), at(last, j + 1)]);
        }
        (pts, tris)
    }

    /// The pixels of each camera's view that may be arm: the tube drawn, grown by
    /// [`GROW_PX`]. The renderer fills either winding, so the mesh's orientation is moot.
    pub fn pixels(&self, cameras: &[Camera]) -> Vec<Mask> {
        let (pts, tris) = self.mesh();
        let mut r = SilhouetteRenderer::default();
        cameras
            .iter()
            .map(|c| {
                let mut m = Mask::new(c.width, c.height);
                r.render(c, &pts, &tris, &mut m);
                m.dilated(GROW_PX)
            })
            .collect()
    }
}

/// The line through the centroids of the hull's slabs 10–150 mm past `plane` (10 mm thick,
/// parallel to it): a cylinder's sections, cut by parallel planes, have their centres on its
/// axis however it is bent. Pointing away from the hand. With fewer than three slabs (the
/// arm soon leaves the views or the carving cube), or a line far off the plane's normal
/// (phantom volume, not the arm), the plane's normal through their centroid: the silhouettes
/// correct it. None with next to no hull past the plane.
fn hull_axis(octree: &Octree, plane: &WristPlane) -> Option<(Vector3<f64>, Vector3<f64>)> {
    const SLABS: usize = 14;
    let o = Point::from(octree.origin);
    let mut mass = [0.0f64; SLABS];
    let mut sum = [Vector3::zeros(); SLABS];
    for l in &octree.leaves {
        let side = octree.side / (1u64 << l.level) as f64;
        let c = o
            + Vector3::new(l.x as f64, l.y as f64, l.z as f64) * side
            + Vector3::repeat(side / 2.0);
        let b = plane.beyond(&c);
        if (10.0..150.0).contains(&b) {
            let k = (((b - 10.0) / 10.0) as usize).min(SLABS - 1);
            let w = side.powi(3);
            mass[k] += w;
            sum[k] += c * w;
        }
    }
    if mass.iter().sum::<f64>() < crate::forearm::ARM_MIN_MM3 {
        return None;
    }
    // Slabs at least a third of a forearm's section (~14 000 mm³ a centimetre).
    let slabs: Vec<(f64, Vector3<f64>)> = (0..SLABS)
        .filter(|&k| mass[k] >= 5000.0)
        .map(|k| (mass[k], sum[k] / mass[k]))
        .collect();
    let m: f64 = slabs.iter().map(|s| s.0).sum();
    if m <= 0.0 {
        return None;
    }
    let centre = slabs.iter().fold(Vector3::zeros(), |a, s| a + s.1 * s.0) / m;
    if slabs.len() < 3 {
        return Some((centre, plane.normal));
    }
    let cov = slabs.iter().fold(Matrix3::zeros(), |a, s| {
        let d = s.1 - centre;
        a + d * d.transpose() * s.0
    });
    let e = SymmetricEigen::new(cov);
    let i = (0..3).max_by(|&i, &j| e.eigenvalues[i].total_cmp(&e.eigenvalues[j]))?;
    let axis: Vector3<f64> = e.eigenvectors.column(i).into_owned();
    let axis = axis * axis.dot(&plane.normal).signum();
    Some((
        centre,
        if axis.dot(&plane.normal) > 0.5 {
            axis
        } else {
            plane.normal
        },
    ))
}

fn perpendicular(a: &Vector3<f64>) -> Vector3<f64> {
    let t = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    (t - a * t.dot(a)).normalize()
}

/// Every view's tangent planes of the arm at the sample points along the axis guess, the
/// samples wider than their view's narrow ones (the hand seen over the arm) left out.
fn read_tangents(cameras: &[Camera], masks: &[Mask], tube: &ArmTube) -> Vec<Tangent> {
    let (origin, axis, u, v) = (&tube.origin, &tube.axis, &tube.u, &tube.v);
    let mut out = Vec::new();
    for (cam, mask) in cameras.iter().zip(masks) {
        let Some(view) = ViewGeometry::of(cam) else {
            continue;
        };
        let samples: Vec<(f64, [Tangent; 2], f64)> = SAMPLES_MM
            .step_by(SAMPLE_STEP_MM)
            .filter_map(|s| {
                let s = s as f64;
                let p = origin + axis * s;
                let (pair, width) = view.tangents(cam, mask, &p, axis, u, v, s)?;
                Some((s, pair, width))
            })
            .collect();
        if samples.len() < 2 {
            continue;
        }
        let mut widths: Vec<f64> = samples.iter().map(|s| s.2).collect();
        widths.sort_by(f64::total_cmp);
        let narrow = widths[widths.len() / 4];
        for (_, pair, w) in samples {
            if w <= narrow * WIDER_THAN_ARM {
                out.extend(pair);
            }
        }
    }
    out
}

/// A camera's back-projection.
struct ViewGeometry {
    m_inv: Matrix3<f64>,
    centre: Vector3<f64>,
}

impl ViewGeometry {
    fn of(cam: &Camera) -> Option<Self> {
        Some(ViewGeometry {
            m_inv: cam.p.fixed_view::<3, 3>(0, 0).into_owned().try_inverse()?,
            centre: cam.centre().ok()?,
        })
    }

    /// The two tangent planes at `p` (on the axis guess, `s` mm along it) and the width
    /// between the silhouette's edges (px), scanning across the projected axis; None where
    /// the arm is seen end-on, `p` falls outside the silhouette, or a scan leaves the image.
    #[allow(clippy::too_many_arguments)]
    fn tangents(
        &self,
        cam: &Camera,
        mask: &Mask,
        p: &Vector3<f64>,
        axis: &Vector3<f64>,
        u: &Vector3<f64>,
        v: &Vector3<f64>,
        s: f64,
    ) -> Option<([Tangent; 2], f64)> {
        let (x0, y0, _) = cam.project(p)?;
        let (x1, y1, _) = cam.project(&(p + axis * 10.0))?;
        let along = Vector2::new(x1 - x0, y1 - y0);
        if along.norm() < 2.0 {
            return None;
        }
        let across = Vector2::new(-along.y, along.x).normalize();
        let (w, h) = (mask.width as i64, mask.height as i64);
        let inside = |q: Vector2<f64>| -> Option<bool> {
            let (i, j) = (q.x.floor() as i64, q.y.floor() as i64);
            (i >= 0 && j >= 0 && i < w && j < h).then(|| mask.data[(j * w + i) as usize] != 0)
        };
        let c = Vector2::new(x0, y0);
        if inside(c) != Some(true) {
            return None;
        }
        let edge = |dir: f64| -> Option<Vector2<f64>> {
            let step = across * (dir * 0.5);
            let mut q = c;
            for _ in 0..2000 {
                let next = q + step;
                if !inside(next)? {
                    return Some(q + step * 0.5);
                }
                q = next;
            }
            None
        };
        let (e0, e1) = (edge(1.0)?, edge(-1.0)?);
        let plane = |e: Vector2<f64>| -> Option<Tangent> {
            let ray = self.m_inv * Vector3::new(e.x, e.y, 1.0);
            let n3 = ray.cross(axis);
            let n3 = n3 / n3.norm().max(1e-12);
            let d = (self.centre - p).dot(&n3);
            let (n3, d) = if d < 0.0 { (-n3, -d) } else { (n3, d) };
            let n = Vector2::new(n3.dot(u), n3.dot(v));
            (n.norm() > 0.9).then(|| Tangent {
                s,
                n: n.normalize(),
                h: d,
            })
        };
        Some(([plane(e0)?, plane(e1)?], (e0 - e1).norm()))
    }
}
