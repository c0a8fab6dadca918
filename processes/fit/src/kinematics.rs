//! Derivatives of skin points with respect to the fitted parameters.
//!
//! A data point is d = Σ_k w_k p_k over control points p_k, each rigidly bound to a link, so
//! grouping its weights by link gives d = Σ_l q_l with q_l = Σ_{k ∈ l} w_k p_k and W_l = Σ_{k ∈ l} w_k.
//! A joint turning by dθ about axis a through o moves every point of the links distal to it by
//! a × (p − o) dθ, so ∂d/∂θ = Σ_{l distal} a × (q_l − W_l o): exact, with no finite differences.

use handclay_geometry::hand::skeleton::{FINGER_LINK_FRAMES, THUMB_LINK_FRAMES};
use handclay_geometry::hand::{HandModel, SkeletonPose, N_DOF, N_LINKS, WRIST_DOF};
use handclay_geometry::sparse::Csr;
use handclay_geometry::Point;
use nalgebra::Vector3;

/// Which fitted column each DOF feeds, with a factor (the DIP feeds the PIP's column with 2/3
/// when coupled). Wrist DOF are not listed: the wrist is fitted as a rigid increment.
#[derive(Clone, Debug)]
pub struct Parameters {
    /// For the 25 joint DOF: (column, factor); column None when the DOF is not fitted.
    pub joint: [Option<(usize, f64)>; WRIST_DOF],
    /// Number of joint columns; the 6 wrist columns (rotation x, y, z about the wrist, then
    /// translation x, y, z, world axes) follow them.
    pub n_joint: usize,
}

impl Parameters {
    pub fn new(coupled: bool) -> Self {
        let mut joint = [None; WRIST_DOF];
        let mut col = 0;
        for (d, slot) in joint.iter_mut().enumerate() {
            let is_dip = (5..WRIST_DOF).contains(&d) && (d - 5) % 5 == 4;
            if is_dip && coupled {
                continue;
            }
            *slot = Some((col, 1.0));
            col += 1;
        }
        if coupled {
            for f in 0..4 {
                let pip = 5 + 5 * f + 3;
                joint[pip + 1] = Some((joint[pip].expect("pip fitted").0, 2.0 / 3.0));
            }
        }
        Parameters {
            joint,
            n_joint: col,
        }
    }

    pub fn n_cols(&self) -> usize {
        self.n_joint + 6
    }

    /// The DOF a joint column drives with factor 1 (the primary DOF).
    pub fn column_dof(&self, col: usize) -> Option<usize> {
        self.joint
            .iter()
            .position(|j| matches!(j, Some((c, f)) if *c == col && *f == 1.0))
    }
}

/// One joint that moves a link: chain, DH joint index, DOF.
#[derive(Clone, Copy, Debug)]
pub struct Mover {
    pub chain: usize,
    pub dh: usize,
    pub dof: usize,
    pub sign: f64,
}

/// Per subdivision level: the data points' weights grouped by link.
#[derive(Clone, Debug)]
pub struct LinkGrouping {
    /// Rows are (point, link) pairs; columns control points.
    pub pairs: Csr,
    pub pair_link: Vec<u8>,
    /// Pairs of point i: pair_ptr[i]..pair_ptr[i+1].
    pub pair_ptr: Vec<u32>,
    /// Σ weights of each pair.
    pub pair_weight: Vec<f64>,
}

impl LinkGrouping {
    pub fn new(model: &HandModel, level: usize) -> Self {
        Self::from_matrix(model, &model.subdivisions[level].matrix)
    }

    /// Groups any weight matrix over the control points (e.g. lattice edge midpoints).
    pub fn from_matrix(model: &HandModel, a: &Csr) -> Self {
        let mut rows: Vec<Vec<(u32, f64)>> = Vec::new();
        let mut pair_link = Vec::new();
        let mut pair_ptr = vec![0u32];
        let mut pair_weight = Vec::new();
        for r in 0..a.rows {
            let mut by_link: Vec<(u8, Vec<(u32, f64)>)> = Vec::new();
            for (c, w) in a.row(r) {
                let l = model.lattice.link[c as usize];
                match by_link.iter_mut().find(|(x, _)| *x == l) {
                    Some((_, v)) => v.push((c, w)),
                    None => by_link.push((l, vec![(c, w)])),
                }
            }
            for (l, v) in by_link {
                pair_weight.push(v.iter().map(|e| e.1).sum());
                pair_link.push(l);
                rows.push(v);
            }
            pair_ptr.push(rows.len() as u32);
        }
        LinkGrouping {
            pairs: Csr::from_rows(a.cols, &rows),
            pair_link,
            pair_ptr,
            pair_weight,
        }
    }
}

