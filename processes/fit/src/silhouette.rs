//! The observed silhouettes, prepared for fitting: per view the silhouette's pixels over its
//! bounding box (plus a margin), its outline pixels, and a bucket grid over them that answers
//! "how far is this image point outside the silhouette, and which way is back".
//!
//! Unlike the voxel model, a silhouette has no phantom volume (§5.3): every pixel in it is some
//! part of the hand, and every part of the hand projects into it. The fit's cost asks exactly
//! that of the model in 2-D, so its minimum is the true pose however fat the visual hull is.
//!
//! A point in an outside pixel is as far out as its distance to the nearest outline pixel's
//! centre less half a pixel (the outline runs between inside and outside centres); near
//! points get that exactly from the buckets around them, far ones (beyond `NEAR_RINGS` buckets)
//! from a distance transform of the bucket grid. Outside an image nothing is known (the hand
//! may leave a view). All of it costs a scan of the ROI per frame, not a full distance map.

use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use nalgebra::{Matrix3x4, Vector2};

/// Spacing (pixels) of the grid of silhouette samples a search counts as explained or not.
pub const GRID_STEP: i32 = 4;
/// Pixels of margin around the silhouette's box.
pub const MARGIN_PX: i32 = 24;
/// Side of a bucket of outline pixels (pixels).
pub const BUCKET_PX: i32 = 8;
pub use crate::distance_transform::squared_distance;

/// Rings of buckets searched for the exact nearest outline pixel.
pub const NEAR_RINGS: i32 = 3;
/// Spacing (pixels) of the outline samples: every outline pixel, one per 2×2 block, one per
/// 4×4 block.
pub const OUTLINE_STEPS: [u32; 3] = [1, 2, 4];

/// A rectangle of pixels: x0..x0+w, y0..y0+h.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Roi {
    pub x0: i32,
    pub y0: i32,
    pub w: i32,
    pub h: i32,
}

/// One camera's silhouette as the fit reads it.
#[derive(Clone, Debug)]
pub struct View {
    /// Projection scaled so that its third row gives depth in mm (`Camera::depth_p`).
    pub p: Matrix3x4<f64>,
    /// Focal length in pixels (mean of fx and fy): mm per pixel at depth z is z / focal.
    pub focal: f64,
    pub width: u32,
    pub height: u32,
    /// The silhouette's box plus the margin, clipped to the image (empty: nothing seen).
    pub roi: Roi,
    /// The silhouette reaches the image's edge: part of what it shows is out of the view.
    pub at_border: bool,
    /// Silhouette pixels in the ROI (1 inside).
    pub inside: Vec<u8>,
    /// Inside pixels in the whole image (known ones only, see `with_unknown`).
    pub area: usize,
    /// Per ROI pixel, 1 where inside but unknown (`with_unknown`); empty when all are known.
    pub unknown: Vec<u8>,
    /// Centres of the outline's pixels (inside, with a 4-neighbour outside in the image),
    /// at each spacing of `OUTLINE_STEPS` (image coordinates).
    pub outline: [Vec<Vector2<f64>>; 3],
    /// Silhouette pixel centres on a grid of `GRID_STEP` (image coordinates).
    pub grid: Vec<Vector2<f64>>,
    /// The grid as an image of `grid_w × grid_h` cells over the ROI: the sample's index, or
    /// u32::MAX where the cell's pixel is not in the silhouette.
    pub grid_w: i32,
    pub grid_h: i32,
    pub grid_index: Vec<u32>,
    /// Per grid cell, the distance (pixels) from its centre to the nearest cell in the
    /// silhouette: a coarse distance map for searches.
    /// Built on first use (only searches ask).
    grid_far: std::sync::OnceLock<Vec<f32>>,
    /// Buckets of `BUCKET_PX` over the ROI: outline pixels (indices into `outline[0]`) in CSR.
    nbx: i32,
    nby: i32,
    bucket_start: Vec<u32>,
    bucket_items: Vec<u32>,
    /// Per bucket, the distance (pixels) from its centre to the nearest bucket holding outline.
    bucket_far: Vec<f32>,
    /// Per bucket row, bit bx set when bucket (bx, by) holds outline pixels (rows of at most
    /// 64 buckets; empty when the ROI is wider).
    pub outline_rows: Vec<u64>,
}

