//! Silhouette consistency in 2-D, in every view (htrack's model-to-data and data-to-model
//! terms, for several silhouettes):
//! - *inside*: every skin point must project into the silhouette — its residual is the signed
//!   distance map's value where it lands (mm at its depth);
//! - *cover*: every outline pixel of the silhouette must be covered by the skin's projection —
//!   an uncovered one's residual is its distance to the projected skin's outline, found among
//!   the outline edges of the posed surface (one triangle towards the camera, one away).
//!
//! At the true pose both vanish: the skin's rim projects onto the outline and the skin's
//! projection is the silhouette, whatever phantom volume the visual hull has. Both are exact
//! functions of the skin's points, so their derivatives come from the kinematic rows.

use crate::context::{FitContext, Points, Scratch};
use crate::silhouette::{Silhouettes, View};
use crate::solver::Accumulator;
use crate::surface::Surface;
use handclay_geometry::raster::signed_area;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

/// Term indices these residuals are reported under (see `objective::TERMS`).
pub const TERM_INSIDE: usize = 0;
pub const TERM_COVER: usize = 1;

#[derive(Clone, Copy, Debug)]
pub struct Weights {
    /// Weight of a skin point's distance outside a silhouette.
    pub inside: f64,
    /// Weight of an uncovered outline pixel's distance.
    pub cover: f64,
    /// Which outline spacing of `silhouette::OUTLINE_STEPS` to use (0 every pixel, 1 coarse).
    pub outline: usize,
    /// Pixels a residual may be for free (segmentation noise, rounding).
    pub slack_px: f64,
    /// At most this many residual rows of each kind per view (the rest are thinned evenly
    /// and the kept ones weigh for them).
    pub max_rows: usize,
    /// Covered outline pixels count too, with their (negative) distance inside the skin's
    /// projection: the residual is the signed distance between the outline and the projected
    /// skin's outline. The one-sided residuals all vanish at a perfect fit, and their rows
    /// with them, so without these the normal equations there know nothing (the shape's
    /// information, `shape::evidence`). Their share of Jᵀr is kept apart
    /// (`Normal::jtr_marked`): a covered pixel's nearest outline edge may be an inner one (a
    /// finger over the palm), which biases the signed gradient; the one-sided one is not.
    pub two_sided: bool,
    /// At most this many views, those whose silhouettes are largest (0: all): the shape's
    /// evidence needs a few views, not twenty, and its cost grows with them.
    pub max_views: usize,
}

/// Per view, what one evaluation found.
#[derive(Clone, Copy, Debug, Default)]
pub struct ViewStats {
    /// Skin points projecting into the image, and those outside the silhouette by > slack.
    pub points: usize,
    pub outside: usize,
    /// Outline samples, and those uncovered by > slack.
    pub outline: usize,
    pub uncovered: usize,
}

/// Outline edges of the projected skin, bucketed on a grid for nearest-edge queries.
#[derive(Default)]
struct EdgeGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: i32,
    ny: i32,
    start: Vec<u32>,
    items: Vec<u32>,
    counts: Vec<u32>,
}

