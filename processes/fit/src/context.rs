//! Everything a fit precomputes once per hand model: parameterisation, which joints move which
//! links, per-level weight groupings, and the lattice's edges.

use crate::kinematics::{accumulate_row, movers, LinkGrouping, Mover, Parameters};
use crate::shape::ShapeContext;
use crate::surface::Surface;
use crate::VoxelField;
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::Shape;
use handclay_geometry::hand::volume::Volume;
use handclay_geometry::hand::{HandModel, HandPose, PosedHand, SkeletonPose, N_DOF, WRIST_DOF};
use handclay_geometry::sparse::Csr;
use handclay_geometry::Point;
use nalgebra::Vector3;
use std::borrow::Cow;

/// A set of skin points as weights over the control points, grouped by link for derivatives.
#[derive(Clone, Debug)]
pub struct PointSet {
    pub matrix: Csr,
    pub grouping: LinkGrouping,
}

/// The posed points of a set and their grouped points.
#[derive(Clone, Debug, Default)]
pub struct PosedSet {
    pub points: Vec<Point>,
    pub q: Vec<Point>,
}

/// The point sets the silhouette objective uses: points of the renderer's skin (level 2) —
/// all of them, or only those standing for a coarser level's vertices — and each level's
/// vertices as they are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Points {
    /// Level-2 points standing for the lattice's vertices (on the level-2 skin).
    Skin0,
    /// Level-2 points standing for level 1's vertices.
    Skin1,
    /// Every level-2 point.
    Skin2,
    /// Level 1's own vertices (its polygons lie just outside level 2's).
    Level1,
}

impl Points {
    /// The level whose faces join the set's points into a surface.
    pub fn topology(self) -> usize {
        match self {
            Points::Skin0 => 0,
            Points::Skin1 | Points::Level1 => 1,
            Points::Skin2 => 2,
        }
    }
}

impl<'m> FitContext<'m> {
    /// The point set `which`.
    pub fn points(&self, which: Points) -> &PointSet {
        &self.point_sets[which as usize]
    }

    /// Poses set `which` from the control points in `s` (after `pose`).
    pub fn pose_set(&self, which: Points, control: &[Point], out: &mut PosedSet) {
        let set = self.points(which);
        set.matrix.apply_into(control, &mut out.points);
        set.grouping.pairs.apply_into(control, &mut out.q);
    }

    /// Adds g · ∂p/∂columns of point i of set `which` (posed in `ps`) to `row`.
    #[allow(clippy::too_many_arguments)]
    pub fn set_row(
        &self,
        which: Points,
        sk: &SkeletonPose,
        ps: &PosedSet,
        i: usize,
        g: &Vector3<f64>,
        row: &mut [f64],
    ) {
        accumulate_row(
            &self.params,
            &self.movers,
            sk,
            &self.points(which).grouping,
            &ps.q,
            i,
            &ps.points[i],
            g,
            row,
        );
    }
}

pub struct FitContext<'m> {
    /// The hand: borrowed (a fit of a model the caller keeps), or owned (a tracker whose
    /// model is replaced as its shape is calibrated, `FitContext::with_model`).
    pub model: Cow<'m, HandModel>,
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
    pub volume: Volume,
    /// Per level, the skin as triangles with their edges (for silhouette tests).
    pub surfaces: Vec<Surface>,
    /// The sets of `Points`, in its order.
    pub point_sets: Vec<PointSet>,
    /// Derivatives with respect to the hand's shape, when a fit estimates it or tests it
    /// (`FitContext::enable_shape`).
    pub shape: Option<ShapeContext>,
}

