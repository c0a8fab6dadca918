//! Distances and directions to the voxel model: exact Euclidean distance transforms
//! (Felzenszwalb–Huttenlocher, separable) that record each cell's nearest site.
//!
//! - outer: over the outer model's bounding box plus a band; sites are the outer cells.
//!   Points beyond the band use the nearest site of the closest grid cell (still a true outer
//!   cell, so the direction points at the model; the distance is exact to that cell).
//! - inner: over the inner model's bounding box plus one cell; sites are the non-inner cells.
//!
//! To keep the build near a millisecond the transforms run on a coarser grid (`stride` finest
//! cells per field cell, chosen so the outer grid has at most [`FIELD_CELL_BUDGET`] cells; a
//! field cell is a site when any finest cell in it is). Queries are exact near the model: the
//! finest cells out to `EXACT_RADIUS` around the query's cell are searched first; only beyond
//! them the coarse field answers, with an error below one field cell. Distances are measured from the query
//! point to the site cell's box, so they vary continuously and are 0 in the model.

// Lane- and pixel-indexed loops are written out on purpose: they vectorise.
#![allow(clippy::needless_range_loop)]

use crate::grid::VoxelModel;
use handclay_geometry::Point;
use nalgebra::Vector3;

/// A distance (mm) and the unit direction that reduces it (zero when the distance is 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    pub distance: f64,
    pub direction: Vector3<f64>,
}

impl Nearest {
    const ZERO: Nearest = Nearest {
        distance: 0.0,
        direction: Vector3::new(0.0, 0.0, 0.0),
    };
}

/// A cell of a distance query's answer: `cell` in units of `stride` finest cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Site {
    pub cell: [i64; 3],
    pub stride: i64,
}

/// The answer to a nearest-site query.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SiteQuery {
    /// The point is in the model (outer query) or outside it (inner query): distance 0.
    Inside,
    At(Site),
    /// The model is empty.
    Nothing,
}

/// Queries search the finest cells exactly out to this many cells (Chebyshev) before falling
/// back to the coarse transform: fitting needs true directions a few cells out.
pub const EXACT_RADIUS: i64 = 5;

/// Largest outer transform grid (cells); the stride grows until the grid fits.
pub const FIELD_CELL_BUDGET: usize = 40_000;

