//! The hand's dimensions as parameters a fit can estimate (one shape shared by every frame).
//!
//! A shape is 31 numbers relative to a base hand file: a global scale, each part's own factor
//! on top of it (palm length, width, thickness; every metacarpal and phalanx; the skin section
//! of each finger and the thumb), all as natural logarithms of factors (0 = the base hand), and
//! the thumb's CM joint moved by an offset in mm. Logarithms keep every length positive and
//! make a 10 % change mean the same for a short and a long bone.
//!
//! How the parts combine (`apply`): every length is base × e^(scale + own); a finger's
//! metacarpal also follows the palm's length (its CM joint lies inside the palm, so the palm's
//! length carries it); the thumb's CM position follows the palm's length (x), width (y) and
//! thickness (z), then its offset is added. The joint ranges and the base's `home_wrist` are
//! not part of a shape.
//!
//! [`ShapeBasis`] holds what derivatives with respect to the shape need, computed once per
//! shape by central differences of the model's own construction (so it cannot disagree with
//! it): each control point's rest position in its link's frame, each chain's base position and
//! each DH link length.

use super::lattice::Lattice;
use super::skeleton::Skeleton;
use crate::mesh::Point;
use crate::rng::Rng;
use handclay_config::hand::HandSpec;
use nalgebra::Vector3;

pub const N_SHAPE: usize = 31;

/// Index of the global scale.
pub const SCALE: usize = 0;
pub const PALM_LENGTH: usize = 1;
pub const PALM_WIDTH: usize = 2;
pub const PALM_THICKNESS: usize = 3;
/// Thumb metacarpal, proximal, distal: `THUMB_BONES + k`.
pub const THUMB_BONES: usize = 4;
/// Finger f's metacarpal, proximal, middle, distal: `finger_bone(f, k)`.
pub const FINGER_BONES: usize = 7;
/// Section factor of chain c (0 thumb, 1 index … 4 little): `SECTIONS + c`.
pub const SECTIONS: usize = 23;
/// Thumb CM offset x, y, z (mm): `THUMB_CM + k`.
pub const THUMB_CM: usize = 28;

pub const fn finger_bone(f: usize, k: usize) -> usize {
    FINGER_BONES + 4 * f + k
}

pub const SHAPE_NAMES: [&str; N_SHAPE] = [
    "scale",
    "palm.length",
    "palm.width",
    "palm.thickness",
    "thumb.metacarpal",
    "thumb.proximal",
    "thumb.distal",
    "index.metacarpal",
    "index.proximal",
    "index.middle",
    "index.distal",
    "middle.metacarpal",
    "middle.proximal",
    "middle.middle",
    "middle.distal",
    "ring.metacarpal",
    "ring.proximal",
    "ring.middle",
    "ring.distal",
    "little.metacarpal",
    "little.proximal",
    "little.middle",
    "little.distal",
    "thumb.section",
    "index.section",
    "middle.section",
    "ring.section",
    "little.section",
    "thumb.cm.x",
    "thumb.cm.y",
    "thumb.cm.z",
];

/// Whether parameter j is an offset in mm (the thumb's CM) rather than a log factor.
pub fn is_offset(j: usize) -> bool {
    (THUMB_CM..THUMB_CM + 3).contains(&j)
}

/// The prior spread of each parameter (log units, or mm for the CM offsets): how far one
/// adult's hand is expected to lie from the base hand before any camera has seen it. Wider
/// than the benchmark's anthropometric draw (`random_shape`) so that it only regularises.
pub fn prior_sigma() -> [f64; N_SHAPE] {
    let mut s = [0.06; N_SHAPE];
    s[SCALE] = 0.12;
    s[PALM_LENGTH] = 0.06;
    s[PALM_WIDTH] = 0.08;
    s[PALM_THICKNESS] = 0.08;
    for c in 0..5 {
        s[SECTIONS + c] = 0.08;
    }
    for k in 0..3 {
        s[THUMB_CM + k] = 4.0;
    }
    s
}

/// A hand shape relative to a base hand file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape(pub [f64; N_SHAPE]);

impl Default for Shape {
    fn default() -> Self {
        Shape([0.0; N_SHAPE])
    }
}

impl Shape {
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// The global scale as a factor.
    pub fn scale(&self) -> f64 {
        self.0[SCALE].exp()
    }
}

