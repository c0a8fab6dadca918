//! The volumetric clay (`[clay] kind = "volume"`): the clay as a signed distance on a grid,
//! the hand's tools as distance primitives that cut it, and the volume a tool displaces put
//! back round the contact, so that pushing clay in makes it bulge out beside the tool as real
//! clay does and the volume stays what it was. Its surface is the grid's zero set (marching
//! tetrahedra, `tets`): closed, 2-manifold and free of self-intersection by construction, so
//! it cannot fold the way a pushed surface can; its detail is the grid's (1.25 mm by default),
//! not a lattice's.
//!
//! One step ([`VolumeClay::step`]): the wheel turns (the clay keeps its own frame; the tools are
//! carried into it), the tools sweep from the previous pose to this one in sub-steps
//! (`contact::substeps`), the tools' inside over the sweep is cut from the clay, the cut volume
//! — measured exactly on the surface's triangles, before and after — is added back as an
//! offset of the surface within `bulge_mm` of the swept tools, fading with the distance from
//! them, and never into them. What one step cannot put back (the offset is capped per
//! sub-step) is owed to the next. The distance is kept only `DEEP` cells into the clay (a
//! truncated distance: the surface is the same), so a step's work is the points near the
//! surface and the tools, not all the clay within their reach.

pub mod changed;
pub mod grid;
mod rows;
pub mod session;
pub mod tets;

use crate::contact::substeps;
use crate::tools::Primitive;
use crate::{ClayConfig, ClayError};
use changed::ChangedCells;
use grid::Grid;
use handclay_geometry::mesh::Point;
use nalgebra::{Rotation3, Vector3};
use rows::{row_range, Region, RowExtents};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
pub use tets::TriMesh;

/// `[sdf]` of the clay's config: the volumetric clay's grid and how it bulges.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SdfConfig {
    /// Grid spacing (mm): the finest detail the clay holds is about two of these.
    pub cell_mm: f64,
    /// Room round the clay's start for it to bulge into (mm).
    pub margin_mm: f64,
    /// The start cube's rounded edges (mm), near the surface clay's Catmull–Clark limit.
    pub edge_radius_mm: f64,
    /// How far from the tool the displaced clay comes out (mm).
    pub bulge_mm: f64,
    /// The most one sub-step offsets the surface (cells); the rest is owed to the next.
    pub max_offset_cells: f64,
}

impl Default for SdfConfig {
    fn default() -> Self {
        SdfConfig {
            cell_mm: 1.25,
            margin_mm: 24.0,
            edge_radius_mm: 6.0,
            bulge_mm: 10.0,
            max_offset_cells: 1.0,
        }
    }
}

impl SdfConfig {
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.cell_mm) && (0.25..=10.0).contains(&self.cell_mm)) {
            return Err("sdf.cell_mm: expected 0.25 to 10 mm".into());
        }
        if !(pos(self.margin_mm) && self.margin_mm >= 2.0 * self.cell_mm) {
            return Err("sdf.margin_mm: expected at least two cells".into());
        }
        if !(self.edge_radius_mm.is_finite() && self.edge_radius_mm >= 0.0) {
            return Err("sdf.edge_radius_mm: expected 0 or more mm".into());
        }
        if !(pos(self.bulge_mm) && self.bulge_mm >= 3.0 * self.cell_mm) {
            return Err("sdf.bulge_mm: expected at least three cells".into());
        }
        if !(pos(self.max_offset_cells) && self.max_offset_cells <= 4.0) {
            return Err("sdf.max_offset_cells: expected (0, 4]".into());
        }
        Ok(())
    }
}