/// Nearest-site grid.
#[derive(Clone, Debug, Default)]
struct SiteGrid {
    /// Finest cells per grid cell along each axis.
    stride: i64,
    /// Absolute cell (in grid cells, i.e. finest cell / stride) of index 0.
    lo: [i64; 3],
    dims: [usize; 3],
    /// Linear index (x fastest) of the nearest site per cell; u32::MAX when there is none.
    site: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl SiteGrid {
    /// Index of the grid cell holding finest cell `c`, clamped into the grid.
    #[inline]
    fn clamp_index(&self, c: [i64; 3]) -> usize {
        let c = c.map(|v| v.div_euclid(self.stride));
        let x = (c[0] - self.lo[0]).clamp(0, self.dims[0] as i64 - 1) as usize;
        let y = (c[1] - self.lo[1]).clamp(0, self.dims[1] as i64 - 1) as usize;
        let z = (c[2] - self.lo[2]).clamp(0, self.dims[2] as i64 - 1) as usize;
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    #[inline]
    fn abs_cell(&self, i: u32) -> [i64; 3] {
        let i = i as usize;
        let x = i % self.dims[0];
        let y = (i / self.dims[0]) % self.dims[1];
        let z = i / (self.dims[0] * self.dims[1]);
        [
            self.lo[0] + x as i64,
            self.lo[1] + y as i64,
            self.lo[2] + z as i64,
        ]
    }
}

/// Scratch buffers of the transform.
#[derive(Clone, Debug, Default)]
struct Scratch {
    f: Vec<f32>,
    sx: Vec<u16>,
    sy: Vec<u16>,
    sz: Vec<u16>,
    line_f: Vec<f32>,
    line_d: Vec<f32>,
    line_a: Vec<u16>,
    v: Vec<usize>,
    zb: Vec<f32>,
}

/// Distance field of a voxel model (rebuild after every carve).
#[derive(Clone, Debug, Default)]
pub struct DistanceField {
    /// Band (cells) around the outer model's bounding box covered exactly.
    pub band: u32,
    cell: f64,
    origin: [f64; 3],
    outer: SiteGrid,
    inner: SiteGrid,
    scratch: Scratch,
}

/// 1-D squared distance transform of `f` (INF = no site) with the argmin.
fn fh_line(f: &[f32], d: &mut [f32], arg: &mut [u16], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    let mut k = 0usize;
    for q in 0..n {
        if f[q] == f32::INFINITY {
            continue;
        }
        let fq = f[q] + (q * q) as f32;
        loop {
            if k == 0 {
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                k = 1;
                break;
            }
            let p = v[k - 1];
            let s = (fq - (f[p] + (p * p) as f32)) / (2 * (q - p)) as f32;
            if s <= z[k - 1] {
                k -= 1;
            } else {
                v[k] = q;
                z[k] = s;
                z[k + 1] = f32::INFINITY;
                k += 1;
                break;
            }
        }
    }
    if k == 0 {
        d.fill(f32::INFINITY);
        arg.fill(u16::MAX);
        return;
    }
    let mut j = 0;
    for q in 0..n {
        while z[j + 1] < q as f32 {
            j += 1;
        }
        let p = v[j];
        let dq = q as f32 - p as f32;
        d[q] = dq * dq + f[p];
        arg[q] = p as u16;
    }
}

/// Exact nearest-site transform over `dims` with sites where `is_site(x, y, z)`.
fn transform(dims: [usize; 3], sites: &[bool], s: &mut Scratch, site: &mut Vec<u32>) {
    let [nx, ny, nz] = dims;
    let n = nx * ny * nz;
    let at = |x: usize, y: usize, z: usize| (z * ny + y) * nx + x;
    s.f.clear();
    s.f.resize(n, f32::INFINITY);
    for b in [&mut s.sx, &mut s.sy, &mut s.sz] {
        b.clear();
        b.resize(n, u16::MAX);
    }
    let m = nx.max(ny).max(nz);
    s.line_f.resize(m, 0.0);
    s.line_d.resize(m, 0.0);
    s.line_a.resize(m, 0);
    s.v.resize(m, 0);
    s.zb.resize(m + 1, 0.0);
    // Pass 1, along x: distance to the nearest site in the row, by two sweeps.
    for z in 0..nz {
        for y in 0..ny {
            let r = at(0, y, z);
            let mut last: Option<usize> = None;
            for x in 0..nx {
                if sites[r + x] {
                    last = Some(x);
                }
                if let Some(p) = last {
                    s.f[r + x] = ((x - p) * (x - p)) as f32;
                    s.sx[r + x] = p as u16;
                }
            }
            let mut next: Option<usize> = None;
            for x in (0..nx).rev() {
                if s.f[r + x] == 0.0 {
                    next = Some(x);
                }
                if let Some(p) = next {
                    let d = ((p - x) * (p - x)) as f32;
                    if d < s.f[r + x] {
                        s.f[r + x] = d;
                        s.sx[r + x] = p as u16;
                    }
                }
            }
        }
    }
    // Pass 2, along y; pass 3, along z (each records the argmin coordinate).
    for (axis, len) in [(1usize, ny), (2usize, nz)] {
        let (o1, o2) = if axis == 1 { (nx, nz) } else { (nx, ny) };
        for b in 0..o2 {
            for a in 0..o1 {
                let idx = |t: usize| {
                    if axis == 1 {
                        at(a, t, b)
                    } else {
                        at(a, b, t)
                    }
                };
                let mut any = false;
                for t in 0..len {
                    let v = s.f[idx(t)];
                    s.line_f[t] = v;
                    any |= v != f32::INFINITY;
                }
                if !any {
                    continue;
                }
                fh_line(
                    &s.line_f[..len],
                    &mut s.line_d[..len],
                    &mut s.line_a[..len],
                    &mut s.v,
                    &mut s.zb,
                );
                for t in 0..len {
                    let i = idx(t);
                    s.f[i] = s.line_d[t];
                    if axis == 1 {
                        s.sy[i] = s.line_a[t];
                    } else {
                        s.sz[i] = s.line_a[t];
                    }
                }
            }
        }
    }
    // Resolve each cell's site: z from pass 3, then y at that z, then x at that (y, z).
    site.clear();
    site.resize(n, NONE);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let i = at(x, y, z);
                let zs = s.sz[i];
                if zs == u16::MAX {
                    continue;
                }
                let ys = s.sy[at(x, y, zs as usize)];
                if ys == u16::MAX {
                    continue;
                }
                let xs = s.sx[at(x, ys as usize, zs as usize)];
                if xs != u16::MAX {
                    site[i] = at(xs as usize, ys as usize, zs as usize) as u32;
                }
            }
        }
    }
}