#[derive(Clone, Debug, Default)]
pub struct Silhouettes {
    pub views: Vec<View>,
}

/// A silhouette given as its bounding box and the box's pixels (row-major, non-zero inside):
/// what the rig's carve process sends to fit.
#[derive(Clone, Copy, Debug)]
pub struct Crop<'a> {
    pub width: u32,
    pub height: u32,
    /// (x0, y0, x1, y1) inclusive; None when nothing is seen.
    pub bounds: Option<(u32, u32, u32, u32)>,
    pub pixels: &'a [u8],
}

impl<'a> Crop<'a> {
    /// The crop of a whole mask (its pixels are read in place).
    pub fn of_mask(mask: &'a Mask) -> Self {
        Crop {
            width: mask.width,
            height: mask.height,
            bounds: mask.bounds(),
            pixels: &mask.data,
        }
    }

    /// The pixels of row y (inside the bounds) from the bounds' x0 to x1.
    #[inline]
    fn row(&self, y: u32, whole: bool) -> &[u8] {
        let (x0, y0, x1, _) = self.bounds.expect("rows only within bounds");
        let bw = (x1 - x0 + 1) as usize;
        let start = if whole {
            (y * self.width + x0) as usize
        } else {
            (y - y0) as usize * bw
        };
        &self.pixels[start..start + bw]
    }

    /// Whether the crop holds the whole image (a mask) rather than the box.
    fn whole(&self) -> bool {
        self.pixels.len() == (self.width * self.height) as usize
    }
}

impl View {
    pub fn new(cam: &Camera, mask: &Mask) -> Self {
        Self::from_crop(cam, &Crop::of_mask(mask))
    }

    pub fn from_crop(cam: &Camera, crop: &Crop) -> Self {
        Self::build(cam, crop, None)
    }

    /// A silhouette with a region of unknown pixels (`whole` minus `known`: e.g. what the
    /// forearm cut removed, arm or hand alike): a hand point may lie anywhere in `whole`, but
    /// only `known`'s own outline and pixels must be covered — the unknown region is treated
    /// as an image edge is. `whole` and `known` are the camera's full-size masks.
    pub fn with_unknown(cam: &Camera, whole: &Mask, known: &Mask) -> Self {
        Self::build(cam, &Crop::of_mask(whole), Some(known))
    }

    /// The silhouette as a full-size mask, unknown pixels included (what it was before a
    /// forearm cut marked them).
    pub fn whole_mask(&self) -> Mask {
        let mut whole = Mask::new(self.width, self.height);
        let rw = self.roi.w as usize;
        for (y, row) in self.inside.chunks(rw.max(1)).enumerate() {
            let at = (y + self.roi.y0 as usize) * self.width as usize + self.roi.x0 as usize;
            for (d, &v) in whole.data[at..at + rw].iter_mut().zip(row) {
                *d = if v != 0 { 255 } else { 0 };
            }
        }
        whole
    }

    fn build(cam: &Camera, crop: &Crop, known: Option<&Mask>) -> Self {
        let focal = cam
            .decompose()
            .map(|d| 0.5 * (d.k[(0, 0)] + d.k[(1, 1)]))
            .unwrap_or(500.0);
        Self::build_at(cam.depth_p(), focal, crop, known)
    }