/// Scratch of one evaluation.
pub struct Scratch {
    pub posed: PosedHand,
    pub q_fine: Vec<Point>,
    pub q_mid: Vec<Point>,
    pub mid: Vec<Point>,
    /// Per coverage sample, the primitive that explained it last time (checked first).
    pub explained_by: Vec<u8>,
    /// The silhouette objective's point sets, posed.
    pub inside: PosedSet,
    pub cover: PosedSet,
    /// This evaluation also differentiates by the shape (`FitContext::shape`): its columns
    /// follow the pose's, and `shape_t` holds the links' translation derivatives.
    pub with_shape: bool,
    pub shape_t: Vec<Vector3<f64>>,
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
            model: Cow::Borrowed(model),
            params,
            movers,
            groupings,
            midpoints,
            midpoint_grouping,
            column_links,
            volume: Volume::new(model),
            surfaces: (0..model.subdivisions.len())
                .map(|l| Surface::new(model, l))
                .collect(),
            point_sets: {
                let l2 = &model.subdivisions[2].matrix;
                let n0 = model.subdivisions[0].n_points();
                let n1 = model.subdivisions[1].n_points();
                [
                    l2.first_rows(n0),
                    l2.first_rows(n1),
                    l2.clone(),
                    model.subdivisions[1].matrix.clone(),
                ]
                .into_iter()
                .map(|m| PointSet {
                    grouping: LinkGrouping::from_matrix(model, &m),
                    matrix: m,
                })
                .collect()
            },
            shape: None,
        }
    }

    /// A context that owns its model (see [`FitContext::with_model`]).
    pub fn owned(model: HandModel) -> FitContext<'static> {
        let topology = FitContext::new(&model).with_shaped_model(model.clone(), None);
        topology.with_shaped_model(model, None)
    }

    /// This context for the same hand with other dimensions (`HandModel::with_spec`): what
    /// depends on the lattice's topology only (groupings, surfaces, point sets) is copied,
    /// the volume rebuilt, and the shape derivatives rebuilt at `model`'s shape when they
    /// were enabled here (with the same base hand).
    pub fn with_model(&self, model: HandModel) -> FitContext<'static> {
        let shape = self
            .shape
            .as_ref()
            .map(|s| handclay_geometry::hand::shape::shape_between(&s.base, &model.spec));
        self.with_shaped_model(model, shape)
    }

    /// As [`FitContext::with_model`] for a model known to be `shape` relative to this
    /// context's base hand (the model of `shape::apply(base, shape)`).
    pub fn with_shaped_model(&self, model: HandModel, shape: Option<Shape>) -> FitContext<'static> {
        let volume = Volume::new(&model);
        let shape = match (&self.shape, shape) {
            (Some(s), Some(shape)) => {
                Some(ShapeContext::new(&model, &self.point_sets, &s.base, shape))
            }
            _ => None,
        };
        FitContext {
            model: Cow::Owned(model),
            params: self.params.clone(),
            movers: self.movers.clone(),
            groupings: self.groupings.clone(),
            midpoints: self.midpoints.clone(),
            midpoint_grouping: self.midpoint_grouping.clone(),
            column_links: self.column_links.clone(),
            volume,
            surfaces: self.surfaces.clone(),
            point_sets: self.point_sets.clone(),
            shape,
        }
    }

    /// Turns on the shape's derivatives: shapes are relative to `base` (the hand file a
    /// calibration starts from) and this model has shape `shape` relative to it.
    pub fn enable_shape(&mut self, base: &HandSpec, shape: Shape) {
        self.shape = Some(ShapeContext::new(
            &self.model,
            &self.point_sets,
            base,
            shape,
        ));
    }

    pub fn scratch(&self, pose: &HandPose, level: usize) -> Scratch {
        Scratch {
            posed: self.model.pose(pose, level),
            q_fine: Vec::new(),
            q_mid: Vec::new(),
            mid: Vec::new(),
            explained_by: Vec::new(),
            inside: PosedSet::default(),
            cover: PosedSet::default(),
            with_shape: false,
            shape_t: Vec::new(),
        }
    }

    /// Columns of an evaluation in `s`: the pose's, and the shape's when it is on.
    pub fn n_columns(&self, s: &Scratch) -> usize {
        self.params.n_cols()
            + if s.with_shape {
                crate::shape::SHAPE_COLUMNS
            } else {
                0
            }
    }

    /// Adds g · ∂p/∂shape of point i of set `which` to the shape's columns of `row` (nothing
    /// unless the evaluation in `s` differentiates by the shape).
    #[inline]
    pub fn shape_row(
        &self,
        which: Points,
        s: &Scratch,
        i: usize,
        g: &Vector3<f64>,
        row: &mut [f64],
    ) {
        if !s.with_shape {
            return;
        }
        if let Some(sh) = &self.shape {
            sh.add_row(
                which,
                self.points(which),
                &s.posed.skeleton,
                &s.shape_t,
                i,
                g,
                row,
                self.params.n_cols(),
            );
        }
    }

    /// Poses the skeleton and the control points only (the point sets are posed from them).
    pub fn pose_control(&self, pose: &HandPose, s: &mut Scratch) {
        s.posed.skeleton = self.model.skeleton.pose(&pose.dof);
        self.model
            .lattice
            .pose_into(&s.posed.skeleton, &mut s.posed.control);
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