impl EdgeGrid {
    fn build(&mut self, segs: &[[u32; 2]], proj: &[[f64; 3]], roi: (f64, f64, f64, f64)) {
        let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) = roi;
        for s in segs {
            for &k in s {
                let p = proj[k as usize];
                lo_x = lo_x.min(p[0]);
                lo_y = lo_y.min(p[1]);
                hi_x = hi_x.max(p[0]);
                hi_y = hi_y.max(p[1]);
            }
        }
        let ext = (hi_x - lo_x).max(hi_y - lo_y).max(1.0);
        self.cell = (ext / 32.0).max(8.0);
        self.x0 = lo_x;
        self.y0 = lo_y;
        self.nx = floor_i32((hi_x - lo_x) / self.cell) + 1;
        self.ny = floor_i32((hi_y - lo_y) / self.cell) + 1;
        let n = (self.nx * self.ny) as usize;
        self.counts.clear();
        self.counts.resize(n + 1, 0);
        let span = |g: &EdgeGrid, s: &[u32; 2]| {
            let (a, b) = (proj[s[0] as usize], proj[s[1] as usize]);
            let bx = |u: f64| floor_i32((u - g.x0) / g.cell).clamp(0, g.nx - 1);
            let by = |v: f64| floor_i32((v - g.y0) / g.cell).clamp(0, g.ny - 1);
            (
                bx(a[0].min(b[0])),
                bx(a[0].max(b[0])),
                by(a[1].min(b[1])),
                by(a[1].max(b[1])),
            )
        };
        for s in segs {
            let (x0, x1, y0, y1) = span(self, s);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    self.counts[(y * self.nx + x) as usize + 1] += 1;
                }
            }
        }
        self.start.clear();
        let mut acc = 0u32;
        for c in &self.counts {
            acc += c;
            self.start.push(acc);
        }
        self.items.clear();
        self.items.resize(acc as usize, 0);
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        for (i, s) in segs.iter().enumerate() {
            let (x0, x1, y0, y1) = span(self, s);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let b = (y * self.nx + x) as usize;
                    self.items[fill[b] as usize] = i as u32;
                    fill[b] += 1;
                }
            }
        }
    }

    /// The nearest segment to `p`: (distance, segment, parameter t along it).
    fn nearest(
        &self,
        p: &Vector2<f64>,
        segs: &[[u32; 2]],
        proj: &[[f64; 3]],
    ) -> Option<(f64, usize, f64)> {
        if self.items.is_empty() {
            return None;
        }
        let cx = floor_i32((p.x - self.x0) / self.cell).clamp(0, self.nx - 1);
        let cy = floor_i32((p.y - self.y0) / self.cell).clamp(0, self.ny - 1);
        let mut best: Option<(f64, usize, f64)> = None;
        let max_r = self.nx.max(self.ny);
        for r in 0..=max_r {
            if let Some((d, _, _)) = best {
                if d <= (r - 1).max(0) as f64 * self.cell {
                    break;
                }
            }
            for y in cy - r..=cy + r {
                if y < 0 || y >= self.ny {
                    continue;
                }
                let edge_row = y == cy - r || y == cy + r;
                let mut x = cx - r;
                while x <= cx + r {
                    if x >= 0 && x < self.nx {
                        let b = (y * self.nx + x) as usize;
                        for &si in &self.items[self.start[b] as usize..self.start[b + 1] as usize] {
                            let s = segs[si as usize];
                            let (a, c) = (proj[s[0] as usize], proj[s[1] as usize]);
                            let (a2, c2) = (Vector2::new(a[0], a[1]), Vector2::new(c[0], c[1]));
                            let ab = c2 - a2;
                            let t =
                                ((p - a2).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
                            let d = (p - (a2 + ab * t)).norm();
                            if best.is_none_or(|(bd, _, _)| d < bd) {
                                best = Some((d, si as usize, t));
                            }
                        }
                    }
                    // Inner rows of the ring: only its two end columns.
                    x += if edge_row || r == 0 {
                        1
                    } else {
                        (2 * r).max(1)
                    };
                }
            }
        }
        best
    }
}

/// The front-facing triangles of the projected skin, bucketed over a view's ROI: is a pixel
/// centre covered by the skin's projection? (The renderer's rule: inside or on a triangle.)
/// Only buckets holding outline pixels get triangles: only outline pixels ask.
#[derive(Default)]
struct TriangleGrid {
    x0: f64,
    y0: f64,
    nx: i32,
    ny: i32,
    start: Vec<u32>,
    items: Vec<u32>,
    counts: Vec<u32>,
    /// Per bucketed triangle: its index in the surface, its three edge functions (a, b, c)
    /// with a·x + b·y + c ≤ 0 inside, and its bucket span.
    tri: Vec<u32>,
    edges: Vec<[[f64; 3]; 3]>,
    spans: Vec<(i32, i32, i32, i32)>,
    /// Bucket coordinates of every projected vertex (once per vertex, not per triangle).
    vb: Vec<(i32, i32)>,
}