    fn build_at(p: Matrix3x4<f64>, focal: f64, crop: &Crop, known: Option<&Mask>) -> Self {
        let is_known = |x: i32, y: i32| {
            known.is_none_or(|k| {
                let i = y as usize * k.width as usize + x as usize;
                k.data.get(i).is_some_and(|&v| v != 0)
            })
        };
        let (w, h) = (crop.width as i32, crop.height as i32);
        let bounds = crop.bounds;
        let whole = crop.whole();
        let roi = match bounds {
            Some((x0, y0, x1, y1)) => {
                let (a, b) = (
                    (x0 as i32 - MARGIN_PX).max(0),
                    (y0 as i32 - MARGIN_PX).max(0),
                );
                let (c, d) = (
                    (x1 as i32 + 1 + MARGIN_PX).min(w),
                    (y1 as i32 + 1 + MARGIN_PX).min(h),
                );
                Roi {
                    x0: a,
                    y0: b,
                    w: c - a,
                    h: d - b,
                }
            }
            None => Roi::default(),
        };
        let (rw, rh) = (roi.w as usize, roi.h as usize);
        let mut inside = vec![0u8; rw * rh];
        let mut area = 0usize;
        if let Some((x0, y0, x1, y1)) = bounds {
            let bw = (x1 - x0 + 1) as usize;
            for y in y0..=y1 {
                let row = (y as i32 - roi.y0) as usize * rw + (x0 as i32 - roi.x0) as usize;
                let src = crop.row(y, whole);
                for (i, (d, &s)) in inside[row..row + bw].iter_mut().zip(src).enumerate() {
                    *d = (s != 0) as u8;
                    area += (*d != 0 && is_known(x0 as i32 + i as i32, y as i32)) as usize;
                }
            }
        }
        let mut unknown = Vec::new();
        if known.is_some() {
            unknown = vec![0u8; rw * rh];
            for (i, u) in unknown.iter_mut().enumerate() {
                let (x, y) = ((i % rw) as i32 + roi.x0, (i / rw) as i32 + roi.y0);
                *u = (inside[i] != 0 && !is_known(x, y)) as u8;
            }
        }
        // Outline pixels: inside, with a 4-neighbour outside. Neighbours beyond the ROI count
        // as inside: at an image edge nothing is known there, and elsewhere the ROI's margin
        // is background anyway.
        let mut outline = [Vec::new(), Vec::new(), Vec::new()];
        let mut taken: [Vec<bool>; 2] = [Vec::new(), Vec::new()];
        let blocks: Vec<(i32, i32)> = OUTLINE_STEPS[1..]
            .iter()
            .map(|&s| {
                let s = s as i32;
                let bw = (roi.w + s - 1) / s;
                (s, bw)
            })
            .collect();
        for (k, &(s, bw)) in blocks.iter().enumerate() {
            taken[k] = vec![false; (bw * ((roi.h + s - 1) / s)).max(0) as usize];
        }
        let mut edge = vec![0u8; rw];
        for y in 0..rh {
            outline_row(&inside, rw, rh, y, &mut edge);
            for x in set_bytes(&edge) {
                let (ix, iy) = (x as i32 + roi.x0, y as i32 + roi.y0);
                if !is_known(ix, iy) {
                    continue;
                }
                let c = Vector2::new(ix as f64 + 0.5, iy as f64 + 0.5);
                outline[0].push(c);
                for (k, &(s, bw)) in blocks.iter().enumerate() {
                    let b = ((y as i32 / s) * bw + x as i32 / s) as usize;
                    if !taken[k][b] {
                        taken[k][b] = true;
                        outline[k + 1].push(c);
                    }
                }
            }
        }
        let mut grid = Vec::new();
        let off = GRID_STEP / 2;
        let grid_w = ((roi.w - off).max(0) + GRID_STEP - 1) / GRID_STEP;
        let grid_h = ((roi.h - off).max(0) + GRID_STEP - 1) / GRID_STEP;
        let mut grid_index = vec![u32::MAX; (grid_w * grid_h).max(0) as usize];
        for gy in 0..grid_h {
            for gx in 0..grid_w {
                let (x, y) = (off + gx * GRID_STEP, off + gy * GRID_STEP);
                if inside[(y * roi.w + x) as usize] != 0 && is_known(x + roi.x0, y + roi.y0) {
                    grid_index[(gy * grid_w + gx) as usize] = grid.len() as u32;
                    grid.push(Vector2::new(
                        (x + roi.x0) as f64 + 0.5,
                        (y + roi.y0) as f64 + 0.5,
                    ));
                }
            }
        }
        // Outline pixels by bucket.
        let (nbx, nby) = (
            (roi.w + BUCKET_PX - 1) / BUCKET_PX,
            (roi.h + BUCKET_PX - 1) / BUCKET_PX,
        );
        let nb = (nbx * nby).max(0) as usize;
        let bucket = |c: &Vector2<f64>| {
            let bx = (c.x as i32 - roi.x0) / BUCKET_PX;
            let by = (c.y as i32 - roi.y0) / BUCKET_PX;
            (by * nbx + bx) as usize
        };
        let mut counts = vec![0u32; nb + 1];
        for c in &outline[0] {
            counts[bucket(c) + 1] += 1;
        }
        let mut bucket_start = Vec::with_capacity(nb + 1);
        let mut acc = 0;
        for c in &counts {
            acc += c;
            bucket_start.push(acc);
        }
        let mut fill = bucket_start.clone();
        let mut bucket_items = vec![0u32; acc as usize];
        for (i, c) in outline[0].iter().enumerate() {
            let b = bucket(c);
            bucket_items[fill[b] as usize] = i as u32;
            fill[b] += 1;
        }
        let occupied: Vec<u8> = (0..nb)
            .map(|b| (bucket_start[b + 1] > bucket_start[b]) as u8)
            .collect();
        let bucket_far = squared_distance(&occupied, nbx.max(0) as usize, nby.max(0) as usize, 1)
            .into_iter()
            .map(|d| d.sqrt() * BUCKET_PX as f32)
            .collect();
        let outline_rows = if nbx <= 64 {
            (0..nby.max(0))
                .map(|by| {
                    (0..nbx).fold(0u64, |m, bx| {
                        let b = (by * nbx + bx) as usize;
                        m | ((bucket_start[b + 1] > bucket_start[b]) as u64) << bx
                    })
                })
                .collect()
        } else {
            Vec::new()
        };
        // Known silhouette pixels on the image's edge (a forearm carve marked unknown does
        // not count: the hand it left is what the fit explains).
        let at_border = bounds.is_some_and(|(x0, y0, x1, y1)| {
            let edge = |x: i32, y: i32| {
                let i = ((y - roi.y0) * roi.w + (x - roi.x0)) as usize;
                inside[i] != 0 && unknown.get(i).is_none_or(|&u| u == 0)
            };
            let (x0, y0, x1, y1) = (x0 as i32, y0 as i32, x1 as i32, y1 as i32);
            (x0 == 0 && (y0..=y1).any(|y| edge(0, y)))
                || (x1 >= w - 1 && (y0..=y1).any(|y| edge(w - 1, y)))
                || (y0 == 0 && (x0..=x1).any(|x| edge(x, 0)))
                || (y1 >= h - 1 && (x0..=x1).any(|x| edge(x, h - 1)))
        });
        View {
            p,
            focal,
            width: crop.width,
            height: crop.height,
            roi,
            at_border,
            inside,
            area,
            unknown,
            outline,
            grid,
            grid_w,
            grid_h,
            grid_index,
            grid_far: std::sync::OnceLock::new(),
            nbx,
            nby,
            bucket_start,
            bucket_items,
            bucket_far,
            outline_rows,
        }
    }

