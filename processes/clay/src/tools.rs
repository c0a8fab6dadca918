//! Tools from the hand (thesis §6.3.3, §6.4.3, §6.4.4): fingertip spheres, cylinders along the
//! finger links (capsules, so consecutive links join without gaps) and the palm as a thin
//! elliptical spatula (a rounded elliptical disc) driven by the wrist frame.

use crate::config::ToolsConfig;
use crate::ClayError;
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::mesh::{Point, QuadMesh};
use nalgebra::{Rotation3, Vector3};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToolKind {
    /// Fingertip spheres and finger-link cylinders.
    Fingers,
    /// The palm spatula.
    Palm,
}

/// [`Primitive::distance_fn`].
#[derive(Clone, Copy, Debug)]
pub struct DistanceFn {
    p: Primitive,
    v: Point,
}

impl DistanceFn {
    #[inline]
    pub fn at(&self, x: &Point) -> f64 {
        match self.p {
            Primitive::Spatula {
                c, u, ea, eb, h, ..
            } => {
                // `core_point`'s spatula arm with v = n × u given.
                let v = self.v;
                let d = x - c;
                let (s, t) = (d.dot(&u), d.dot(&v));
                let q = (s / ea).powi(2) + (t / eb).powi(2);
                let k = if q > 1.0 { 1.0 / q.sqrt() } else { 1.0 };
                (x - (c + u * (s * k) + v * (t * k))).norm() - h
            }
            p => p.distance(x),
        }
    }

    /// Whether the distance is a true one (changes no faster than the point moves): the sphere's
    /// and the capsule's. The spatula's radial projection is only an upper bound.
    pub fn is_lipschitz(&self) -> bool {
        !matches!(self.p, Primitive::Spatula { .. })
    }

    /// The y-range of the plane at height z that holds every point within `grow` of the
    /// primitive (a superset), None if the plane misses it: the rows worth a `row_span`.
    pub fn plane_span(&self, z: f64, grow: f64) -> Option<(f64, f64)> {
        const HAIR: f64 = 1e-6;
        let ball = |c: &Point, r: f64| {
            let rem = r * r - (z - c.z).powi(2);
            (rem >= 0.0).then(|| (c.y - rem.sqrt() - HAIR, c.y + rem.sqrt() + HAIR))
        };
        match self.p {
            Primitive::Sphere { c, r } => ball(&c, r + grow),
            Primitive::Capsule { a, b, r } => {
                // The segment's part within `big` of the plane in height, widened by `big`.
                let big = r + grow;
                let dz = b.z - a.z;
                let (t0, t1) = if dz.abs() < 1e-12 {
                    if (z - a.z).abs() > big {
                        return None;
                    }
                    (0.0, 1.0)
                } else {
                    let (p, q) = ((z - big - a.z) / dz, (z + big - a.z) / dz);
                    let (t0, t1) = (p.min(q).max(0.0), p.max(q).min(1.0));
                    if t0 > t1 {
                        return None;
                    }
                    (t0, t1)
                };
                let (y0, y1) = (a.y + (b.y - a.y) * t0, a.y + (b.y - a.y) * t1);
                Some((y0.min(y1) - big - HAIR, y0.max(y1) + big + HAIR))
            }
            Primitive::Spatula { c, ea, eb, h, .. } => ball(&c, ea.max(eb) + h + grow),
        }
    }