/// The hand file of `base` with shape `s` applied.
pub fn apply(base: &HandSpec, s: &Shape) -> HandSpec {
    let s = &s.0;
    let e = |k: f64| k.exp();
    let g = s[SCALE];
    let mut out = base.clone();
    out.palm.length = base.palm.length * e(g + s[PALM_LENGTH]);
    out.palm.width = base.palm.width * e(g + s[PALM_WIDTH]);
    out.palm.thickness = base.palm.thickness * e(g + s[PALM_THICKNESS]);
    let t = &base.thumb;
    let ot = &mut out.thumb;
    ot.metacarpal = t.metacarpal * e(g + s[THUMB_BONES]);
    ot.proximal = t.proximal * e(g + s[THUMB_BONES + 1]);
    ot.distal = t.distal * e(g + s[THUMB_BONES + 2]);
    let sec = |b: [f64; 2], k: f64| [b[0] * e(g + k), b[1] * e(g + k)];
    ot.section.base = sec(t.section.base, s[SECTIONS]);
    ot.section.tip = sec(t.section.tip, s[SECTIONS]);
    ot.cm = [
        t.cm[0] * e(g + s[PALM_LENGTH]) + s[THUMB_CM],
        t.cm[1] * e(g + s[PALM_WIDTH]) + s[THUMB_CM + 1],
        t.cm[2] * e(g + s[PALM_THICKNESS]) + s[THUMB_CM + 2],
    ];
    for (f, (of, bf)) in out.finger.iter_mut().zip(&base.finger).enumerate() {
        of.metacarpal = bf.metacarpal * e(g + s[PALM_LENGTH] + s[finger_bone(f, 0)]);
        of.proximal = bf.proximal * e(g + s[finger_bone(f, 1)]);
        of.middle = bf.middle * e(g + s[finger_bone(f, 2)]);
        of.distal = bf.distal * e(g + s[finger_bone(f, 3)]);
        of.mp_setback = bf.mp_setback * e(g);
        of.section.base = sec(bf.section.base, s[SECTIONS + 1 + f]);
        of.section.tip = sec(bf.section.tip, s[SECTIONS + 1 + f]);
    }
    out
}

/// The shape that turns `base` into `spec` where a shape can (the inverse of [`apply`] for the
/// parts it has; the global scale is taken as the mean log factor of the finger and thumb
/// bones and the palm, the parts' own factors as what is left). Parts a shape cannot express
/// (e.g. two different factors for a section's width and thickness) are averaged.
pub fn shape_between(base: &HandSpec, spec: &HandSpec) -> Shape {
    let l = |a: f64, b: f64| (a / b).ln();
    let mut s = [0.0; N_SHAPE];
    let mut logs = vec![
        l(spec.palm.length, base.palm.length),
        l(spec.palm.width, base.palm.width),
        l(spec.thumb.proximal, base.thumb.proximal),
        l(spec.thumb.distal, base.thumb.distal),
    ];
    for (a, b) in spec.finger.iter().zip(&base.finger) {
        logs.extend([
            l(a.proximal, b.proximal),
            l(a.middle, b.middle),
            l(a.distal, b.distal),
        ]);
    }
    let g = logs.iter().sum::<f64>() / logs.len() as f64;
    s[SCALE] = g;
    s[PALM_LENGTH] = l(spec.palm.length, base.palm.length) - g;
    s[PALM_WIDTH] = l(spec.palm.width, base.palm.width) - g;
    s[PALM_THICKNESS] = l(spec.palm.thickness, base.palm.thickness) - g;
    let (t, bt) = (&spec.thumb, &base.thumb);
    s[THUMB_BONES] = l(t.metacarpal, bt.metacarpal) - g;
    s[THUMB_BONES + 1] = l(t.proximal, bt.proximal) - g;
    s[THUMB_BONES + 2] = l(t.distal, bt.distal) - g;
    let sec = |a: &handclay_config::hand::Section, b: &handclay_config::hand::Section| {
        (l(a.base[0], b.base[0])
            + l(a.base[1], b.base[1])
            + l(a.tip[0], b.tip[0])
            + l(a.tip[1], b.tip[1]))
            / 4.0
            - g
    };
    s[SECTIONS] = sec(&t.section, &bt.section);
    for (f, (a, b)) in spec.finger.iter().zip(&base.finger).enumerate() {
        s[finger_bone(f, 0)] = l(a.metacarpal, b.metacarpal) - g - s[PALM_LENGTH];
        s[finger_bone(f, 1)] = l(a.proximal, b.proximal) - g;
        s[finger_bone(f, 2)] = l(a.middle, b.middle) - g;
        s[finger_bone(f, 3)] = l(a.distal, b.distal) - g;
        s[SECTIONS + 1 + f] = sec(&a.section, &b.section);
    }
    let e = |k: f64| k.exp();
    s[THUMB_CM] = t.cm[0] - bt.cm[0] * e(g + s[PALM_LENGTH]);
    s[THUMB_CM + 1] = t.cm[1] - bt.cm[1] * e(g + s[PALM_WIDTH]);
    s[THUMB_CM + 2] = t.cm[2] - bt.cm[2] * e(g + s[PALM_THICKNESS]);
    Shape(s)
}