    /// The nearest outline pixel centre to `p` within `NEAR_RINGS` rings of buckets around
    /// bucket (bx, by): (distance, centre).
    fn nearest_outline(&self, p: &Vector2<f64>, bx: i32, by: i32) -> Option<(f64, Vector2<f64>)> {
        let mut best: Option<(f64, Vector2<f64>)> = None;
        for r in 0..=NEAR_RINGS {
            if let Some((d, _)) = best {
                if d <= ((r - 1).max(0) * BUCKET_PX) as f64 {
                    break;
                }
            }
            for y in by - r..=by + r {
                if y < 0 || y >= self.nby {
                    continue;
                }
                let full = y == by - r || y == by + r;
                let mut x = bx - r;
                while x <= bx + r {
                    if x >= 0 && x < self.nbx {
                        let b = (y * self.nbx + x) as usize;
                        let items = &self.bucket_items
                            [self.bucket_start[b] as usize..self.bucket_start[b + 1] as usize];
                        for &i in items {
                            let c = self.outline[0][i as usize];
                            let d = (p - c).norm_squared();
                            if best.is_none_or(|(bd, _)| d < bd * bd) {
                                best = Some((d.sqrt(), c));
                            }
                        }
                    }
                    x += if full || r == 0 { 1 } else { 2 * r };
                }
            }
        }
        best
    }