    /// The x-range of the line through (·, y, z) that holds every point within `grow` of the
    /// primitive (a superset: a bounding shape's), None if the line misses it. A loop over a
    /// row of grid points evaluates only there: everywhere else `at` is at least `grow`, since
    /// `at` is never below the true distance.
    pub fn row_span(&self, y: f64, z: f64, grow: f64) -> Option<(f64, f64)> {
        // Closed-form spans only: widened by a hair so a point on the edge is never lost.
        const HAIR: f64 = 1e-6;
        let ball = |c: &Point, r: f64| {
            let rem = r * r - (y - c.y).powi(2) - (z - c.z).powi(2);
            (rem >= 0.0).then(|| (c.x - rem.sqrt(), c.x + rem.sqrt()))
        };
        // Where o + x·e₁ (o = (0, y, z)) has a·(p − c) within lo..=hi.
        let slab = |a: &Point, c: &Point, lo: f64, hi: f64| {
            let w = a.y * (y - c.y) + a.z * (z - c.z) - a.x * c.x;
            if a.x.abs() < 1e-12 {
                (lo <= w && w <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY))
            } else {
                let (p, q) = ((lo - w) / a.x, (hi - w) / a.x);
                Some((p.min(q), p.max(q)))
            }
        };
        let meet = |s: Option<(f64, f64)>, t: Option<(f64, f64)>| {
            let ((a, b), (c, d)) = (s?, t?);
            let (l, u) = (a.max(c), b.min(d));
            (l <= u).then_some((l - HAIR, u + HAIR))
        };
        match self.p {
            Primitive::Sphere { c, r } => meet(ball(&c, r + grow), Some((f64::MIN, f64::MAX))),
            Primitive::Capsule { a, b, r } => {
                let big = r + grow;
                let ab = b - a;
                let l = ab.norm();
                if l < 1e-9 {
                    return meet(ball(&a, big), Some((f64::MIN, f64::MAX)));
                }
                let e = ab / l;
                // Within `big` of the segment's line: |x·A + B|² ≤ big², A and B the parts of
                // e₁ and o − a across the line.
                let w0 = Point::new(-a.x, y - a.y, z - a.z);
                let aa = Point::x() - e * e.x;
                let bb = w0 - e * w0.dot(&e);
                let (qa, qb, qc) = (aa.dot(&aa), 2.0 * aa.dot(&bb), bb.dot(&bb) - big * big);
                let tube = if qa < 1e-12 {
                    (qc <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY))
                } else {
                    let disc = qb * qb - 4.0 * qa * qc;
                    (disc >= 0.0).then(|| {
                        let r = disc.sqrt();
                        ((-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa))
                    })
                };
                meet(tube, slab(&e, &a, -big, l + big))
            }
            Primitive::Spatula {
                c, n, ea, eb, h, ..
            } => meet(
                slab(&n, &c, -(h + grow), h + grow),
                ball(&c, ea.max(eb) + h + grow),
            ),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    Sphere {
        c: Point,
        r: f64,
    },
    /// All points within r of the segment a–b.
    Capsule {
        a: Point,
        b: Point,
        r: f64,
    },
    /// All points within h of the filled ellipse centred at c with semi-axes ea along u and eb
    /// along n × u, in the plane with unit normal n.
    Spatula {
        c: Point,
        u: Point,
        n: Point,
        ea: f64,
        eb: f64,
        h: f64,
    },
}

impl Primitive {
    /// `distance` with what depends on the primitive alone worked out once (the spatula's
    /// second axis), for loops over many points: the same value, bit for bit.
    #[inline]
    pub fn distance_fn(&self) -> DistanceFn {
        let v = match *self {
            Primitive::Spatula { u, n, .. } => n.cross(&u),
            _ => Point::zeros(),
        };
        DistanceFn { p: *self, v }
    }