impl DistanceField {
    /// Builds both fields; `band` cells around the outer model's box are exact.
    pub fn new(model: &VoxelModel, band: u32) -> Self {
        let mut f = DistanceField::default();
        f.rebuild(model, band);
        f
    }

    /// Rebuilds for a new model, reusing buffers.
    pub fn rebuild(&mut self, model: &VoxelModel, band: u32) {
        self.band = band;
        self.cell = model.cell_size();
        self.origin = model.octree.origin;
        self.outer.dims = [0; 3];
        self.inner.dims = [0; 3];
        if model.is_empty() {
            return;
        }
        let b = band as i64;
        let flo = model.lo.map(|v| v as i64 - b);
        let fhi = [0, 1, 2].map(|a| (model.lo[a] + model.dims[a]) as i64 + b);
        let mut stride = 1i64;
        let grid = |st: i64| {
            let lo = flo.map(|v| v.div_euclid(st));
            let hi = fhi.map(|v| (v + st - 1).div_euclid(st));
            (lo, [0, 1, 2].map(|a| (hi[a] - lo[a]) as usize))
        };
        while grid(stride).1.iter().product::<usize>() > FIELD_CELL_BUDGET && stride < 64 {
            stride *= 2;
        }
        let (lo, dims) = grid(stride);
        let lv = model.octree.level as u32;
        // Field cells touched by outer leaves, and inner (BLACK) finest cells per field cell.
        let n: usize = dims.iter().product();
        let mut occ = vec![false; n];
        for l in &model.octree.leaves {
            let sh = lv - l.level as u32;
            let c0 = [l.x as i64, l.y as i64, l.z as i64].map(|v| v << sh);
            let a = c0.map(|v| v.div_euclid(stride));
            let e = c0.map(|v| (v + (1 << sh) - 1).div_euclid(stride));
            for z in a[2]..=e[2] {
                for y in a[1]..=e[1] {
                    for x in a[0]..=e[0] {
                        let i = (((z - lo[2]) as usize * dims[1]) + (y - lo[1]) as usize) * dims[0]
                            + (x - lo[0]) as usize;
                        occ[i] = true;
                    }
                }
            }
        }
        self.outer = SiteGrid {
            stride,
            lo,
            dims,
            site: std::mem::take(&mut self.outer.site),
        };
        transform(dims, &occ, &mut self.scratch, &mut self.outer.site);
        // Inner: sites are field cells not wholly inner, over the inner box plus one cell.
        let (mut ilo, mut ihi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for l in model.octree.leaves.iter().filter(|l| l.is_black()) {
            let sh = lv - l.level as u32;
            for a in 0..3 {
                let c = [l.x, l.y, l.z][a] as i64;
                ilo[a] = ilo[a].min((c << sh).div_euclid(stride));
                ihi[a] = ihi[a].max((((c + 1) << sh) - 1).div_euclid(stride));
            }
        }
        if ilo[0] == i64::MAX {
            return;
        }
        let ilo = ilo.map(|v| v - 1);
        let idims = [0, 1, 2].map(|a| (ihi[a] + 2 - ilo[a]) as usize);
        let ni: usize = idims.iter().product();
        let mut count = vec![0u32; ni];
        for l in model.octree.leaves.iter().filter(|l| l.is_black()) {
            let sh = lv - l.level as u32;
            let c0 = [l.x as i64, l.y as i64, l.z as i64].map(|v| v << sh);
            let size = 1i64 << sh;
            let a = c0.map(|v| v.div_euclid(stride));
            let e = c0.map(|v| (v + size - 1).div_euclid(stride));
            for z in a[2]..=e[2] {
                for y in a[1]..=e[1] {
                    for x in a[0]..=e[0] {
                        // Finest cells of the leaf inside field cell (x, y, z).
                        let ov = |v: i64, ax: usize| {
                            let (f0, f1) = (v * stride, v * stride + stride);
                            (f1.min(c0[ax] + size) - f0.max(c0[ax])).max(0)
                        };
                        let k = (ov(x, 0) * ov(y, 1) * ov(z, 2)) as u32;
                        let i = (((z - ilo[2]) as usize * idims[1]) + (y - ilo[1]) as usize)
                            * idims[0]
                            + (x - ilo[0]) as usize;
                        count[i] += k;
                    }
                }
            }
        }
        let full = (stride * stride * stride) as u32;
        let sites: Vec<bool> = count.iter().map(|&c| c < full).collect();
        self.inner = SiteGrid {
            stride,
            lo: ilo,
            dims: idims,
            site: std::mem::take(&mut self.inner.site),
        };
        transform(idims, &sites, &mut self.scratch, &mut self.inner.site);
    }

    /// Finest cells per transform cell.
    pub fn stride(&self) -> i64 {
        self.outer.stride.max(1)
    }

    #[inline]
    fn cell_of(&self, p: &Point) -> [i64; 3] {
        let c = self.cell;
        [
            ((p.x - self.origin[0]) / c).floor() as i64,
            ((p.y - self.origin[1]) / c).floor() as i64,
            ((p.z - self.origin[2]) / c).floor() as i64,
        ]
    }

    /// From `p` to the closest point of the box of grid cell `c` (`stride` finest cells).
    #[inline]
    fn to_box(&self, p: &Point, c: [i64; 3], stride: i64) -> Nearest {
        let s = self.cell * stride as f64;
        let mut q = *p;
        for a in 0..3 {
            let lo = self.origin[a] + c[a] as f64 * s;
            q[a] = q[a].clamp(lo, lo + s);
        }
        let d = q - p;
        let n = d.norm();
        if n > 0.0 {
            Nearest {
                distance: n,
                direction: d / n,
            }
        } else {
            Nearest::ZERO
        }
    }

    /// The nearest (box distance) finest cell around `c` for which `pick` holds, searched shell
    /// by shell out to [`EXACT_RADIUS`] cells; None when there is none that close. Exact: a cell
    /// in shell r is at least (r − 1) cells away, so the search stops once the best beats that.
    #[inline]
    fn near(
        &self,
        p: &Point,
        c: [i64; 3],
        pick: impl Fn([i64; 3]) -> bool,
    ) -> Option<(Nearest, [i64; 3])> {
        let mut best: Option<(Nearest, [i64; 3])> = None;
        for r in 1..=EXACT_RADIUS {
            if let Some((b, _)) = best {
                if b.distance <= (r - 1) as f64 * self.cell {
                    break;
                }
            }
            for dz in -r..=r {
                for dy in -r..=r {
                    let edge = dz.abs() == r || dy.abs() == r;
                    let mut dx = -r;
                    while dx <= r {
                        let q = [c[0] + dx, c[1] + dy, c[2] + dz];
                        if pick(q) {
                            let n = self.to_box(p, q, 1);
                            if best.is_none_or(|(b, _)| n.distance < b.distance) {
                                best = Some((n, q));
                            }
                        }
                        // Inside the shell's faces only the two x ends belong to it.
                        dx += if edge || dx == r { 1 } else { 2 * r };
                    }
                }
            }
        }
        best
    }

    /// The outer cell nearest `p` (a finest cell, or a coarse field cell far from the model).
    #[inline]
    pub fn outer_site(&self, model: &VoxelModel, p: &Point) -> SiteQuery {
        if self.outer.dims[0] == 0 {
            return SiteQuery::Nothing;
        }
        let c = self.cell_of(p);
        if model.cell_outer(c) {
            return SiteQuery::Inside;
        }
        let s = self.outer.site[self.outer.clamp_index(c)];
        let coarse = (s != NONE).then(|| Site {
            cell: self.outer.abs_cell(s),
            stride: self.outer.stride,
        });
        // Far from the model the exact search would find nothing: skip it. The coarse box
        // distance is within a field cell's diagonal of the true one.
        if let Some(site) = coarse {
            let slack = self.outer.stride as f64 * self.cell * 1.8;
            if self.nearest_on(p, site).distance - slack > EXACT_RADIUS as f64 * self.cell {
                return SiteQuery::At(site);
            }
        }
        if let Some((_, q)) = self.near(p, c, |q| model.cell_outer(q)) {
            return SiteQuery::At(Site { cell: q, stride: 1 });
        }
        coarse.map_or(SiteQuery::Nothing, SiteQuery::At)
    }

    /// The non-inner cell nearest `p`, for a point inside the inner model.
    #[inline]
    pub fn inner_site(&self, model: &VoxelModel, p: &Point) -> SiteQuery {
        let c = self.cell_of(p);
        if self.inner.dims[0] == 0 || !model.cell_inner(c) {
            return SiteQuery::Inside; // outside the inner model: depth 0
        }
        if let Some((_, q)) = self.near(p, c, |q| !model.cell_inner(q)) {
            return SiteQuery::At(Site { cell: q, stride: 1 });
        }
        let s = self.inner.site[self.inner.clamp_index(c)];
        if s == NONE {
            return SiteQuery::Inside;
        }
        SiteQuery::At(Site {
            cell: self.inner.abs_cell(s),
            stride: self.inner.stride,
        })
    }

    /// Distance and direction from `p` to the box of `site`.
    #[inline]
    pub fn nearest_on(&self, p: &Point, site: Site) -> Nearest {
        self.to_box(p, site.cell, site.stride)
    }

    /// Distance from `p` to the outer model (0 inside it) and the unit direction towards it;
    /// None when the outer model is empty.
    #[inline]
    pub fn outer_distance(&self, model: &VoxelModel, p: &Point) -> Option<Nearest> {
        match self.outer_site(model, p) {
            SiteQuery::Inside => Some(Nearest::ZERO),
            SiteQuery::At(s) => Some(self.nearest_on(p, s)),
            SiteQuery::Nothing => None,
        }
    }

    /// How deep `p` lies inside the inner model (0 outside it) and the unit outward direction
    /// (towards the nearest non-inner cell).
    #[inline]
    pub fn inner_depth(&self, model: &VoxelModel, p: &Point) -> Nearest {
        match self.inner_site(model, p) {
            SiteQuery::At(s) => self.nearest_on(p, s),
            _ => Nearest::ZERO,
        }
    }

    /// Cells of the outer and inner transform grids.
    pub fn cells(&self) -> (usize, usize) {
        let v = |g: &SiteGrid| g.dims.iter().product::<usize>();
        (v(&self.outer), v(&self.inner))
    }
}