    /// Whether bucket (bx, by) of the ROI (side `BUCKET_PX`, from the ROI's corner) holds
    /// outline pixels.
    #[inline]
    pub fn bucket_has_outline(&self, bx: i32, by: i32) -> bool {
        if bx < 0 || by < 0 || bx >= self.nbx || by >= self.nby {
            return false;
        }
        let b = (by * self.nbx + bx) as usize;
        self.bucket_start[b + 1] > self.bucket_start[b]
    }

    /// A coarse version of [`View::distance`] for searches: 0 in the silhouette, else the
    /// grid's distance map (within a grid step or two); None outside the image.
    #[inline]
    pub fn rough_distance(&self, u: f64, v: f64) -> Option<f64> {
        if !self.in_image(u, v) {
            return None;
        }
        if self.grid_w < 1 || self.grid_h < 1 || self.grid.is_empty() {
            return self.distance(u, v).map(|d| d.0);
        }
        if self.inside_px(u as i32, v as i32) {
            return Some(0.0);
        }
        let off = (GRID_STEP / 2) as f64 + 0.5;
        let s = GRID_STEP as f64;
        let fx = (u - self.roi.x0 as f64 - off) / s;
        let fy = (v - self.roi.y0 as f64 - off) / s;
        let cx = fx.clamp(0.0, (self.grid_w - 1) as f64);
        let cy = fy.clamp(0.0, (self.grid_h - 1) as f64);
        let (ix, iy) = (cx as i32, cy as i32);
        let (jx, jy) = ((ix + 1).min(self.grid_w - 1), (iy + 1).min(self.grid_h - 1));
        let (tx, ty) = (cx - ix as f64, cy - iy as f64);
        let far = self.grid_far.get_or_init(|| {
            let occupied: Vec<u8> = self
                .grid_index
                .iter()
                .map(|&k| (k != u32::MAX) as u8)
                .collect();
            squared_distance(&occupied, self.grid_w as usize, self.grid_h as usize, 1)
                .into_iter()
                .map(|d| d.min(1e12).sqrt() * GRID_STEP as f32)
                .collect()
        });
        let at = |i: i32, j: i32| far[(j * self.grid_w + i) as usize] as f64;
        let val = (at(ix, iy) * (1.0 - tx) + at(jx, iy) * tx) * (1.0 - ty)
            + (at(ix, jy) * (1.0 - tx) + at(jx, jy) * tx) * ty;
        let beyond = ((fx - cx).powi(2) + (fy - cy).powi(2)).sqrt() * s;
        Some(val + beyond)
    }

    /// The grid's first sample centre (relative to the image) and its step, in pixels.
    #[inline]
    pub fn grid_geometry(&self) -> ((f64, f64), f64) {
        let off = (GRID_STEP / 2) as f64 + 0.5;
        (
            (self.roi.x0 as f64 + off, self.roi.y0 as f64 + off),
            GRID_STEP as f64,
        )
    }