/// The joints that move each link, distal-most last.
pub fn movers(model: &HandModel) -> Vec<Vec<Mover>> {
    let mut out = vec![Vec::new(); N_LINKS];
    for (c, chain) in model.skeleton.chains.iter().enumerate() {
        let frames: &[usize] = if c == 0 {
            &THUMB_LINK_FRAMES
        } else {
            &FINGER_LINK_FRAMES
        };
        let first_link = if c == 0 { 1 } else { 4 + 4 * (c - 1) };
        for (li, &frame) in frames.iter().enumerate() {
            for (k, j) in chain.joints.iter().enumerate() {
                // DH joint k produces frame k + 1; a link carried by frame f moves with joints k < f.
                if k < frame {
                    out[first_link + li].push(Mover {
                        chain: c,
                        dh: k,
                        dof: j.dof,
                        sign: j.sign,
                    });
                }
            }
        }
    }
    out
}

/// Accumulates ∂d/∂(columns) · g for one data point into `row` (length n_cols), i.e. the
/// derivative of g · d, for the posed skeleton. `q` holds the posed pair points.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn accumulate_row(
    params: &Parameters,
    movers: &[Vec<Mover>],
    sk: &SkeletonPose,
    grouping: &LinkGrouping,
    q: &[Point],
    point: usize,
    d: &Point,
    g: &Vector3<f64>,
    row: &mut [f64],
) {
    let (a, b) = (
        grouping.pair_ptr[point] as usize,
        grouping.pair_ptr[point + 1] as usize,
    );
    for pair in a..b {
        let link = grouping.pair_link[pair] as usize;
        let w = grouping.pair_weight[pair];
        for m in &movers[link] {
            if let Some((col, factor)) = params.joint[m.dof] {
                let (o, axis) = sk.joint_axis(m.chain, m.dh);
                let v = axis.cross(&(q[pair] - o * w));
                row[col] += m.sign * factor * v.dot(g);
            }
        }
    }
    add_wrist_columns(params, sk, d, g, row);
}

/// The wrist's 6 columns for a point `p`: rotation about world axes through the wrist centre
/// (g · (e × (p − w)) = e · ((p − w) × g)), then translation (g).
#[inline]
fn add_wrist_columns(
    params: &Parameters,
    sk: &SkeletonPose,
    p: &Point,
    g: &Vector3<f64>,
    row: &mut [f64],
) {
    let n = params.n_joint;
    let r = (p - sk.wrist.t).cross(g);
    for k in 0..3 {
        row[n + k] += r[k];
        row[n + 3 + k] += g[k];
    }
}

/// Applies a step in column space (radians for joints and wrist rotation, mm for translation)
/// to a pose; the wrist's rotation is composed on the left (world axes).
pub fn apply_step(params: &Parameters, dof: &mut [f64; N_DOF], step: &[f64]) {
    for d in 0..WRIST_DOF {
        if let Some((col, factor)) = params.joint[d] {
            dof[d] += (step[col] * factor).to_degrees();
        }
    }
    let n = params.n_joint;
    let w = Vector3::new(step[n], step[n + 1], step[n + 2]);
    if w.norm() > 0.0 {
        let cur =
            handclay_geometry::hand::skeleton::wrist_frame(dof[25], dof[26], dof[27], [0.0; 3]);
        let r = nalgebra::Rotation3::new(w) * nalgebra::Rotation3::from_matrix_unchecked(cur.r);
        let (rx, ry, rz) = r.euler_angles();
        dof[25] = rx.to_degrees();
        dof[26] = ry.to_degrees();
        dof[27] = rz.to_degrees();
    }
    dof[28] += step[n + 3];
    dof[29] += step[n + 4];
    dof[30] += step[n + 5];
}

/// Adds g · ∂p/∂columns for a point p rigidly attached to `link` (e.g. a point on a bone's axis).
pub fn rigid_point_row(
    params: &Parameters,
    movers: &[Vec<Mover>],
    sk: &SkeletonPose,
    link: usize,
    p: &Point,
    g: &Vector3<f64>,
    row: &mut [f64],
) {
    for m in &movers[link] {
        if let Some((col, factor)) = params.joint[m.dof] {
            let (o, axis) = sk.joint_axis(m.chain, m.dh);
            row[col] += m.sign * factor * axis.cross(&(p - o)).dot(g);
        }
    }
    add_wrist_columns(params, sk, p, g, row);
}