/// The anthropometric spread of the benchmark's random hands (`eval random --hands`).
#[derive(Clone, Copy, Debug)]
pub struct Spread {
    /// Overall scale drawn uniformly in [lo, hi].
    pub scale: (f64, f64),
    /// Each bone's own factor, ± (uniform, on top of the scale).
    pub bone: f64,
    /// Palm length and thickness, ±.
    pub palm: f64,
    /// Palm width and each section, ±.
    pub width: f64,
    /// Thumb CM offset, ± mm per axis.
    pub cm_mm: f64,
}

impl Default for Spread {
    /// The spread: scale 0.85–1.15, each bone ±8 %, palm width and sections ±12 %.
    fn default() -> Self {
        Spread {
            scale: (0.85, 1.15),
            bone: 0.08,
            palm: 0.08,
            width: 0.12,
            cm_mm: 3.0,
        }
    }
}

/// A random hand shape from `spread`. A finger's metacarpal gets no factor of its own: in
/// this model it only places the CM joint inside the palm, which no camera sees (its length
/// and the CM's flexion move the finger alike), so it follows the palm's length.
pub fn random_shape(spread: &Spread, rng: &mut Rng) -> Shape {
    let mut s = [0.0; N_SHAPE];
    let f = |rng: &mut Rng, a: f64| (1.0 + rng.range(-a, a)).ln();
    s[SCALE] = rng.range(spread.scale.0, spread.scale.1).ln();
    s[PALM_LENGTH] = f(rng, spread.palm);
    s[PALM_WIDTH] = f(rng, spread.width);
    s[PALM_THICKNESS] = f(rng, spread.palm);
    for k in 0..3 {
        s[THUMB_BONES + k] = f(rng, spread.bone);
    }
    for finger in 0..4 {
        for k in 1..4 {
            s[finger_bone(finger, k)] = f(rng, spread.bone);
        }
    }
    for c in 0..5 {
        s[SECTIONS + c] = f(rng, spread.width);
    }
    for k in 0..3 {
        s[THUMB_CM + k] = rng.range(-spread.cm_mm, spread.cm_mm);
    }
    Shape(s)
}

/// Derivatives of the model's rest geometry with respect to the shape, at one shape.
#[derive(Clone, Debug)]
pub struct ShapeBasis {
    /// Per control point, ∂(rest position in its link's frame)/∂s_j: `local[k * N_SHAPE + j]`.
    pub local: Vec<Vector3<f64>>,
    /// Per chain (thumb, index … little), ∂(base position in the hand frame)/∂s_j.
    pub base: [[Vector3<f64>; N_SHAPE]; 5],
    /// Per chain and DH joint, ∂(link length a)/∂s_j.
    pub a: [[[f64; N_SHAPE]; 5]; 5],
}

impl ShapeBasis {
    /// Central differences of `Skeleton::new` and `Lattice::build` about `shape` (all of them
    /// are smooth in the shape; most are linear in the lengths).
    pub fn new(base: &HandSpec, shape: &Shape) -> Self {
        let n_points = {
            let spec = apply(base, shape);
            let sk = Skeleton::new(&spec);
            Lattice::build(&spec, &sk).local.len()
        };
        let mut out = ShapeBasis {
            local: vec![Vector3::zeros(); n_points * N_SHAPE],
            base: [[Vector3::zeros(); N_SHAPE]; 5],
            a: [[[0.0; N_SHAPE]; 5]; 5],
        };
        for j in 0..N_SHAPE {
            let h = if is_offset(j) { 1e-3 } else { 1e-5 };
            let build = |sign: f64| {
                let mut s = *shape;
                s.0[j] += sign * h;
                let spec = apply(base, &s);
                let sk = Skeleton::new(&spec);
                let lat = Lattice::build(&spec, &sk);
                (sk, lat.local)
            };
            let ((sp, lp), (sm, lm)) = (build(1.0), build(-1.0));
            for (k, (p, m)) in lp.iter().zip(&lm).enumerate() {
                out.local[k * N_SHAPE + j] = (p - m) / (2.0 * h);
            }
            for c in 0..5 {
                out.base[c][j] = (sp.chains[c].base.t - sm.chains[c].base.t) / (2.0 * h);
                for i in 0..5 {
                    out.a[c][i][j] =
                        (sp.chains[c].joints[i].a - sm.chains[c].joints[i].a) / (2.0 * h);
                }
            }
        }
        out
    }

    /// ∂(control point k's rest position in its link's frame)/∂s_j.
    #[inline]
    pub fn local(&self, k: usize, j: usize) -> &Vector3<f64> {
        &self.local[k * N_SHAPE + j]
    }
}