    /// Nearest point of the primitive's core (centre, segment or filled ellipse) to x. For the
    /// ellipse's rim this is the radial projection, not the exact foot point: the spatula's
    /// distance is then an upper bound, exact over the disc's faces where it pushes.
    #[inline]
    fn core_point(&self, x: &Point) -> Point {
        match *self {
            Primitive::Sphere { c, .. } => c,
            Primitive::Capsule { a, b, .. } => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((x - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                a + ab * t
            }
            Primitive::Spatula {
                c, u, n, ea, eb, ..
            } => {
                let v = n.cross(&u);
                let d = x - c;
                let (s, t) = (d.dot(&u), d.dot(&v));
                let q = (s / ea).powi(2) + (t / eb).powi(2);
                let k = if q > 1.0 { 1.0 / q.sqrt() } else { 1.0 };
                c + u * (s * k) + v * (t * k)
            }
        }
    }

    pub fn thickness(&self) -> f64 {
        match *self {
            Primitive::Sphere { r, .. } | Primitive::Capsule { r, .. } => r,
            Primitive::Spatula { h, .. } => h,
        }
    }

    /// Signed distance (negative inside).
    #[inline]
    pub fn distance(&self, x: &Point) -> f64 {
        (x - self.core_point(x)).norm() - self.thickness()
    }

    /// The point on the tool's surface nearest to x (for x inside the tool).
    #[inline]
    pub fn surface_point(&self, x: &Point) -> Point {
        let q = self.core_point(x);
        let d = x - q;
        let l = d.norm();
        let dir = if l > 1e-12 {
            d / l
        } else {
            match *self {
                // On the core: leave towards the spatula's working face, else upwards.
                Primitive::Spatula { n, .. } => n,
                _ => Vector3::z(),
            }
        };
        q + dir * self.thickness()
    }

    /// Points whose motion bounds the primitive's motion.
    pub fn key_points(&self) -> Vec<Point> {
        match *self {
            Primitive::Sphere { c, .. } => vec![c],
            Primitive::Capsule { a, b, .. } => vec![a, b],
            Primitive::Spatula {
                c, u, n, ea, eb, ..
            } => {
                let v = n.cross(&u);
                vec![c, c + u * ea, c - u * ea, c + v * eb, c - v * eb]
            }
        }
    }

    pub fn bounds(&self) -> (Point, Point) {
        let r = Point::repeat(self.thickness());
        match *self {
            Primitive::Spatula { ea, eb, .. } => {
                let e = Point::repeat(ea.max(eb));
                let c = self.key_points()[0];
                (c - e - r, c + e + r)
            }
            _ => {
                let k = self.key_points();
                let lo = k.iter().fold(k[0], |m, p| m.inf(p));
                let hi = k.iter().fold(k[0], |m, p| m.sup(p));
                (lo - r, hi + r)
            }
        }
    }

    /// The smallest axis-aligned box holding the primitive: `bounds`, but for the spatula the
    /// tilted disc's own box rather than a cube round it (a flat palm's box is 2h tall, not
    /// its length: the volumetric clay scans ~1/10 of the points). `bounds` stays as it was
    /// for the surface clay, whose contact sizes a bisection by it.
    pub fn tight_bounds(&self) -> (Point, Point) {
        match *self {
            Primitive::Spatula { c, u, n, ea, eb, h } => {
                let v = n.cross(&u);
                let e = Point::from_fn(|i, _| (ea * u[i]).hypot(eb * v[i]) + h);
                (c - e, c + e)
            }
            _ => self.bounds(),
        }
    }

    /// Linear blend between two poses of the same primitive (t in [0, 1]).
    pub fn lerp(&self, other: &Primitive, t: f64) -> Primitive {
        let l = |a: Point, b: Point| a + (b - a) * t;
        let s = |a: f64, b: f64| a + (b - a) * t;
        match (*self, *other) {
            (Primitive::Sphere { c, r }, Primitive::Sphere { c: c2, r: r2 }) => Primitive::Sphere {
                c: l(c, c2),
                r: s(r, r2),
            },
            (
                Primitive::Capsule { a, b, r },
                Primitive::Capsule {
                    a: a2,
                    b: b2,
                    r: r2,
                },
            ) => Primitive::Capsule {
                a: l(a, a2),
                b: l(b, b2),
                r: s(r, r2),
            },
            (
                Primitive::Spatula { c, u, n, ea, eb, h },
                Primitive::Spatula {
                    c: c2,
                    u: u2,
                    n: n2,
                    ea: ea2,
                    eb: eb2,
                    h: h2,
                },
            ) => {
                let u3 = l(u, u2).normalize();
                let n3 = l(n, n2);
                let n3 = (n3 - u3 * n3.dot(&u3)).normalize();
                Primitive::Spatula {
                    c: l(c, c2),
                    u: u3,
                    n: n3,
                    ea: s(ea, ea2),
                    eb: s(eb, eb2),
                    h: s(h, h2),
                }
            }
            _ => *other,
        }
    }

    /// The primitive turned by `angle` (radians) about the vertical line through (x, y).
    pub fn rotated_about_vertical(&self, axis: [f64; 2], angle: f64) -> Primitive {
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
        let o = Point::new(axis[0], axis[1], 0.0);
        let p = |x: Point| rot * (x - o) + o;
        match *self {
            Primitive::Sphere { c, r } => Primitive::Sphere { c: p(c), r },
            Primitive::Capsule { a, b, r } => Primitive::Capsule {
                a: p(a),
                b: p(b),
                r,
            },
            Primitive::Spatula { c, u, n, ea, eb, h } => Primitive::Spatula {
                c: p(c),
                u: rot * u,
                n: rot * n,
                ea,
                eb,
                h,
            },
        }
    }

    pub fn is_finite(&self) -> bool {
        self.key_points()
            .iter()
            .all(|p| p.iter().all(|v| v.is_finite()))
            && self.thickness().is_finite()
            && self.thickness() > 0.0
    }

    /// A closed quad mesh of the tool for drawing (a cube-sphere of `res` × `res` per face,
    /// stretched into a capsule or flattened into an elliptical disc).
    pub fn mesh(&self, res: usize) -> QuadMesh {
        let mut m = QuadMesh::cube(1.0, res.max(1));
        for s in &mut m.positions {
            let d = s.normalize();
            *s = match *self {
                Primitive::Sphere { c, r } => c + d * r,
                Primitive::Capsule { a, b, r } => {
                    let w = b - a;
                    let len = w.norm();
                    let w = if len > 0.0 { w / len } else { Vector3::z() };
                    let e1 = w.cross(&Vector3::x());
                    let e1 = if e1.norm() < 1e-6 {
                        w.cross(&Vector3::y())
                    } else {
                        e1
                    }
                    .normalize();
                    let e2 = w.cross(&e1);
                    let shift = if d.z >= 0.0 { len } else { 0.0 };
                    a + (e1 * d.x + e2 * d.y + w * d.z) * r + w * shift
                }
                Primitive::Spatula { c, u, n, ea, eb, h } => {
                    let v = n.cross(&u);
                    c + u * (d.x * (ea + h)) + v * (d.y * (eb + h)) + n * (d.z * h)
                }
            };
        }
        m
    }
}

/// Fails on any non-finite joint value, naming it.
pub fn check_pose(pose: &HandPose, at: &str) -> Result<(), ClayError> {
    for (i, &v) in pose.dof.iter().enumerate() {
        if !v.is_finite() {
            return Err(ClayError::BadPose {
                at: at.to_string(),
                joint: DOF_NAMES[i],
                value: v,
            });
        }
    }
    Ok(())
}

/// The tools of one kind for a hand pose.
pub fn hand_tools(
    model: &HandModel,
    pose: &HandPose,
    kind: ToolKind,
    cfg: &ToolsConfig,
) -> Result<Vec<Primitive>, ClayError> {
    check_pose(pose, "")?;
    let sk = model.skeleton.pose(&pose.dof);
    let kp = &sk.keypoints;
    let spec = &model.spec;
    let mut out = Vec::new();
    match kind {
        ToolKind::Fingers => {
            let radius = |base: [f64; 2], tip: [f64; 2], t: f64| {
                let rb = 0.25 * (base[0] + base[1]);
                let rt = 0.25 * (tip[0] + tip[1]);
                (rb + (rt - rb) * t) * cfg.radius_scale
            };
            // Thumb: keypoints 1..=4 (cm, mp, ip, tip); links mp–ip and ip–tip.
            let ts = &spec.thumb.section;
            let thumb = [kp[2], kp[3], kp[4]];
            push_chain(&mut out, &thumb, |t| radius(ts.base, ts.tip, t));
            // Fingers: keypoints 5 + 5f + (cm, mp, pip, dip, tip); links mp–pip, pip–dip, dip–tip.
            for f in 0..4 {
                let s = &spec.finger[f].section;
                let b = 5 + 5 * f;
                let chain = [kp[b + 1], kp[b + 2], kp[b + 3], kp[b + 4]];
                push_chain(&mut out, &chain, |t| radius(s.base, s.tip, t));
            }
        }
        ToolKind::Palm => {
            let w = &sk.wrist;
            let h = cfg.spatula_half_thickness;
            // The disc's lower face lies on the palmar surface (hand frame z = −thickness/2).
            let local = Point::new(0.5 * spec.palm.length, 0.0, -0.5 * spec.palm.thickness + h);
            out.push(Primitive::Spatula {
                c: w.apply(&local),
                u: w.r * Vector3::x(),
                n: -(w.r * Vector3::z()),
                ea: 0.5 * spec.palm.length,
                eb: 0.5 * spec.palm.width,
                h,
            });
        }
    }
    for (i, p) in out.iter().enumerate() {
        if !p.is_finite() {
            return Err(ClayError::BadTool {
                index: i,
                msg: "not finite (check the hand file)".into(),
            });
        }
    }
    Ok(out)
}

/// Capsules along consecutive joints and a sphere at the tip; radius(t) along the chain.
fn push_chain(out: &mut Vec<Primitive>, joints: &[Point], radius: impl Fn(f64) -> f64) {
    let n = joints.len() - 1;
    for i in 0..n {
        out.push(Primitive::Capsule {
            a: joints[i],
            b: joints[i + 1],
            r: radius((i as f64 + 0.5) / n as f64),
        });
    }
    out.push(Primitive::Sphere {
        c: joints[n],
        r: radius(1.0),
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A splitmix stream of numbers in 0..1 (no dependency for a test's draws).
    fn draws(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Every point off a row's span, or off its plane's, is at least `grow` from the tool, and the span is not the
    /// whole row for a tool far smaller than it (it would then prove nothing).
    #[test]
    fn a_rows_span_holds_every_point_near_the_tool() {
        let mut r = draws(7);
        let (mut off, mut kept) = (0usize, 0usize);
        for t in 0..300 {
            let mut p = || Point::new(r() * 40.0 - 20.0, r() * 40.0 - 20.0, r() * 40.0 - 20.0);
            let (a, b) = (p(), p());
            let unit = (b - a).normalize();
            let side = unit.cross(&Point::new(0.3, -0.5, 0.8)).normalize();
            let tool = match t % 3 {
                0 => Primitive::Sphere {
                    c: a,
                    r: 2.0 + 6.0 * r(),
                },
                1 => Primitive::Capsule {
                    a,
                    b,
                    r: 1.0 + 6.0 * r(),
                },
                _ => Primitive::Spatula {
                    c: a,
                    u: side,
                    n: unit,
                    ea: 10.0 + 30.0 * r(),
                    eb: 10.0 + 30.0 * r(),
                    h: 1.0 + 4.0 * r(),
                },
            };
            let f = tool.distance_fn();
            let grow = 10.0 * r();
            for _ in 0..40 {
                let (y, z) = (r() * 120.0 - 60.0, r() * 120.0 - 60.0);
                let plane = f.plane_span(z, grow);
                let span = f
                    .row_span(y, z, grow)
                    .filter(|_| plane.is_some_and(|(l, u)| l <= y && y <= u));
                for i in 0..200 {
                    let x = -60.0 + 0.6 * i as f64;
                    let inside = span.is_some_and(|(l, u)| l <= x && x <= u);
                    if inside {
                        kept += 1;
                    } else {
                        off += 1;
                        let d = f.at(&Point::new(x, y, z));
                        assert!(
                            d >= grow,
                            "{tool:?}: ({x}, {y}, {z}) at {d} < {grow}, span {span:?}"
                        );
                    }
                }
            }
        }
        assert!(
            off > 10 * kept,
            "{off} points off the spans, {kept} on them"
        );
    }
}
