//! Swept-volume, push-only contact (thesis §6.3.3): data points inside the volume a tool swept
//! between its previous and current pose are pushed out onto the tool's surface.
//!
//! The sweep is walked in sub-steps no longer than a quarter of the thinnest tool, and at each
//! sub-step a point inside the tool is pushed to the nearest point of its surface. So a point
//! the tool runs into is carried along in front of it, even when the motion in one step is
//! longer than the tool is thick (a test of the end pose alone would let it tunnel through).
//! This is a frictionless push: a point off the motion's axis slides along the tool's surface
//! and may slip past its side, where it stays on the surface of the sub-step pose that released
//! it, rather than being snapped onto the current pose as the thesis words it. On the potter's
//! wheel that is what lets the clay flow round a finger instead of piling up in front of it.
//!
//! On the wheel ([`Push::Radial`]) points are pushed instead horizontally towards the axis until
//! they leave the tool, as a potter's finger turns a profile: the band the fingers sweep takes
//! their inner edge as its radius rather than being smeared up and down the slanted fingers.

use crate::tools::Primitive;
use handclay_geometry::mesh::Point;

/// A point counts as inside when deeper than this (mm): a tool resting exactly on the surface
/// (as after the previous step's push) must not nudge it by rounding.
pub const INSIDE: f64 = 1e-9;
/// Upper bound on sub-steps per step.
pub const MAX_SUBSTEPS: usize = 64;

/// How a point inside a tool leaves it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Push {
    /// To the nearest point of the tool's surface.
    Nearest,
    /// Horizontally towards the vertical axis through (x, y), to where the ray leaves the tool.
    Radial { axis: [f64; 2] },
}

/// Where the ray from `x` (inside the convex tool) along the unit `dir` leaves it: bisection on
/// the inside test, to 1e-12 of the tool's size, ending just outside.
fn exit_along(prim: &Primitive, x: &Point, dir: &Point) -> Point {
    let (lo, hi) = prim.bounds();
    let mut b = (hi - lo).norm();
    let mut a = 0.0;
    let tol = 1e-12 * b.max(1.0);
    while b - a > tol {
        let m = 0.5 * (a + b);
        if prim.distance(&(x + dir * m)) < 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    x + dir * b
}

impl Push {
    #[inline]
    fn apply(&self, prim: &Primitive, x: &Point) -> Point {
        match *self {
            Push::Nearest => prim.surface_point(x),
            Push::Radial { axis } => {
                let d = Point::new(axis[0] - x.x, axis[1] - x.y, 0.0);
                let l = d.norm();
                if l < 1e-9 {
                    return prim.surface_point(x);
                }
                exit_along(prim, x, &(d / l))
            }
        }
    }
}

/// Data points moved by the tools: row indices and displacements.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Moved {
    pub rows: Vec<u32>,
    pub delta: Vec<Point>,
}

/// Sub-steps needed for a primitive's motion.
pub fn substeps(prev: &Primitive, cur: &Primitive) -> usize {
    let disp = prev
        .key_points()
        .iter()
        .zip(cur.key_points().iter())
        .map(|(a, b)| (b - a).norm())
        .fold(0.0, f64::max);
    let step = 0.25 * prev.thickness().min(cur.thickness());
    ((disp / step).ceil() as usize).clamp(1, MAX_SUBSTEPS)
}

fn overlaps(a: &(Point, Point), b: &(Point, Point)) -> bool {
    (0..3).all(|i| a.0[i] <= b.1[i] && b.0[i] <= a.1[i])
}

/// A box grown by a hair, so that rounding in its corners never leaves out a point inside.
fn padded((lo, hi): (Point, Point)) -> (Point, Point) {
    let pad = 1e-9 * (hi - lo).max().max(1.0);
    (lo.add_scalar(-pad), hi.add_scalar(pad))
}

#[inline]
fn contains(b: &(Point, Point), p: &Point) -> bool {
    (0..3).all(|i| b.0[i] <= p[i] && p[i] <= b.1[i])
}

/// Whether any tool's box swept from `prev` to `cur` meets `bounds`: when not, no point within
/// `bounds` is touched ([`swept_contact`] tests the same boxes first).
pub fn reaches(bounds: &(Point, Point), prev: &[Primitive], cur: &[Primitive]) -> bool {
    prev.iter().zip(cur).any(|(p0, p1)| {
        let (a, b) = (p0.bounds(), p1.bounds());
        overlaps(&(a.0.inf(&b.0), a.1.sup(&b.1)), bounds)
    })
}

/// Contact of the tools moving from `prev` to `cur` (same primitives, same order) with the data
/// points `data` whose bounds are `bounds`.
pub fn swept_contact(
    data: &[Point],
    bounds: (Point, Point),
    prev: &[Primitive],
    cur: &[Primitive],
    push: Push,
) -> Moved {
    assert_eq!(prev.len(), cur.len(), "tool sets differ in length");
    // Tools whose swept box reaches the clay.
    let mut active: Vec<(usize, (Point, Point))> = Vec::new();
    let mut n_sub = 1;
    for (i, (p0, p1)) in prev.iter().zip(cur).enumerate() {
        let (a, b) = (p0.bounds(), p1.bounds());
        let swept = (a.0.inf(&b.0), a.1.sup(&b.1));
        if overlaps(&swept, &bounds) {
            active.push((i, swept));
            n_sub = n_sub.max(substeps(p0, p1));
        }
    }
    let mut moved = Moved::default();
    if active.is_empty() {
        return moved;
    }
    let union = active
        .iter()
        .fold(active[0].1, |u, (_, b)| (u.0.inf(&b.0), u.1.sup(&b.1)));
    // Tool poses at each sub-step, each with its own box (a point outside it is not inside
    // the tool: tested against the whole sweep's box, every point near a long stroke was
    // measured at every sub-step); the last is the current pose exactly.
    let poses: Vec<Vec<(Primitive, (Point, Point))>> = (1..=n_sub)
        .map(|j| {
            active
                .iter()
                .map(|&(i, _)| {
                    let prim = if j == n_sub {
                        cur[i]
                    } else {
                        prev[i].lerp(&cur[i], j as f64 / n_sub as f64)
                    };
                    (prim, padded(prim.tight_bounds()))
                })
                .collect()
        })
        .collect();
    for (r, d) in data.iter().enumerate() {
        if !contains(&union, d) {
            continue;
        }
        let mut p = *d;
        let mut hit = false;
        for step in &poses {
            for (prim, pose_box) in step {
                if contains(pose_box, &p) && prim.distance(&p) < -INSIDE {
                    p = push.apply(prim, &p);
                    hit = true;
                }
            }
        }
        if hit {
            moved.rows.push(r as u32);
            moved.delta.push(p - d);
        }
    }
    moved
}
