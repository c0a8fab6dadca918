//! The hand's shape as fitted parameters (issue 19): the derivatives of the silhouette
//! objective's residuals with respect to the 31 shape parameters of
//! `handclay_geometry::hand::shape`, beside the pose's columns.
//!
//! A skin point is d = Σ_k w_k p_k with p_k = R_l(k) local_k + t_l(k): a shape moves each
//! control point's rest position in its link's frame (`ShapeBasis::local`) and each link
//! frame's origin — a chain's base, and every DH link length a_i translates the frames after
//! it along frame i's x axis. Grouping the weights by link as the kinematic rows do:
//! ∂d/∂s_j = Σ_pairs R_l Q_pair,j + W_pair T_l,j, with Q precomputed per point set and T
//! per evaluation (20 links × 31). The rows cost only where a residual is active.
//!
//! On top: per-frame evidence and the model-mismatch test (`evidence`), the joint fit of one
//! shape and many poses (`joint`), offline calibration (`calibrate`) and the tracker's online
//! refinement (`online`).

pub mod armed;
pub mod calibrate;
pub mod dimensions;
pub mod evidence;
pub mod joint;
pub mod online;

use crate::context::{PointSet, Points};
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{Shape, ShapeBasis, N_SHAPE};
use handclay_geometry::hand::skeleton::{FINGER_LINK_FRAMES, THUMB_LINK_FRAMES};
use handclay_geometry::hand::{HandModel, SkeletonPose, N_LINKS};
use nalgebra::Vector3;

pub use handclay_geometry::hand::shape::N_SHAPE as SHAPE_COLUMNS;

/// What the shape's derivatives need of one model (see the module's doc).
#[derive(Clone, Debug)]
pub struct ShapeContext {
    /// The hand file shapes are relative to, and this model's shape.
    pub base: HandSpec,
    pub shape: Shape,
    pub basis: ShapeBasis,
    /// Per point set (`Points` order), per (point, link) pair: Σ_k w_k ∂local_k/∂s_j, at
    /// `q[pair * N_SHAPE + j]`.
    q: Vec<Vec<Vector3<f64>>>,
    /// Per link: the chain and the DH frame carrying it (None: the palm, on the wrist).
    carrier: [Option<(usize, usize)>; N_LINKS],
}

impl ShapeContext {
    pub fn new(model: &HandModel, point_sets: &[PointSet], base: &HandSpec, shape: Shape) -> Self {
        let basis = ShapeBasis::new(base, &shape);
        let q = point_sets
            .iter()
            .map(|set| {
                let pairs = &set.grouping.pairs;
                let mut out = vec![Vector3::zeros(); pairs.rows * N_SHAPE];
                for r in 0..pairs.rows {
                    for (c, w) in pairs.row(r) {
                        for j in 0..N_SHAPE {
                            out[r * N_SHAPE + j] += basis.local(c as usize, j) * w;
                        }
                    }
                }
                out
            })
            .collect();
        debug_assert_eq!(basis.local.len(), model.lattice.local.len() * N_SHAPE);
        let mut carrier = [None; N_LINKS];
        for (k, &frame) in THUMB_LINK_FRAMES.iter().enumerate() {
            carrier[1 + k] = Some((0, frame));
        }
        for f in 0..4 {
            for (k, &frame) in FINGER_LINK_FRAMES.iter().enumerate() {
                carrier[4 + 4 * f + k] = Some((1 + f, frame));
            }
        }
        ShapeContext {
            base: base.clone(),
            shape,
            basis,
            q,
            carrier,
        }
    }

    /// Per link, ∂(its frame's origin, world)/∂s_j at the posed skeleton, into
    /// `out[l * N_SHAPE + j]`.
    pub fn link_translations(&self, sk: &SkeletonPose, out: &mut Vec<Vector3<f64>>) {
        out.clear();
        out.resize(N_LINKS * N_SHAPE, Vector3::zeros());
        let w = &sk.wrist.r;
        for (l, carrier) in self.carrier.iter().enumerate() {
            let Some((c, m)) = *carrier else { continue };
            for j in 0..N_SHAPE {
                let mut t = w * self.basis.base[c][j];
                for k in 0..m {
                    let a = self.basis.a[c][k][j];
                    if a != 0.0 {
                        t += sk.frames[c][k + 1].r.column(0) * a;
                    }
                }
                out[l * N_SHAPE + j] = t;
            }
        }
    }

    /// Adds g · ∂d_i/∂s (point i of set `which`) to `row[offset..offset + N_SHAPE]`; `t` is
    /// [`ShapeContext::link_translations`] at `sk`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn add_row(
        &self,
        which: Points,
        set: &PointSet,
        sk: &SkeletonPose,
        t: &[Vector3<f64>],
        i: usize,
        g: &Vector3<f64>,
        row: &mut [f64],
        offset: usize,
    ) {
        let grouping = &set.grouping;
        let q = &self.q[which as usize];
        let (a, b) = (
            grouping.pair_ptr[i] as usize,
            grouping.pair_ptr[i + 1] as usize,
        );
        let out = &mut row[offset..offset + N_SHAPE];
        for pair in a..b {
            let l = grouping.pair_link[pair] as usize;
            let w = grouping.pair_weight[pair];
            let gl = sk.links[l].r.transpose() * g;
            let qp = &q[pair * N_SHAPE..(pair + 1) * N_SHAPE];
            let tl = &t[l * N_SHAPE..(l + 1) * N_SHAPE];
            for j in 0..N_SHAPE {
                out[j] += qp[j].dot(&gl) + w * tl[j].dot(g);
            }
        }
    }
}
