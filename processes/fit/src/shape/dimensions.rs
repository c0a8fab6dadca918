//! A shape as the dimensions a person would measure, with their uncertainty.

use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{
    self, dimension_unit, is_offset, Shape, N_SHAPE, SHAPE_NAMES,
};
use nalgebra::{DMatrix, DVector};

/// One dimension of a calibrated hand.
#[derive(Clone, Debug, PartialEq)]
pub struct Dimension {
    pub name: &'static str,
    pub unit: &'static str,
    /// The calibrated value, its standard deviation, and the starting hand's value.
    pub value: f64,
    pub sigma: f64,
    pub start: f64,
    /// Whether the frames constrain it (otherwise it kept the start's proportion).
    pub constrained: bool,
}

/// The dimensions of `shape` (relative to `base`) with standard deviations from the shape's
/// `covariance`, propagated through `shape::dimensions` (central differences: the map is
/// smooth, and linear in each length's logarithm).
pub fn dimensions(
    base: &HandSpec,
    shape: &Shape,
    covariance: &DMatrix<f64>,
    constrained: &[bool; N_SHAPE],
) -> Vec<Dimension> {
    let value = shape::dimensions(base, &shape::apply(base, shape));
    let start = shape::dimensions(base, base);
    let jac = jacobian(base, shape);
    let sigma = sigmas(&jac, covariance);
    (0..N_SHAPE)
        .map(|j| Dimension {
            name: SHAPE_NAMES[j],
            unit: dimension_unit(j),
            value: value[j],
            sigma: sigma[j],
            start: start[j],
            constrained: constrained[j],
        })
        .collect()
}

/// ∂ dimension_j / ∂ s_k at `shape` (central differences).
pub fn jacobian(base: &HandSpec, shape: &Shape) -> DMatrix<f64> {
    let mut jac = DMatrix::zeros(N_SHAPE, N_SHAPE);
    for k in 0..N_SHAPE {
        let h = if is_offset(k) { 1e-3 } else { 1e-5 };
        let at = |sign: f64| {
            let mut s = *shape;
            s.0[k] += sign * h;
            shape::dimensions(base, &shape::apply(base, &s))
        };
        let (p, m) = (at(1.0), at(-1.0));
        for j in 0..N_SHAPE {
            jac[(j, k)] = (p[j] - m[j]) / (2.0 * h);
        }
    }
    jac
}

/// Each dimension's standard deviation: √(J Σ Jᵀ)_jj.
pub fn sigmas(jac: &DMatrix<f64>, covariance: &DMatrix<f64>) -> [f64; N_SHAPE] {
    std::array::from_fn(|j| {
        let row = DVector::from_iterator(N_SHAPE, (0..N_SHAPE).map(|k| jac[(j, k)]));
        row.dot(&(covariance * &row)).max(0.0).sqrt()
    })
}