    /// Sets `bits[offset + k]` for the samples k of grid row gy whose centres lie in
    /// [lo, hi] (limited to cells gx0..=gx1).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn set_row_bits(
        &self,
        gy: i32,
        lo: f64,
        hi: f64,
        gx0: i32,
        gx1: i32,
        offset: usize,
        bits: &mut crate::samples::Bits,
    ) {
        if lo > hi {
            return;
        }
        let (off, step) = self.grid_geometry();
        let a = (((lo - off.0) / step).ceil() as i32).max(gx0);
        let b = (((hi - off.0) / step).floor() as i32).min(gx1);
        let row = &self.grid_index[(gy * self.grid_w) as usize..((gy + 1) * self.grid_w) as usize];
        for gx in a..=b {
            let k = row[gx as usize];
            if k != u32::MAX {
                bits.set(offset + k as usize);
            }
        }
    }

    /// The grid cells (gx0..=gx1, gy0..=gy1) whose samples may lie in the image box
    /// [x0, x1] × [y0, y1]; None when it misses the grid.
    pub fn grid_cells(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> Option<(i32, i32, i32, i32)> {
        let off = (GRID_STEP / 2) as f64 + 0.5;
        let s = GRID_STEP as f64;
        let c = |v: f64, o: i32| (v - o as f64 - off) / s;
        let gx0 = (c(x0, self.roi.x0).ceil() as i32).max(0);
        let gy0 = (c(y0, self.roi.y0).ceil() as i32).max(0);
        let gx1 = (c(x1, self.roi.x0).floor() as i32).min(self.grid_w - 1);
        let gy1 = (c(y1, self.roi.y0).floor() as i32).min(self.grid_h - 1);
        (gx0 <= gx1 && gy0 <= gy1).then_some((gx0, gx1, gy0, gy1))
    }

    /// Is (u, v) inside the image?
    #[inline]
    pub fn in_image(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64
    }

    /// How far image point (u, v) lies outside the silhouette (pixels, 0 inside) and the unit
    /// direction in which that distance grows; None outside the image, where nothing is known.
    #[inline]
    pub fn distance(&self, u: f64, v: f64) -> Option<(f64, Vector2<f64>)> {
        if !self.in_image(u, v) {
            return None;
        }
        let r = &self.roi;
        if r.w < 1 || r.h < 1 || self.outline[0].is_empty() {
            // Nothing seen in this view: every point of the hand in its image is wrong; the
            // way out is the nearest image edge.
            let d = [u, v, self.width as f64 - u, self.height as f64 - v];
            let (k, m) = d
                .iter()
                .enumerate()
                .fold((0, f64::MAX), |b, (k, &x)| if x < b.1 { (k, x) } else { b });
            let g = [
                Vector2::new(-1.0, 0.0),
                Vector2::new(0.0, -1.0),
                Vector2::new(1.0, 0.0),
                Vector2::new(0.0, 1.0),
            ][k];
            return Some((m + MARGIN_PX as f64, -g));
        }
        // In the image, so non-negative: truncation is the floor.
        let (x, y) = (u as i32, v as i32);
        if self.inside_px(x, y) {
            return Some((0.0, Vector2::zeros()));
        }
        let p = Vector2::new(u, v);
        // The ROI point nearest p, and the way out to p beyond the ROI.
        let cx = u.clamp(r.x0 as f64, (r.x0 + r.w) as f64 - 1e-6);
        let cy = v.clamp(r.y0 as f64, (r.y0 + r.h) as f64 - 1e-6);
        let bx = ((cx as i32 - r.x0) / BUCKET_PX).min(self.nbx - 1);
        let by = ((cy as i32 - r.y0) / BUCKET_PX).min(self.nby - 1);
        if cx == u && cy == v {
            if let Some((d, c)) = self.nearest_outline(&p, bx, by) {
                let g = if d > 1e-9 {
                    (p - c) / d
                } else {
                    Vector2::zeros()
                };
                return Some(((d - 0.5).max(0.0), g));
            }
        }
        // Far: the bucket distance transform, bilinear between bucket centres.
        let fx = ((cx - r.x0 as f64) / BUCKET_PX as f64 - 0.5).clamp(0.0, (self.nbx - 1) as f64);
        let fy = ((cy - r.y0 as f64) / BUCKET_PX as f64 - 0.5).clamp(0.0, (self.nby - 1) as f64);
        let (ix, iy) = (fx.floor() as i32, fy.floor() as i32);
        let (jx, jy) = ((ix + 1).min(self.nbx - 1), (iy + 1).min(self.nby - 1));
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let at = |i: i32, j: i32| self.bucket_far[(j * self.nbx + i) as usize] as f64;
        let (a, b, c, d) = (at(ix, iy), at(jx, iy), at(ix, jy), at(jx, jy));
        let val = (a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + d * tx) * ty;
        let mut g = Vector2::new(
            (b - a) * (1.0 - ty) + (d - c) * ty,
            (c - a) * (1.0 - tx) + (d - b) * tx,
        );
        let out = Vector2::new(u - cx, v - cy);
        let n = out.norm();
        if n > 0.0 {
            g += out / n * BUCKET_PX as f64;
        }
        let gn = g.norm();
        let g = if gn > 1e-12 { g / gn } else { Vector2::zeros() };
        Some((val + n, g))
    }

    /// Is image pixel (x, y) in the silhouette and known (not in an unknown region)?
    #[inline]
    pub fn known_px(&self, x: i32, y: i32) -> bool {
        let r = &self.roi;
        self.inside_px(x, y)
            && (self.unknown.is_empty()
                || self.unknown[((y - r.y0) * r.w + x - r.x0) as usize] == 0)
    }

    /// Is image pixel (x, y) in the silhouette?
    #[inline]
    pub fn inside_px(&self, x: i32, y: i32) -> bool {
        let r = &self.roi;
        let (i, j) = (x - r.x0, y - r.y0);
        i >= 0 && j >= 0 && i < r.w && j < r.h && self.inside[(j * r.w + i) as usize] != 0
    }
}