/// The displaced clay comes out from this many cells off the tool.
const RING_GAP: f64 = 1.0;
/// How far towards its neighbours' mean a point within the reach of the tools moves after each
/// cut, and how often.
const SMOOTH_RATE: f32 = 0.5;
const SMOOTH_PASSES: usize = 1;
/// Volume owed, as a share of the clay's, past which the whole clay swells by it.
const OWED_SHARE: f64 = 0.01;
/// Secant steps of one swell at most.
const SWELL_ITERATIONS: usize = 4;
/// Distances to the tools are needed only this many cells or less outside the clay.
const NEAR: f64 = 3.0;
/// The clay's distance is kept only this many cells deep: deeper points read that depth (a
/// truncated distance). The surface is the same, and a step then touches only the points
/// near the surface or within this depth of a tool, not all the clay within the tools' reach.
const DEEP: f64 = 3.0;
/// Taken off a distance before it bounds the next points' (mm): far more than the rounding of
/// an f64 distance to f32 and of the bound's f32 steps along a row, so a point skipped by the
/// bound is never nearer than the one kept.
const BOUND_SLACK: f32 = 1e-3;

#[derive(Clone, Debug)]
pub struct VolumeClay {
    pub config: ClayConfig,
    /// The clay in its own frame (the wheel turns the frame, not the grid). Written only
    /// through `set` ([`VolumeClay::grid`] reads it): the fingerprint follows each write.
    grid: Grid,
    /// Σ over the grid's points of a hash of (index, value), kept as points change: the
    /// fingerprint without reading the 7 MB grid every step.
    sum: u64,
    /// Potter's wheel: degrees per step about the vertical axis through `wheel_axis`, and the
    /// angle turned so far.
    pub wheel_deg_per_step: f64,
    pub wheel_axis: [f64; 2],
    pub angle_deg: f64,
    /// Volume cut and not yet put back (mm³).
    pub owed_mm3: f64,
    pub start_volume: f64,
    /// Distances of a sub-step's region to its tools, and smoothed values (scratch).
    scratch: Vec<f32>,
    smoothed: Vec<(usize, f32)>,
    /// A step's cut points and their new values, its band within the tools' reach and their
    /// offset weights, and the cells they touch (scratch).
    cuts: Vec<(u32, f32)>,
    band: Vec<(u32, f32)>,
    changed: ChangedCells,
    /// The region's points given a distance this step (grid and region index; scratch).
    touched: Vec<(u32, u32)>,
    /// The grid rows' parts near the clay, for the step's walks before it writes (scratch).
    extents: RowExtents,
}

/// What one step did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct VolumeStepReport {
    pub substeps: usize,
    /// Primitive sub-steps that cut the clay.
    pub cuts: usize,
    /// Grid points the cuts changed.
    pub points_cut: usize,
    pub removed_mm3: f64,
    pub added_mm3: f64,
    pub owed_mm3: f64,
    /// What was owed swelled the whole clay this step (`OWED_SHARE`).
    pub swelled: bool,
}

impl VolumeClay {
    /// The start clay: the config's cube (rounded by `sdf.edge_radius_mm`) at its centre.
    pub fn new(config: ClayConfig) -> Result<Self, ClayError> {
        let s = &config.sdf;
        s.validate().map_err(ClayError::Volume)?;
        if config.lattice.shape != crate::config::LatticeShape::Cube {
            return Err(ClayError::Volume(
                "the volumetric clay starts as a cube (lattice.shape = \"cube\")".into(),
            ));
        }
        let c = Point::from(config.lattice.centre);
        let half = config.lattice.half_size;
        let r = s.edge_radius_mm.min(half);
        let e = Point::repeat(half + s.margin_mm);
        let grid = Grid::sample(c - e, c + e, s.cell_mm, |x| {
            let q = (x - c).abs() - Point::repeat(half - r);
            q.sup(&Point::zeros()).norm() + q.max().min(0.0) - r
        });
        let mut clay = VolumeClay::from_grid(config, grid, [c.x, c.y]);
        clay.start_volume = clay.volume();
        Ok(clay)
    }

