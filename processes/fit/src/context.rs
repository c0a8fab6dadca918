//! Everything a fit precomputes once per hand model: parameterisation, which joints move which
//! links, per-level weight groupings, and the lattice's edges.

use crate::kinematics::{accumulate_row, movers, LinkGrouping, Mover, Parameters};
use crate::VoxelField;
use handclay_geometry::hand::{HandModel, HandPose, PosedHand, N_DOF, WRIST_DOF};
use handclay_geometry::sparse::Csr;
use handclay_geometry::Point;
use nalgebra::Vector3;

pub struct FitContext<'m> {
    pub model: &'m HandModel,
    pub params: Parameters,
    pub movers: Vec<Vec<Mover>>,
    /// groupings[l]: data points of subdivision level l grouped by link.
    pub groupings: Vec<LinkGrouping>,
    /// Lattice edge midpoints as a weight matrix (rows = edges) and its grouping.
    pub midpoints: Csr,
    pub midpoint_grouping: LinkGrouping,
    /// For each fitted joint column, the links it moves (for convergence ratios).
    pub column_links: Vec<Vec<usize>>,
    /// The hand's volume as capsules and a palm box, for the coverage term.
    pub volume: crate::coverage::Volume,
}

/// Scratch of one evaluation.
pub struct Scratch {
    pub posed: PosedHand,
    pub q_fine: Vec<Point>,
    pub q_mid: Vec<Point>,
    pub mid: Vec<Point>,
    /// Per coverage sample, the primitive that explained it last time (checked first).
    pub explained_by: Vec<u8>,
}

impl<'m> FitContext<'m> {
    pub fn new(model: &'m HandModel) -> Self {
        let params = Parameters::new(model.coupled);
        let movers = movers(model);
        let groupings = (0..model.subdivisions.len())
            .map(|l| LinkGrouping::new(model, l))
            .collect();
        let mut edges: Vec<(u32, u32)> = Vec::new();
        for f in &model.lattice.mesh.faces {
            for i in 0..4 {
                let (a, b) = (f[i], f[(i + 1) % 4]);
                if a < b || !edges.contains(&(b, a)) {
                    edges.push((a.min(b), a.max(b)));
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let rows: Vec<Vec<(u32, f64)>> = edges
            .iter()
            .map(|&(a, b)| vec![(a, 0.5), (b, 0.5)])
            .collect();
        let midpoints = Csr::from_rows(model.lattice.mesh.positions.len(), &rows);
        let midpoint_grouping = LinkGrouping::from_matrix(model, &midpoints);
        let mut column_links = vec![Vec::new(); params.n_cols()];
        for (link, ms) in movers.iter().enumerate() {
            for m in ms {
                if let Some((c, _)) = params.joint[m.dof] {
                    if !column_links[c].contains(&link) {
                        column_links[c].push(link);
                    }
                }
            }
        }
        for c in params.n_joint..params.n_cols() {
            column_links[c] = (0..handclay_geometry::hand::N_LINKS).collect();
        }
        FitContext {
            model,
            params,
            movers,
            groupings,
            midpoints,
            midpoint_grouping,
            column_links,
            volume: crate::coverage::Volume::new(model),
        }
    }

    pub fn scratch(&self, pose: &HandPose, level: usize) -> Scratch {
        Scratch {
            posed: self.model.pose(pose, level),
            q_fine: Vec::new(),
            q_mid: Vec::new(),
            mid: Vec::new(),
            explained_by: Vec::new(),
        }
    }

    /// Poses the hand and the grouped points needed for derivatives.
    pub fn pose(&self, pose: &HandPose, level: usize, s: &mut Scratch, coarse: bool) {
        self.model.pose_into(pose, level, &mut s.posed);
        self.groupings[level]
            .pairs
            .apply_into(&s.posed.control, &mut s.q_fine);
        if coarse {
            self.midpoints.apply_into(&s.posed.control, &mut s.mid);
            self.midpoint_grouping
                .pairs
                .apply_into(&s.posed.control, &mut s.q_mid);
        }
    }

    /// Adds g · ∂d/∂columns of fine point i to `row`.
    pub fn fine_row(&self, level: usize, s: &Scratch, i: usize, g: &Vector3<f64>, row: &mut [f64]) {
        accumulate_row(
            &self.params,
            &self.movers,
            &s.posed.skeleton,
            &self.groupings[level],
            &s.q_fine,
            i,
            &s.posed.surface[i],
            g,
            row,
        );
    }

    /// Adds g · ∂m/∂columns of lattice edge midpoint e to `row`.
    pub fn mid_row(&self, s: &Scratch, e: usize, g: &Vector3<f64>, row: &mut [f64]) {
        accumulate_row(
            &self.params,
            &self.movers,
            &s.posed.skeleton,
            &self.midpoint_grouping,
            &s.q_mid,
            e,
            &s.mid[e],
            g,
            row,
        );
    }

    /// The thesis's convergence ratio per DOF, the outside fraction and mean outside distance.
    pub fn assess(
        &self,
        field: &dyn VoxelField,
        level: usize,
        s: &Scratch,
    ) -> ([f64; N_DOF], f64, f64) {
        let links = &self.model.point_link[level];
        let n_links = handclay_geometry::hand::N_LINKS;
        let mut inside = vec![0usize; n_links];
        let mut total = vec![0usize; n_links];
        let (mut n_out, mut sum_out) = (0usize, 0.0);
        let tol = 0.5 * field.cell();
        for (i, p) in s.posed.surface.iter().enumerate() {
            let (d, _) = field.outer(p);
            let l = links[i] as usize;
            total[l] += 1;
            if d <= tol {
                inside[l] += 1;
            } else {
                n_out += 1;
                sum_out += d;
            }
        }
        let mut conv = [100.0; N_DOF];
        for (d, slot) in conv.iter_mut().enumerate() {
            let col = if d < WRIST_DOF {
                match self.params.joint[d] {
                    Some((c, _)) => c,
                    None => continue,
                }
            } else {
                self.params.n_joint + (d - WRIST_DOF)
            };
            let (a, b) = self.column_links[col]
                .iter()
                .fold((0, 0), |(a, b), &l| (a + inside[l], b + total[l]));
            if b > 0 {
                *slot = 100.0 * a as f64 / b as f64;
            }
        }
        let n = s.posed.surface.len().max(1);
        (
            conv,
            n_out as f64 / n as f64,
            if n_out > 0 {
                sum_out / n_out as f64
            } else {
                0.0
            },
        )
    }
}