impl Silhouettes {
    /// Prepares every view. `cameras` and `masks` pair up in order.
    pub fn new(cameras: &[Camera], masks: &[Mask]) -> Self {
        Silhouettes {
            views: cameras
                .iter()
                .zip(masks)
                .map(|(c, m)| View::new(c, m))
                .collect(),
        }
    }

    /// Silhouettes with unknown regions (`View::with_unknown`), paired in order.
    pub fn with_unknown(cameras: &[Camera], whole: &[Mask], known: &[Mask]) -> Self {
        Silhouettes {
            views: cameras
                .iter()
                .zip(whole.iter().zip(known))
                .map(|(c, (w, k))| View::with_unknown(c, w, k))
                .collect(),
        }
    }

    /// From crops (the rig's carve → fit hand-over), paired with `cameras` in order.
    pub fn from_crops(cameras: &[Camera], crops: &[Crop]) -> Self {
        Silhouettes {
            views: cameras
                .iter()
                .zip(crops)
                .map(|(c, m)| View::from_crop(c, m))
                .collect(),
        }
    }

    /// True when no view sees anything.
    pub fn is_empty(&self) -> bool {
        self.views.iter().all(|v| v.area == 0)
    }
}

/// Row `y`'s outline pixels of a 0/1 image `inside` (`rw` × `rh`) as 1 in `edge`: inside, with
/// a 4-neighbour outside; neighbours beyond the image count as inside. Written as whole-row
/// byte operations so that it vectorises (a hand's ROI is ~100 k pixels a view, a frame).
fn outline_row(inside: &[u8], rw: usize, rh: usize, y: usize, edge: &mut [u8]) {
    let row = &inside[y * rw..(y + 1) * rw];
    // All four neighbours inside: start from up & down.
    match (y > 0, y + 1 < rh) {
        (true, true) => {
            let (u, d) = (
                &inside[(y - 1) * rw..y * rw],
                &inside[(y + 1) * rw..(y + 2) * rw],
            );
            for x in 0..rw {
                edge[x] = u[x] & d[x];
            }
        }
        (true, false) => edge.copy_from_slice(&inside[(y - 1) * rw..y * rw]),
        (false, true) => edge.copy_from_slice(&inside[(y + 1) * rw..(y + 2) * rw]),
        (false, false) => edge.fill(1),
    }
    if rw > 1 {
        for x in 1..rw - 1 {
            edge[x] &= row[x - 1] & row[x + 1];
        }
        edge[0] &= row[1];
        edge[rw - 1] &= row[rw - 2];
    }
    for x in 0..rw {
        edge[x] = row[x] & (edge[x] ^ 1);
    }
}