    /// A clay of `grid` (its wheel at rest, nothing owed; `start_volume` left 0 for the caller),
    /// truncated at `DEEP` cells in (a session from before the truncation keeps its surface).
    pub(crate) fn from_grid(config: ClayConfig, mut grid: Grid, wheel_axis: [f64; 2]) -> Self {
        let deep = -(DEEP * grid.h) as f32;
        for v in &mut grid.phi {
            *v = v.max(deep);
        }
        let sum = grid_sum(&grid);
        let mut clay = VolumeClay {
            wheel_axis,
            config,
            grid,
            sum,
            wheel_deg_per_step: 0.0,
            angle_deg: 0.0,
            owed_mm3: 0.0,
            start_volume: 0.0,
            // Reserved up front: a first fault-in of fresh pages mid-step cost ~20 ms here.
            scratch: Vec::new(),
            smoothed: Vec::with_capacity(1 << 14),
            cuts: Vec::with_capacity(1 << 14),
            band: Vec::with_capacity(1 << 16),
            changed: ChangedCells::default(),
            touched: Vec::with_capacity(1 << 16),
            extents: RowExtents::default(),
        };
        clay.scratch.reserve(clay.grid.phi.len());
        clay
    }

    /// The lowest distance the clay keeps (`DEEP` cells in).
    #[inline]
    fn deepest(&self) -> f32 {
        -(DEEP * self.grid.h) as f32
    }

    /// The grid (its distances, in the clay's frame).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// A hash of the clay's state (its distances, turn and debt): two clays stepped the same
    /// way have the same one, so a replay checks itself against the live clay without its
    /// surface. Kept as a sum over the points as they change (reading the 7 MB grid every
    /// step cost ~1 ms and, on two cores, the other stages' caches); it tells equal from
    /// unequal, it is no defence against a forger.
    pub fn fingerprint(&self) -> u64 {
        let mut h = self.sum;
        for v in [self.angle_deg, self.owed_mm3] {
            h = mix(h ^ v.to_bits());
        }
        mix(h ^ self.grid.phi.len() as u64)
    }

    /// Writes one grid point, keeping the fingerprint's sum.
    #[inline]
    fn set(&mut self, g: usize, v: f32) {
        let old = self.grid.phi[g];
        self.sum = self
            .sum
            .wrapping_sub(point_hash(g, old))
            .wrapping_add(point_hash(g, v));
        self.grid.phi[g] = v;
    }

