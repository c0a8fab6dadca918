//! The carved voxel model as a [`VoxelField`], with its moments computed once per frame.

use crate::VoxelField;
use handclay_carve::{DistanceField, SiteQuery, VoxelModel};
use handclay_geometry::Point;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::sync::Mutex;

pub struct CarvedField<'a> {
    pub model: &'a VoxelModel,
    field: Option<&'a DistanceField>,
    moments: Option<(Point, Matrix3<f64>, usize)>,
    samples: Vec<Point>,
    /// Nearest sites by query cell, for this frame: a fit asks about the same few hundred cells
    /// dozens of times, and the exact search is the costly part of a query. (Points of one cell
    /// share its first answer: at most a cell off the exact nearest site.)
    outer_cache: Mutex<HashMap<[i64; 3], SiteQuery>>,
    inner_cache: Mutex<HashMap<[i64; 3], SiteQuery>>,
}

/// Spacing of the coverage samples (mm): finer costs time, coarser misses thin fingers.
pub const SAMPLE_SPACING_MM: f64 = 8.0;

impl<'a> CarvedField<'a> {
    /// `model` must have its distance field built (`VoxelModel::build_field`).
    pub fn new(model: &'a VoxelModel) -> Self {
        CarvedField {
            model,
            field: model.field(),
            moments: inner_moments(model),
            samples: inner_samples(model, SAMPLE_SPACING_MM),
            outer_cache: Mutex::new(HashMap::new()),
            inner_cache: Mutex::new(HashMap::new()),
        }
    }
}

/// Inner cells on a lattice of about `spacing` mm (every k-th finest cell in each axis).
fn inner_samples(model: &VoxelModel, spacing: f64) -> Vec<Point> {
    let cell = model.cell_size();
    let k = ((spacing / cell).round() as i64).max(1);
    let lo = model.lo.map(|v| v as i64);
    let d = model.dims.map(|v| v as i64);
    let mut out = Vec::new();
    // Start half a stride in so samples sit inside thin parts rather than on their edges.
    let first = |l: i64| l + (k / 2);
    let mut z = first(lo[2]);
    while z < lo[2] + d[2] {
        let mut y = first(lo[1]);
        while y < lo[1] + d[1] {
            let mut x = first(lo[0]);
            while x < lo[0] + d[0] {
                if model.cell_inner([x, y, z]) {
                    out.push(model.cell_min([x, y, z]) + Vector3::repeat(cell / 2.0));
                }
                x += k;
            }
            y += k;
        }
        z += k;
    }
    out
}

/// Volume-weighted centroid and covariance of the BLACK leaves.
fn inner_moments(model: &VoxelModel) -> Option<(Point, Matrix3<f64>, usize)> {
    let o = &model.octree;
    let cell = o.cell();
    let (mut w, mut s1, mut s2, mut n) = (0.0, Vector3::zeros(), Matrix3::zeros(), 0usize);
    for l in o.leaves.iter().filter(|l| l.is_black()) {
        let scale = (1u64 << (o.level - l.level)) as f64;
        let side = cell * scale;
        let c = Point::new(
            o.origin[0] + (l.x as f64 + 0.5) * side,
            o.origin[1] + (l.y as f64 + 0.5) * side,
            o.origin[2] + (l.z as f64 + 0.5) * side,
        );
        let v = side * side * side;
        w += v;
        s1 += c * v;
        // A cube's own second moment about its centre: side²/12 on the diagonal.
        s2 += (c * c.transpose() + Matrix3::identity() * (side * side / 12.0)) * v;
        n += (scale * scale * scale) as usize;
    }
    if w <= 0.0 {
        return None;
    }
    let mean = s1 / w;
    Some((mean, s2 / w - mean * mean.transpose(), n))
}

impl VoxelField for CarvedField<'_> {
    #[inline]
    fn outer(&self, p: &Point) -> (f64, Vector3<f64>) {
        let Some(field) = self.field else {
            return (f64::INFINITY, Vector3::zeros());
        };
        let c = self.model.cell_of(p);
        if self.model.cell_outer(c) {
            return (0.0, Vector3::zeros());
        }
        let q = *self
            .outer_cache
            .lock()
            .expect("cache lock")
            .entry(c)
            .or_insert_with(|| field.outer_site(self.model, p));
        match q {
            SiteQuery::Inside => (0.0, Vector3::zeros()),
            SiteQuery::At(s) => {
                let n = field.nearest_on(p, s);
                (n.distance, n.direction)
            }
            SiteQuery::Nothing => (f64::INFINITY, Vector3::zeros()),
        }
    }

    #[inline]
    fn inner(&self, p: &Point) -> (f64, Vector3<f64>) {
        let Some(field) = self.field else {
            return (0.0, Vector3::zeros());
        };
        let c = self.model.cell_of(p);
        if !self.model.cell_inner(c) {
            return (0.0, Vector3::zeros());
        }
        let q = *self
            .inner_cache
            .lock()
            .expect("cache lock")
            .entry(c)
            .or_insert_with(|| field.inner_site(self.model, p));
        match q {
            SiteQuery::At(s) => {
                let n = field.nearest_on(p, s);
                (n.distance, n.direction)
            }
            _ => (0.0, Vector3::zeros()),
        }
    }

    fn cell(&self) -> f64 {
        self.model.cell_size()
    }

    fn inner_centroid(&self) -> Option<(Point, usize)> {
        self.moments.map(|(c, _, n)| (c, n))
    }

    fn inner_covariance(&self) -> Option<Matrix3<f64>> {
        self.moments.map(|(_, c, _)| c)
    }

    fn inner_samples(&self) -> &[Point] {
        &self.samples
    }
}