/// The dimension each shape parameter stands for, read off a hand file: the hand's scale
/// (the geometric mean of its bone and palm lengths over `base`'s — what `shape_between`
/// calls the scale), then lengths in mm (palm, bones), each chain's skin width at its base
/// (mm), and the thumb's CM position (mm).
pub fn dimensions(base: &HandSpec, spec: &HandSpec) -> [f64; N_SHAPE] {
    let mut d = [0.0; N_SHAPE];
    d[SCALE] = shape_between(base, spec).scale();
    d[PALM_LENGTH] = spec.palm.length;
    d[PALM_WIDTH] = spec.palm.width;
    d[PALM_THICKNESS] = spec.palm.thickness;
    let t = &spec.thumb;
    d[THUMB_BONES] = t.metacarpal;
    d[THUMB_BONES + 1] = t.proximal;
    d[THUMB_BONES + 2] = t.distal;
    d[SECTIONS] = t.section.base[0];
    for (f, s) in spec.finger.iter().enumerate() {
        d[finger_bone(f, 0)] = s.metacarpal;
        d[finger_bone(f, 1)] = s.proximal;
        d[finger_bone(f, 2)] = s.middle;
        d[finger_bone(f, 3)] = s.distal;
        d[SECTIONS + 1 + f] = s.section.base[0];
    }
    d[THUMB_CM..THUMB_CM + 3].copy_from_slice(&t.cm);
    d
}

/// The unit of `dimensions(…)[j]`.
pub fn dimension_unit(j: usize) -> &'static str {
    if j == SCALE {
        "×"
    } else {
        "mm"
    }
}

/// Keypoints (world) of `pose` on the hand `spec` (for comparing hands of different shapes).
pub fn keypoints(spec: &HandSpec, dof: &[f64; 31]) -> [Point; super::N_KEYPOINTS] {
    Skeleton::new(spec).pose(dof).keypoints
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zero_shape_is_the_base_hand_and_shapes_round_trip() {
        let base = HandSpec::default_adult();
        assert_eq!(apply(&base, &Shape::default()), base);
        let mut rng = Rng::new(5);
        for _ in 0..20 {
            let s = random_shape(&Spread::default(), &mut rng);
            let spec = apply(&base, &s);
            let back = shape_between(&base, &spec);
            let again = apply(&base, &back);
            // Every length comes back (the split between scale and own factors may differ).
            let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * a.abs().max(1.0);
            assert!(close(again.palm.width, spec.palm.width));
            assert!(close(again.thumb.cm[1], spec.thumb.cm[1]));
            for (x, y) in again.finger.iter().zip(&spec.finger) {
                assert!(close(x.proximal, y.proximal) && close(x.metacarpal, y.metacarpal));
                assert!(close(x.section.tip[1], y.section.tip[1]));
            }
        }
    }

    #[test]
    fn a_scale_of_ten_percent_makes_every_length_ten_percent_longer() {
        let base = HandSpec::default_adult();
        let mut s = Shape::default();
        s.0[SCALE] = 1.1f64.ln();
        let spec = apply(&base, &s);
        assert!((spec.palm.length / base.palm.length - 1.1).abs() < 1e-12);
        assert!((spec.finger[2].distal / base.finger[2].distal - 1.1).abs() < 1e-12);
        assert!((spec.thumb.cm[0] / base.thumb.cm[0] - 1.1).abs() < 1e-12);
        assert!(
            (spec.finger[3].section.base[0] / base.finger[3].section.base[0] - 1.1).abs() < 1e-12
        );
    }

    #[test]
    fn the_basis_predicts_the_rest_lattice_of_a_nearby_shape() {
        let base = HandSpec::default_adult();
        let s0 = Shape::default();
        let basis = ShapeBasis::new(&base, &s0);
        let lat0 = {
            let spec = apply(&base, &s0);
            Lattice::build(&spec, &Skeleton::new(&spec))
        };
        let mut rng = Rng::new(11);
        let mut ds = [0.0; N_SHAPE];
        for (j, d) in ds.iter_mut().enumerate() {
            *d = if is_offset(j) {
                rng.range(-0.5, 0.5)
            } else {
                rng.range(-0.005, 0.005)
            };
        }
        let s1 = Shape(std::array::from_fn(|j| s0.0[j] + ds[j]));
        let spec1 = apply(&base, &s1);
        let lat1 = Lattice::build(&spec1, &Skeleton::new(&spec1));
        let mut worst: f64 = 0.0;
        for k in 0..lat0.local.len() {
            let predicted = lat0.local[k]
                + (0..N_SHAPE).fold(Vector3::zeros(), |acc, j| acc + basis.local(k, j) * ds[j]);
            worst = worst.max((predicted - lat1.local[k]).norm());
        }
        // Second order only: the moves themselves are up to ~2 mm.
        assert!(worst < 0.02, "worst {worst} mm");
    }
}