    /// The surface at every `stride`-th grid point (world frame): a preview for viewers, a
    /// stride of 2 has about a quarter of the full surface's triangles and still closed.
    pub fn preview_mesh(&self, stride: usize) -> TriMesh {
        let stride = stride.max(1);
        let g = &self.grid;
        let n = g.n.map(|n| (n - 1) / stride + 1);
        let mut phi = Vec::with_capacity(n[0] * n[1] * n[2]);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    phi.push(g.phi[g.index(i * stride, j * stride, k * stride)]);
                }
            }
        }
        let coarse = Grid {
            origin: g.origin,
            h: g.h * stride as f64,
            n,
            phi,
        };
        self.to_world(tets::extract(&coarse))
    }

    /// Enclosed volume of the surface (mm³), exact for the triangles exported.
    pub fn volume(&self) -> f64 {
        let top = self.grid.n.map(|n| n - 2);
        tets::cells_volume(&self.grid, [0; 3], top)
    }

    /// The surface in the world frame.
    pub fn mesh(&self) -> TriMesh {
        self.to_world(tets::extract(&self.grid))
    }

    /// A mesh in the clay's frame carried into the world's (the wheel's turn).
    fn to_world(&self, mut m: TriMesh) -> TriMesh {
        if self.angle_deg != 0.0 {
            let (rot, o) = self.frame();
            for p in &mut m.positions {
                *p = rot * (*p - o) + o;
            }
        }
        m
    }

    /// Turns the clay by `degrees` about its wheel's axis (counter-clockwise from above).
    pub fn turn(&mut self, degrees: f64) {
        self.angle_deg += degrees;
    }

    /// The clay frame's turn and a point on its axis.
    fn frame(&self) -> (Rotation3<f64>, Point) {
        let [x, y] = self.wheel_axis;
        (
            Rotation3::from_axis_angle(&Vector3::z_axis(), self.angle_deg.to_radians()),
            Point::new(x, y, 0.0),
        )
    }

    /// One step: the wheel turns, the tools move from `prev` to `cur` and cut the clay.
    pub fn step(
        &mut self,
        prev: &[Primitive],
        cur: &[Primitive],
    ) -> Result<VolumeStepReport, ClayError> {
        crate::clay::check_tools(prev, cur)?;
        // Into the clay's frame: the tools' previous pose in the frame before the turn.
        let into = |p: &Primitive, deg: f64| {
            if deg == 0.0 {
                *p
            } else {
                p.rotated_about_vertical(self.wheel_axis, -deg.to_radians())
            }
        };
        let before = self.angle_deg;
        self.angle_deg += self.wheel_deg_per_step;
        let prev: Vec<Primitive> = prev.iter().map(|p| into(p, before)).collect();
        let cur: Vec<Primitive> = cur.iter().map(|p| into(p, self.angle_deg)).collect();
        let lo = self.grid.origin;
        let hi = self
            .grid
            .point(self.grid.n[0] - 1, self.grid.n[1] - 1, self.grid.n[2] - 1);
        let reaches = |p: &Primitive| {
            let (a, b) = p.tight_bounds();
            (0..3).all(|i| a[i] <= hi[i] && lo[i] <= b[i])
        };
        let n = prev
            .iter()
            .zip(&cur)
            .filter(|(a, b)| reaches(a) || reaches(b))
            .map(|(a, b)| substeps(a, b))
            .max()
            .unwrap_or(0);
        let mut rep = VolumeStepReport {
            substeps: n,
            ..Default::default()
        };
        // The sub-steps' cuts are one: each caps the clay by its tools' distance, and caps
        // commute (max(max(φ, −d₁), −d₂) = max(φ, −min(d₁, d₂))). So the tools of every
        // sub-step that cuts go into one cut, and what it displaced is put back once, round the
        // swept tools.
        let mut tools = Vec::with_capacity(cur.len() * n);
        let mut extents = std::mem::take(&mut self.extents);
        extents.begin(&self.grid, (NEAR * self.grid.h) as f32);
        for s in 1..=n {
            let t = s as f64 / n as f64;
            let before = tools.len();
            tools.extend(
                prev.iter()
                    .zip(&cur)
                    .map(|(a, b)| a.lerp(b, t))
                    .filter(|p| reaches(p) && self.cuts_into(p, &mut extents)),
            );
            rep.cuts += (tools.len() > before) as usize;
        }
        if !tools.is_empty() {
            let substeps = rep.cuts;
            self.cut(&tools, substeps, &mut extents, &mut rep);
        }
        self.extents = extents;
        // A tool buried in the clay has no free face near it to push clay out of: what it
        // owes, past a share of the whole, swells the whole clay instead (incompressible).
        if self.owed_mm3.abs() > OWED_SHARE * self.start_volume {
            self.swell(&mut rep);
        }
        rep.owed_mm3 = self.owed_mm3;
        Ok(rep)
    }

    /// Offsets the whole surface by what is owed over its area (measured exactly after).
    fn swell(&mut self, rep: &mut VolumeStepReport) {
        let top = self.grid.n.map(|n| n - 2);
        let (mut v0, area) = tets::cells_volume_area(&self.grid, [0; 3], top, |_, _, _| 1.0);
        if area <= 0.0 {
            return;
        }
        // The area is an estimate: the offset that puts the owed volume back is found by
        // secant steps on what each offset put back, a few full passes (rare: a tool buried
        // deep in the clay for a while).
        let mut delta = self.owed_mm3 / area;
        for _ in 0..SWELL_ITERATIONS {
            self.offset_all(delta as f32);
            let v1 = self.volume();
            let added = v1 - v0;
            rep.added_mm3 += added;
            self.owed_mm3 -= added;
            v0 = v1;
            if self.owed_mm3.abs() <= 0.1 * OWED_SHARE * self.start_volume || added.abs() < 1e-9 {
                break;
            }
            delta *= (self.owed_mm3 / added).clamp(-4.0, 4.0);
        }
        rep.swelled = true;
    }

    /// Moves every point near the surface by `delta` times its gradient's length, so that the
    /// surface itself moves evenly by about `delta` (a plain offset of a field that is no
    /// longer a distance everywhere would move it unevenly and crease it).
    fn offset_all(&mut self, delta: f32) {
        let h = self.grid.h as f32;
        let deep = self.deepest();
        let [nx, ny, nz] = self.grid.n;
        let step = [1, nx, nx * ny];
        self.smoothed.clear();
        for k in 1..nz - 1 {
            for j in 1..ny - 1 {
                for i in 1..nx - 1 {
                    let g = self.grid.index(i, j, k);
                    let v = self.grid.phi[g];
                    // The band the surface can move through.
                    if v.abs() >= 2.0 * h + 2.0 * delta.abs() {
                        continue;
                    }
                    let grad = step
                        .iter()
                        .map(|&s| {
                            let d = (self.grid.phi[g + s] - self.grid.phi[g - s]) / (2.0 * h);
                            d * d
                        })
                        .sum::<f32>()
                        .sqrt();
                    self.smoothed.push((g, (v - delta * grad).max(deep)));
                }
            }
        }
        for k in 0..self.smoothed.len() {
            let (g, v) = self.smoothed[k];
            self.set(g, v);
        }
    }

    /// One Jacobi step of Laplacian smoothing on the points near the surface within the
    /// reach (`sdf.bulge_mm`) of the tools (`band`: those points and their offset weights): the
    /// crests where a tool's wall meets the clay's face, and the rims the displaced clay makes,
    /// are rounded as real clay's are, not left knife edges that fold the surface back.
    fn smooth_round(&mut self) {
        let h = self.grid.h as f32;
        let deep = self.deepest();
        let [nx, ny, _] = self.grid.n;
        let step = [1, nx, nx * ny];
        self.smoothed.clear();
        for &(g, _) in &self.band {
            let g = g as usize;
            let v = self.grid.phi[g];
            if v.abs() >= 2.0 * h {
                continue;
            }
            // Interior points only (`points_in` keeps the region off the border).
            let avg = step
                .iter()
                .map(|&s| self.grid.phi[g - s] + self.grid.phi[g + s])
                .sum::<f32>()
                / 6.0;
            self.smoothed
                .push((g, (v + SMOOTH_RATE * (avg - v)).max(deep)));
        }
        for k in 0..self.smoothed.len() {
            let (g, v) = self.smoothed[k];
            self.set(g, v);
        }
    }

    /// Whether some grid point inside the tool is clay (only clay points are tried: cutting
    /// air changes nothing).
    fn cuts_into(&self, tool: &Primitive, extents: &mut RowExtents) -> bool {
        let (lo, hi) = tool.tight_bounds();
        let Some(boxed) = self.grid.points_in(&lo, &hi) else {
            return false;
        };
        let dist = tool.distance_fn();
        let g = &self.grid;
        // Clay is never deeper than `DEEP` (the truncation): only points within it of the tool
        // can be deeper than their distance to it.
        let found = rows::walk(g, &dist, boxed, DEEP * g.h, extents, |j, k, i0, i1| {
            let row = &g.phi[g.index(i0, j, k)..=g.index(i1, j, k)];
            let cuts = (i0..=i1)
                .zip(row)
                .any(|(i, &v)| v < 0.0 && (v as f64) < -dist.at(&g.point(i, j, k)));
            if cuts {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        found.is_break()
    }

    /// The tools of a step's `substeps` sub-steps that cut into the clay: cut, then put the cut
    /// volume (and what was owed) back round them. The volume each part changes is measured
    /// over the cells its changed points touch ([`ChangedCells`]), not over the whole region.
    fn cut(
        &mut self,
        tools: &[Primitive],
        substeps: usize,
        extents: &mut RowExtents,
        rep: &mut VolumeStepReport,
    ) {
        let (mut tlo, mut thi) = tools[0].tight_bounds();
        for t in &tools[1..] {
            let (a, b) = t.tight_bounds();
            tlo = tlo.inf(&a);
            thi = thi.sup(&b);
        }
        let reach = self.config.sdf.bulge_mm;
        let h = self.grid.h;
        let grow = Point::repeat(reach + h);
        let Some((ra, rb)) = self.grid.points_in(&(tlo - grow), &(thi + grow)) else {
            return;
        };
        // Distances to the nearest tool over the region, each tool over its own box grown by
        // the reach; only where the surface is near (`NEAR` cells out, `DEEP` in: the offset
        // and the smoothing change nothing farther) or, for the cut, where the clay is within
        // `DEEP` of the tool (the distance is an upper bound of the true one, so such points
        // lie in the tool's box grown by `DEEP`); infinite elsewhere.
        let region = Region::new(ra, rb);
        self.scratch.clear();
        self.scratch.resize(region.len(), f32::INFINITY);
        self.touched.clear();
        let near = (NEAR * h) as f32;
        let deep_mm = DEEP * h;
        let deep = self.deepest();
        let shell_mm = reach.max(deep_mm);
        // A true distance changes by no more than a grid step from one point of a row to the
        // next: a point whose bound already reaches the nearest tool so far is not evaluated
        // (the poses of one tool over a step's sub-steps overlap).
        let step_mm = h as f32;
        let (g, scratch, touched) = (&self.grid, &mut self.scratch, &mut self.touched);
        for t in tools {
            let (lo, hi) = t.tight_bounds();
            let Some(boxed) = g.points_in(&(lo - grow), &(hi + grow)) else {
                continue;
            };
            let dist = t.distance_fn();
            let lipschitz = dist.is_lipschitz();
            // Each row's points that can be within the reach of the tool, and of those deeper
            // than `DEEP` only the ones within `DEEP` of it (the only deep points a cut changes).
            let _ = rows::walk(g, &dist, boxed, shell_mm, extents, |j, k, s0, s1| {
                let mut within_deep: Option<(usize, usize)> = None;
                let g0 = g.index(s0, j, k);
                let row = &g.phi[g0..=g.index(s1, j, k)];
                let m0 = region.at(s0, j, k);
                let out = &mut scratch[m0..m0 + row.len()];
                let mut bound = f32::NEG_INFINITY;
                for (((i, &v), o), di) in (s0..=s1).zip(row).zip(out).zip(0..) {
                    bound -= step_mm;
                    if v >= near || (lipschitz && bound >= *o) {
                        continue;
                    }
                    if v <= deep {
                        let (i0, i1) = *within_deep.get_or_insert_with(|| {
                            let p = g.point(0, j, k);
                            row_range(g, dist.row_span(p.y, p.z, deep_mm), s0, s1)
                        });
                        if !(i0..=i1).contains(&i) {
                            continue;
                        }
                    }
                    let d = dist.at(&g.point(i, j, k)) as f32;
                    bound = d - BOUND_SLACK;
                    if *o == f32::INFINITY {
                        touched.push(((g0 + di) as u32, (m0 + di) as u32));
                    }
                    if d < *o {
                        *o = d;
                    }
                }
                ControlFlow::Continue(())
            });
        }
        // The offset's weight: a ring round the tools, from `RING_GAP` cells off them to
        // `reach`, highest half-way (at the tool itself it would grow a thin collar up the
        // finger as it presses).
        let gap = RING_GAP * h;
        let weight = |d: f64| {
            if d <= gap || d >= reach {
                0.0
            } else {
                let u = (d - gap) / (reach - gap);
                let b = 4.0 * u * (1.0 - u);
                b * b
            }
        };
        // Over the points given a distance: those the cut changes (the clay's signed distance
        // capped by the tools', max(φ, −d), not only inside the tools: clay near a tool is no
        // deeper than its distance to it, which keeps the field a distance and the surface
        // free of creases), and the band within the reach that the offset and the smoothing
        // may change.
        self.cuts.clear();
        self.band.clear();
        let shell = reach as f32;
        for &(g, m) in &self.touched {
            let d = self.scratch[m as usize];
            let mut v = self.grid.phi[g as usize];
            let cap = (-d).max(deep);
            if v < cap {
                self.cuts.push((g, cap));
                v = cap;
            }
            if d > 0.0 && d < shell && v > deep {
                self.band.push((g, weight(d as f64) as f32));
            }
        }
        let mut changed = std::mem::take(&mut self.changed);
        changed.begin(&self.grid);
        for &(g, _) in &self.cuts {
            changed.add_point(&self.grid, g as usize);
        }
        let v0 = changed.volume(&self.grid);
        for k in 0..self.cuts.len() {
            let (g, v) = self.cuts[k];
            self.set(g as usize, v);
        }
        // The ring weight of a cell's lowest corner, for the area the offset will move.
        let (scratch, grid) = (&self.scratch, &self.grid);
        let ring = |c: usize| {
            let [i, j, k] = grid.coords(c);
            region
                .try_at(i, j, k)
                .map_or(0.0, |m| weight(scratch[m] as f64))
        };
        let (v1, cut_area) = changed.volume_area(grid, 0, ring);
        rep.points_cut += self.cuts.len();
        let removed = (v0 - v1).max(0.0);
        rep.removed_mm3 += removed;
        let need = removed + self.owed_mm3;
        if need <= 0.0 {
            self.owed_mm3 = need;
            self.changed = changed;
            return;
        }
        // What the offset and the smoothing change lies in the band: its cells join the cut's
        // (measured just now, after the cut), and only those not already taken are measured
        // before the offset. The area the offset will move comes from the same passes: a
        // cell's worth per crossing cell, weighted by its lowest corner's ring weight.
        let taken = changed.taken();
        for &(g, _) in &self.band {
            changed.add_point(grid, g as usize);
        }
        let (extra, band_area) = changed.volume_area(grid, taken, ring);
        let (before, area) = (v1 + extra, cut_area + band_area);
        if area <= 1e-9 {
            self.owed_mm3 = need;
            self.changed = changed;
            return;
        }
        // The offset is put back in as many rounds as sub-steps swept, each capped and each
        // followed by a smoothing round, as if each sub-step had put back its own: a fast
        // stroke puts back as much as a slow one, its crests as round.
        let rounds = substeps.max(1);
        let cap = self.config.sdf.max_offset_cells * h;
        let delta = (need / area / rounds as f64).min(cap) as f32;
        for _ in 0..rounds {
            for k in 0..self.band.len() {
                // Zero inside the tools: the offset never enters them.
                let (g, w) = self.band[k];
                if w > 0.0 {
                    let g = g as usize;
                    self.set(g, (self.grid.phi[g] - delta * w).max(deep));
                }
            }
            for _ in 0..SMOOTH_PASSES {
                self.smooth_round();
            }
        }
        let added = changed.volume(&self.grid) - before;
        self.changed = changed;
        rep.added_mm3 += added;
        self.owed_mm3 = need - added;
    }
}

/// splitmix64's finaliser.
#[inline]
fn mix(mut x: u64) -> u64 {
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

#[inline]
fn point_hash(g: usize, v: f32) -> u64 {
    mix(((g as u64) << 32) | v.to_bits() as u64)
}

fn grid_sum(grid: &Grid) -> u64 {
    grid.phi
        .iter()
        .enumerate()
        .fold(0u64, |s, (g, v)| s.wrapping_add(point_hash(g, *v)))
}