/// Indices of the non-zero bytes, skipping zeros eight at a time.
fn set_bytes(b: &[u8]) -> impl Iterator<Item = usize> + '_ {
    b.chunks(8).enumerate().flat_map(|(k, c)| {
        let any = c.iter().fold(0u8, |a, &v| a | v) != 0;
        c.iter()
            .enumerate()
            .filter(move |(_, &v)| any && v != 0)
            .map(move |(i, _)| k * 8 + i)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outline_rows_match_the_definition() {
        let mut rng = handclay_geometry::rng::Rng::new(11);
        for (w, h) in [(1, 1), (1, 7), (9, 1), (2, 2), (17, 13), (40, 31), (64, 9)] {
            for density in [0.1, 0.5, 0.9, 1.0] {
                let m: Vec<u8> = (0..w * h).map(|_| rng.chance(density) as u8).collect();
                let mut edge = vec![0u8; w];
                for y in 0..h {
                    outline_row(&m, w, h, y, &mut edge);
                    let got: Vec<usize> = set_bytes(&edge).collect();
                    let at = |x: i64, y: i64| {
                        x < 0
                            || y < 0
                            || x >= w as i64
                            || y >= h as i64
                            || m[y as usize * w + x as usize] != 0
                    };
                    let want: Vec<usize> = (0..w)
                        .filter(|&x| {
                            let (xi, yi) = (x as i64, y as i64);
                            m[y * w + x] != 0
                                && !(at(xi - 1, yi)
                                    && at(xi + 1, yi)
                                    && at(xi, yi - 1)
                                    && at(xi, yi + 1))
                        })
                        .collect();
                    assert_eq!(got, want, "{w}x{h} density {density} row {y}");
                }
            }
        }
    }

    #[test]
    fn a_cut_views_whole_mask_has_its_unknown_pixels_back() {
        let cam = &handclay_geometry::camera::rig_cameras(
            &handclay_config::rig::RigFile::load_or_named("thesis4").unwrap(),
        )
        .unwrap()[0];
        let (w, h) = (cam.width, cam.height);
        let mut whole = Mask::new(w, h);
        let mut known = Mask::new(w, h);
        // A block reaching the image's left edge, its left third unknown (an arm cut off).
        for y in 100..180 {
            for x in 0..150 {
                whole.data[(y * w + x) as usize] = 255;
                known.data[(y * w + x) as usize] = if x >= 50 { 255 } else { 0 };
            }
        }
        let v = View::with_unknown(cam, &whole, &known);
        assert!(!v.unknown.is_empty() && !v.at_border);
        assert_eq!(v.whole_mask().data, whole.data);
        assert_eq!(View::new(cam, &whole).whole_mask().data, whole.data);
    }

    #[test]
    fn distances_outside_are_to_the_outline_to_a_fraction_of_a_pixel() {
        // A disc of radius 30 px centred at (100.5, 80.5)… its outline is known exactly.
        let (cx, cy, r) = (100.3, 80.7, 30.0);
        let mut m = Mask::new(200, 160);
        for y in 0..160 {
            for x in 0..200 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    m.data[(y * 200 + x) as usize] = 255;
                }
            }
        }
        let cam = Camera {
            name: "t".into(),
            width: 200,
            height: 160,
            p: Matrix3x4::new(
                500.0, 0.0, 100.0, 0.0, 0.0, 500.0, 80.0, 0.0, 0.0, 0.0, 1.0, 400.0,
            ),
        };
        let v = View::new(&cam, &m);
        for k in 0..64 {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            for (off, want) in [
                (0.0, 0.0),
                (3.0, 3.0),
                (12.0, 12.0),
                (40.0, 40.0),
                (-5.0, 0.0),
            ] {
                let (u, vv) = (cx + (r + off) * a.cos(), cy + (r + off) * a.sin());
                let (d, g) = v.distance(u, vv).unwrap();
                // Near: exact to the pixel grid; far (bucket transform): within a bucket.
                let tol = if off > 20.0 { BUCKET_PX as f64 } else { 0.75 };
                assert!((d - want).abs() < tol, "angle {k} offset {off}: {d}");
                if off > 1.0 {
                    // The gradient points away from the disc.
                    assert!(
                        g.dot(&Vector2::new(a.cos(), a.sin())) > 0.7,
                        "{k} {off} {g:?}"
                    );
                }
            }
        }
        // Far outside the ROI the distance keeps growing; outside the image nothing is known.
        assert!(v.distance(5.0, 5.0).unwrap().0 > 60.0);
        assert!(v.distance(-1.0, 5.0).is_none());
        assert_eq!(v.area, m.count());
        // The outline: about 2πr pixels, every one of them next to the background.
        let n = v.outline[0].len() as f64;
        assert!((n - std::f64::consts::TAU * r).abs() < 0.35 * n, "{n}");
        assert!(v.outline[1].len() < v.outline[0].len() && !v.outline[1].is_empty());
        assert!(v.outline[2].len() < v.outline[1].len() && !v.outline[2].is_empty());
        for c in &v.outline[0] {
            let d = ((c.x - cx).powi(2) + (c.y - cy).powi(2)).sqrt();
            assert!(d <= r && d > r - 1.5, "{d}");
        }
    }
}