/// ⌊x⌋ for the finite values of image coordinates, without a libm call.
#[inline]
pub fn floor_i32(x: f64) -> i32 {
    let i = x as i32;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// The same buckets as the view's outline buckets, so that triangles go only where outline
/// pixels will ask about them.
const TRI_BUCKET: f64 = crate::silhouette::BUCKET_PX as f64;

/// The edge functions of a screen triangle: e(p) = (p1 − p0) × (p − p0) = a·x + b·y + c.
#[inline]
fn edge_functions(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> [[f64; 3]; 3] {
    let e = |p0: &[f64; 3], p1: &[f64; 3]| {
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        [-dy, dx, dy * p0[0] - dx * p0[1]]
    };
    [e(a, b), e(b, c), e(c, a)]
}

/// Whether p lies in (or on) the front-facing triangle with edge functions `e` (front-facing
/// triangles have negative signed area: every edge function ≤ 0 inside; branch-free).
#[inline]
fn in_triangle(e: &[[f64; 3]; 3], p: &Vector2<f64>) -> bool {
    let f = |k: usize| e[k][0] * p.x + e[k][1] * p.y + e[k][2];
    f(0).max(f(1)).max(f(2)) <= 0.0
}

impl TriangleGrid {
    fn build(&mut self, tris: &[[u32; 3]], front: &[bool], proj: &[[f64; 3]], view: &View) {
        let roi = &view.roi;
        self.x0 = roi.x0 as f64;
        self.y0 = roi.y0 as f64;
        self.nx = ((roi.w as f64 / TRI_BUCKET).ceil() as i32).max(1);
        self.ny = ((roi.h as f64 / TRI_BUCKET).ceil() as i32).max(1);
        let n = (self.nx * self.ny) as usize;
        self.counts.clear();
        self.counts.resize(n + 1, 0);
        self.tri.clear();
        self.edges.clear();
        self.spans.clear();
        let rows = &view.outline_rows;
        let (x0, y0) = (self.x0, self.y0);
        self.vb.clear();
        self.vb.extend(proj.iter().map(|p| {
            (
                floor_i32((p[0] - x0) * (1.0 / TRI_BUCKET)),
                floor_i32((p[1] - y0) * (1.0 / TRI_BUCKET)),
            )
        }));
        for (ti, (t, _)) in tris.iter().zip(front).enumerate().filter(|(_, (_, &f))| f) {
            let (va, vb, vc) = (
                self.vb[t[0] as usize],
                self.vb[t[1] as usize],
                self.vb[t[2] as usize],
            );
            let bx0 = va.0.min(vb.0).min(vc.0).max(0);
            let bx1 = va.0.max(vb.0).max(vc.0).min(self.nx - 1);
            let by0 = va.1.min(vb.1).min(vc.1).max(0);
            let by1 = va.1.max(vb.1).max(vc.1).min(self.ny - 1);
            if bx0 > bx1 || by0 > by1 {
                continue;
            }
            let (a, b, c) = (
                &proj[t[0] as usize],
                &proj[t[1] as usize],
                &proj[t[2] as usize],
            );
            let mut any = false;
            if !rows.is_empty() {
                // The span's bits in each row: one AND per row instead of a test per bucket.
                let span = (u64::MAX >> (63 - (bx1 - bx0) as u32)) << bx0;
                for by in by0..=by1 {
                    let mut m = rows[by as usize] & span;
                    any |= m != 0;
                    while m != 0 {
                        let bx = m.trailing_zeros() as i32;
                        m &= m - 1;
                        self.counts[(by * self.nx + bx) as usize + 1] += 1;
                    }
                }
            } else {
                for by in by0..=by1 {
                    for bx in bx0..=bx1 {
                        if view.bucket_has_outline(bx, by) {
                            self.counts[(by * self.nx + bx) as usize + 1] += 1;
                            any = true;
                        }
                    }
                }
            }
            if any {
                self.tri.push(ti as u32);
                self.edges.push(edge_functions(a, b, c));
                self.spans.push((bx0, bx1, by0, by1));
            }
        }
        self.start.clear();
        let mut acc = 0u32;
        for c in &self.counts {
            acc += c;
            self.start.push(acc);
        }
        self.items.clear();
        self.items.resize(acc as usize, 0);
        // `counts` becomes each bucket's fill position.
        self.counts.copy_from_slice(&self.start);
        for (i, &(bx0, bx1, by0, by1)) in self.spans.iter().enumerate() {
            for by in by0..=by1 {
                if !rows.is_empty() {
                    let span = (u64::MAX >> (63 - (bx1 - bx0) as u32)) << bx0;
                    let mut m = rows[by as usize] & span;
                    while m != 0 {
                        let bx = m.trailing_zeros() as i32;
                        m &= m - 1;
                        let b = (by * self.nx + bx) as usize;
                        self.items[self.counts[b] as usize] = i as u32;
                        self.counts[b] += 1;
                    }
                } else {
                    for bx in bx0..=bx1 {
                        if view.bucket_has_outline(bx, by) {
                            let b = (by * self.nx + bx) as usize;
                            self.items[self.counts[b] as usize] = i as u32;
                            self.counts[b] += 1;
                        }
                    }
                }
            }
        }
    }

    /// The triangle (index in the surface) covering image point `p`, if any.
    fn covering(&self, p: &Vector2<f64>) -> Option<u32> {
        let bx = floor_i32((p.x - self.x0) / TRI_BUCKET);
        let by = floor_i32((p.y - self.y0) / TRI_BUCKET);
        if bx < 0 || by < 0 || bx >= self.nx || by >= self.ny {
            return None;
        }
        let b = (by * self.nx + bx) as usize;
        self.items[self.start[b] as usize..self.start[b + 1] as usize]
            .iter()
            .find(|&&t| in_triangle(&self.edges[t as usize], p))
            .map(|&t| self.tri[t as usize])
    }
}

/// Reusable buffers of one view.
#[derive(Default)]
pub struct ViewScratch {
    /// (u, v, depth) of every skin point tested for being inside.
    points: Vec<[f64; 3]>,
    /// (u, v, depth) of every vertex of the skin whose projection covers the outline.
    proj: Vec<[f64; 3]>,
    front: Vec<bool>,
    triangles: TriangleGrid,
    /// Per outline sample (of the spacing last used), the triangle that covered it at the
    /// last evaluation: LM steps are small, so it usually still does.
    hints: Vec<u32>,
    hint_spacing: usize,
    /// Whether `triangles` holds this evaluation's triangles (built on the first miss).
    triangles_ready: bool,
    segs: Vec<[u32; 2]>,
    grid: EdgeGrid,
    outline_ready: bool,
    pub stats: ViewStats,
    /// This view's residuals of the last evaluation, and its derivative-row scratch.
    pub acc: Accumulator,
    row: Vec<f64>,
}

/// ∂(u, v)/∂x of a projection at a world point with homogeneous image h = P·x.
#[inline]
fn projection_rows(view: &View, h: &[f64; 3]) -> (Vector3<f64>, Vector3<f64>) {
    let p = &view.p;
    let (u, v, w) = (h[0] / h[2], h[1] / h[2], h[2]);
    let r0 = Vector3::new(p[(0, 0)], p[(0, 1)], p[(0, 2)]);
    let r1 = Vector3::new(p[(1, 0)], p[(1, 1)], p[(1, 2)]);
    let r2 = Vector3::new(p[(2, 0)], p[(2, 1)], p[(2, 2)]);
    ((r0 - r2 * u) / w, (r1 - r2 * v) / w)
}

/// Projects the posed skin into `view` and buckets the triangles facing it.
fn prepare(view: &View, surf: &Surface, s: &Scratch, vs: &mut ViewScratch) {
    let p = &view.p;
    let project = |x: &handclay_geometry::Point| {
        let h = p * x.push(1.0);
        [h.x / h.z, h.y / h.z, h.z]
    };
    vs.points.clear();
    vs.points.extend(s.inside.points.iter().map(project));
    vs.proj.clear();
    vs.proj.extend(s.cover.points.iter().map(project));
    vs.front.clear();
    vs.front.extend(surf.triangles.iter().map(|t| {
        let tri = [
            vs.proj[t[0] as usize],
            vs.proj[t[1] as usize],
            vs.proj[t[2] as usize],
        ];
        tri.iter().all(|q| q[2] > 1.0) && signed_area(&tri) < 0.0
    }));
    vs.triangles_ready = false;
    vs.segs.clear();
    vs.outline_ready = false;
}

/// Finds the projected skin's outline edges and buckets them (only when some outline pixel is
/// uncovered: near the answer, often none is).
fn prepare_outline(view: &View, surf: &Surface, vs: &mut ViewScratch) {
    let r = view.roi;
    vs.segs.clear();
    for e in &surf.edges {
        if vs.front[e[2] as usize] != vs.front[e[3] as usize] {
            vs.segs.push([e[0], e[1]]);
        }
    }
    vs.grid.build(
        &vs.segs,
        &vs.proj,
        (
            r.x0 as f64,
            r.y0 as f64,
            (r.x0 + r.w) as f64,
            (r.y0 + r.h) as f64,
        ),
    );
    vs.outline_ready = true;
}

/// Adds the consistency residuals of every view into that view's `vs[v].acc` (reset here;
/// the caller merges them in view order, so the sum is the same whatever the thread count).
/// The inside term tests the points `s.inside` (set `inside`), the cover term the projection
/// of the surface `s.cover` (set `cover`). Per-view statistics are left in `vs[v].stats`. The
/// views are evaluated in parallel on rayon's current pool when it has more than one thread.
#[allow(clippy::too_many_arguments)]
pub fn accumulate(
    ctx: &FitContext,
    inside: Points,
    cover: Points,
    s: &Scratch,
    sil: &Silhouettes,
    vs: &mut Vec<ViewScratch>,
    w: &Weights,
    jacobian: bool,
    n_terms: usize,
) {
    vs.resize_with(sil.views.len(), ViewScratch::default);
    let n = ctx.n_columns(s);
    let used = used_views(sil, w.max_views);
    let body = |(k, (view, vs)): (usize, (&View, &mut ViewScratch))| {
        vs.acc.reset(n, n_terms, jacobian);
        vs.row.resize(n, 0.0);
        if used.as_ref().is_none_or(|u| u[k]) {
            accumulate_view(ctx, inside, cover, s, view, vs, w, jacobian);
        } else {
            vs.stats = ViewStats::default();
        }
    };
    if sil.views.len() > 1 && rayon::current_num_threads() > 1 {
        sil.views
            .par_iter()
            .zip(vs.par_iter_mut())
            .enumerate()
            .for_each(body);
    } else {
        sil.views
            .iter()
            .zip(vs.iter_mut())
            .enumerate()
            .for_each(body);
    }
}

/// Which views an evaluation limited to `max` views reads: those with the largest
/// silhouettes (None: every view).
fn used_views(sil: &Silhouettes, max: usize) -> Option<Vec<bool>> {
    if max == 0 || sil.views.len() <= max {
        return None;
    }
    let mut order: Vec<usize> = (0..sil.views.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(sil.views[k].area));
    let mut used = vec![false; sil.views.len()];
    for &k in &order[..max] {
        used[k] = true;
    }
    Some(used)
}

/// One view's residuals (see [`accumulate`]).
#[allow(clippy::too_many_arguments)]
fn accumulate_view(
    ctx: &FitContext,
    inside: Points,
    cover: Points,
    s: &Scratch,
    view: &View,
    vs: &mut ViewScratch,
    w: &Weights,
    jacobian: bool,
) {
    let surf = &ctx.surfaces[cover.topology()];
    let sk = &s.posed.skeleton;
    let mut row_buf = std::mem::take(&mut vs.row);
    let mut acc = std::mem::take(&mut vs.acc);
    let row = &mut row_buf[..];
    let mut add = |term: usize, r: f64, row: &[f64], marked: bool| {
        if marked {
            acc.add_marked(term, r, row)
        } else {
            acc.add(term, r, row)
        }
    };
    {
        prepare(view, surf, s, vs);
        let mut st = ViewStats::default();
        // Inside: skin points outside the silhouette.
        let n_pts = vs.points.len();
        let stride = n_pts.div_ceil(w.max_rows.max(1)).max(1);
        let thin = (stride as f64).sqrt();
        for i in (0..n_pts).step_by(stride) {
            let q = vs.points[i];
            let Some((d, g)) = view.distance(q[0], q[1]) else {
                continue;
            };
            st.points += 1;
            if d <= w.slack_px {
                continue;
            }
            st.outside += 1;
            let mm = q[2] / view.focal;
            let k = w.inside * thin;
            if jacobian {
                row.iter_mut().for_each(|x| *x = 0.0);
                let h = [q[0] * q[2], q[1] * q[2], q[2]];
                let (du, dv) = projection_rows(view, &h);
                let g3 = (du * g.x + dv * g.y) * (k * mm);
                ctx.set_row(inside, sk, &s.inside, i, &g3, row);
                ctx.shape_row(inside, s, i, &g3, row);
            }
            add(TERM_INSIDE, k * (d - w.slack_px) * mm, row, false);
        }
        // Cover: outline pixels outside the skin's projection.
        let samples = &view.outline[w.outline];
        if vs.hint_spacing != w.outline || vs.hints.len() != samples.len() {
            vs.hints.clear();
            vs.hints.resize(samples.len(), u32::MAX);
            vs.hint_spacing = w.outline;
        }
        let mut unc: Vec<usize> = Vec::new();
        let mut cov: Vec<usize> = Vec::new();
        for (k, c) in samples.iter().enumerate() {
            st.outline += 1;
            let h = vs.hints[k];
            if h != u32::MAX && vs.front[h as usize] {
                let t = surf.triangles[h as usize];
                let e = edge_functions(
                    &vs.proj[t[0] as usize],
                    &vs.proj[t[1] as usize],
                    &vs.proj[t[2] as usize],
                );
                if in_triangle(&e, c) {
                    if w.two_sided {
                        cov.push(k);
                    }
                    continue;
                }
            }
            if !vs.triangles_ready {
                vs.triangles
                    .build(&surf.triangles, &vs.front, &vs.proj, view);
                vs.triangles_ready = true;
            }
            match vs.triangles.covering(c) {
                Some(t) => {
                    vs.hints[k] = t;
                    if w.two_sided {
                        cov.push(k);
                    }
                }
                None => {
                    vs.hints[k] = u32::MAX;
                    unc.push(k);
                }
            }
        }
        if !unc.is_empty() || !cov.is_empty() {
            prepare_outline(view, surf, vs);
        }
        let n_unc = unc.len();
        let rows_unc = if w.two_sided {
            // One budget for both signs, shared in proportion.
            (w.max_rows * n_unc).div_ceil((n_unc + cov.len()).max(1))
        } else {
            w.max_rows
        };
        let stride = n_unc.div_ceil(rows_unc.max(1)).max(1);
        let stride_cov = cov
            .len()
            .div_ceil((w.max_rows - rows_unc.min(w.max_rows)).max(1))
            .max(1);
        let kept = unc.iter().step_by(stride).map(|&k| (k, 1.0, stride)).chain(
            cov.iter()
                .step_by(stride_cov)
                .map(|&k| (k, -1.0, stride_cov)),
        );
        for (k, sign, stride) in kept {
            let thin = (stride as f64).sqrt();
            let c = samples[k];
            let Some((d, si, t)) = vs.grid.nearest(&c, &vs.segs, &vs.proj) else {
                continue;
            };
            if sign > 0.0 {
                if d <= w.slack_px {
                    continue;
                }
                st.uncovered += stride;
            }
            let [a, b] = vs.segs[si];
            let (pa, pb) = (vs.proj[a as usize], vs.proj[b as usize]);
            let mm = (pa[2] * (1.0 - t) + pb[2] * t) / view.focal;
            let kw = w.cover * thin;
            if jacobian {
                row.iter_mut().for_each(|x| *x = 0.0);
                let q = Vector2::new(pa[0] + (pb[0] - pa[0]) * t, pa[1] + (pb[1] - pa[1]) * t);
                let n = (c - q) / d.max(1e-9);
                // The residual falls as the outline point q moves along n (a covered pixel's
                // negative residual rises).
                for (idx, pq, wt) in [(a, pa, 1.0 - t), (b, pb, t)] {
                    if wt <= 0.0 {
                        continue;
                    }
                    let h = [pq[0] * pq[2], pq[1] * pq[2], pq[2]];
                    let (du, dv) = projection_rows(view, &h);
                    let g3 = -(du * n.x + dv * n.y) * (kw * mm * wt * sign);
                    ctx.set_row(cover, sk, &s.cover, idx as usize, &g3, row);
                    ctx.shape_row(cover, s, idx as usize, &g3, row);
                }
            }
            let r = if sign > 0.0 { d - w.slack_px } else { -d };
            add(TERM_COVER, kw * r * mm, row, sign < 0.0);
        }
        vs.stats = st;
    }
    vs.row = row_buf;
    vs.acc = acc;
}
