//! Marker detection in a camera image, in pure Rust:
//! 1. grey levels, and an adaptive threshold (dark = more than `offset` below the mean of a
//!    square window, from a summed-area table), at two window sizes;
//! 2. 8-connected components of dark pixels; each one's convex hull (from its pixels'
//!    leftmost and rightmost extent per row) must be a quadrilateral: four hull vertices found
//!    by farthest points, every other hull vertex close to the quad's sides;
//! 3. the quad unwarped by the homography of its corners: 6×6 cells sampled, the 20 border cells
//!    all dark, the 4×4 inner cells read as bits against the midpoint of the border and the
//!    white quiet zone outside it, and looked up in all four rotations (≤ 1 bit error);
//! 4. corners to sub-pixel: along each side, the edge located where the intensity profile
//!    across it crosses the midpoint of its local black and white (linear interpolation of
//!    bilinear samples), a line fitted to those edge points (total least squares), and
//!    adjacent lines intersected; twice.
//!
//! Limits: no lens distortion model (sides must be straight), markers need ≥ ~24 px sides
//! (4 px cells) and a quiet zone of one cell; a marker touching the image border, merged with
//! a dark neighbour (its quiet zone lost at a grazing view) or seen at a grazing angle where
//! its cells blur is simply not detected; motion blur and strong defocus are not handled.

use super::dictionary;
use crate::image::Rgb;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Thinnest border cell (px, across a side) whose edge is located: thinner cells, at grazing
/// views, give corners off by pixels, so such markers are left out.
pub const MIN_CELL_PX: f64 = 2.5;

/// One marker found in an image.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub id: u32,
    /// The marker's top-left, top-right, bottom-right and bottom-left corners (pixels,
    /// sub-pixel refined), in the order of [`super::target::TargetMarker::corners`].
    pub corners: [(f64, f64); 4],
    /// Bits that differed from the dictionary's code (0 or 1).
    pub bit_errors: u32,
}

/// Grey image in f32 with bilinear sampling at continuous pixel coordinates (pixel (i, j)'s
/// value sits at its centre (i + 0.5, j + 0.5)).
pub struct Grey {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl Grey {
    pub fn from_rgb(img: &Rgb) -> Self {
        let data = img
            .data
            .chunks_exact(3)
            .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
            .collect();
        Grey {
            width: img.width,
            height: img.height,
            data,
        }
    }

    #[inline]
    fn at(&self, x: i64, y: i64) -> f64 {
        let x = x.clamp(0, self.width as i64 - 1) as usize;
        let y = y.clamp(0, self.height as i64 - 1) as usize;
        self.data[y * self.width as usize + x] as f64
    }

    /// Bilinear sample at (x, y).
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (ax, ay) = (fx - x0, fy - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = self.at(x0, y0) * (1.0 - ax) + self.at(x0 + 1, y0) * ax;
        let bot = self.at(x0, y0 + 1) * (1.0 - ax) + self.at(x0 + 1, y0 + 1) * ax;
        top * (1.0 - ay) + bot * ay
    }
}

/// Detects every dictionary marker in `img`. A marker id seen twice (two quads reading the same
/// id) is dropped, as either could be wrong.
pub fn detect_markers(img: &Rgb) -> Vec<Detection> {
    let grey = Grey::from_rgb(img);
    let (w, h) = (grey.width as usize, grey.height as usize);
    if w < 16 || h < 16 {
        return Vec::new();
    }
    let sat = summed_area(&grey);
    let base = ((w.max(h) as f64) / 40.0).round().max(5.0) as usize;
    let mut found: Vec<Detection> = Vec::new();
    let mut quads_seen: Vec<[(f64, f64); 4]> = Vec::new();
    for radius in [base, 3 * base] {
        let dark = threshold(&grey, &sat, radius, 7.0);
        for quad in component_quads(&dark, w, h) {
            // The same marker comes out of both thresholds: read it once.
            let c = centroid(&quad);
            if quads_seen.iter().any(|q| {
                let d = centroid(q);
                (c.0 - d.0).hypot(c.1 - d.1) < 3.0
            }) {
                continue;
            }
            if let Some(d) = read_marker(&grey, &quad) {
                quads_seen.push(quad);
                found.push(d);
            }
        }
    }
    let ids: Vec<u32> = found.iter().map(|d| d.id).collect();
    found.retain(|d| ids.iter().filter(|&&i| i == d.id).count() == 1);
    found.sort_by_key(|d| d.id);
    found
}

fn centroid(q: &[(f64, f64); 4]) -> (f64, f64) {
    let s = q.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    (s.0 / 4.0, s.1 / 4.0)
}

/// Summed-area table with a zero first row and column: (w + 1) × (h + 1).
fn summed_area(g: &Grey) -> Vec<f64> {
    let (w, h) = (g.width as usize, g.height as usize);
    let mut s = vec![0.0; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            row += g.data[y * w + x] as f64;
            s[(y + 1) * (w + 1) + x + 1] = s[y * (w + 1) + x + 1] + row;
        }
    }
    s
}

/// Dark pixels: more than `offset` grey levels below their window's mean.
fn threshold(g: &Grey, sat: &[f64], r: usize, offset: f64) -> Vec<bool> {
    let (w, h) = (g.width as usize, g.height as usize);
    let mut out = vec![false; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let sum = sat[y1 * (w + 1) + x1] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0]
                + sat[y0 * (w + 1) + x0];
            let mean = sum / ((x1 - x0) * (y1 - y0)) as f64;
            out[y * w + x] = (g.data[y * w + x] as f64) < mean - offset;
        }
    }
    out
}

/// Quadrilaterals (clockwise on screen, v down) from the dark components whose hull is one.
fn component_quads(dark: &[bool], w: usize, h: usize) -> Vec<[(f64, f64); 4]> {
    let mut label = vec![u32::MAX; w * h];
    let mut quads = Vec::new();
    let mut stack = Vec::new();
    let mut pixels: Vec<(usize, usize)> = Vec::new();
    let min_side = 12usize;
    for start in 0..w * h {
        if !dark[start] || label[start] != u32::MAX {
            continue;
        }
        let id = start as u32;
        label[start] = id;
        stack.push(start);
        pixels.clear();
        while let Some(k) = stack.pop() {
            let (x, y) = (k % w, k / w);
            pixels.push((x, y));
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if dark[n] && label[n] == u32::MAX {
                        label[n] = id;
                        stack.push(n);
                    }
                }
            }
        }
        // Per row, the leftmost and rightmost pixel: their corners span the component's hull.
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        for &(x, y) in &pixels {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
        if bw < min_side || bh < min_side || x0 == 0 || y0 == 0 || x1 + 1 == w || y1 + 1 == h {
            continue;
        }
        if pixels.len() < 4 * min_side || bw > w * 9 / 10 || bh > h * 9 / 10 {
            continue;
        }
        let mut extent = vec![(usize::MAX, 0usize); bh];
        for &(x, y) in &pixels {
            let e = &mut extent[y - y0];
            e.0 = e.0.min(x);
            e.1 = e.1.max(x);
        }
        let mut pts = Vec::with_capacity(4 * bh);
        for (r, &(l, rr)) in extent.iter().enumerate() {
            if l == usize::MAX {
                continue;
            }
            let y = (y0 + r) as f64;
            pts.extend([
                (l as f64, y),
                (l as f64, y + 1.0),
                (rr as f64 + 1.0, y),
                (rr as f64 + 1.0, y + 1.0),
            ]);
        }
        let hull = convex_hull(pts);
        if let Some(q) = quad_from_hull(&hull) {
            quads.push(q);
        }
    }
    quads
}

fn cross(o: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

/// Andrew's monotone chain.
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<(f64, f64)> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<(f64, f64)> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

fn dist2(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)
}

/// Distance from p to the segment a–b.
fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist2(p, (a.0 + t * dx, a.1 + t * dy)).sqrt()
}

/// The hull's four corners if it is a quadrilateral: farthest point from the centroid, the
/// farthest from that, then the farthest on each side of their diagonal; every hull vertex
/// must lie near the quad's sides.
fn quad_from_hull(hull: &[(f64, f64)]) -> Option<[(f64, f64); 4]> {
    if hull.len() < 4 {
        return None;
    }
    let n = hull.len() as f64;
    let c = hull
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let far = |from: (f64, f64)| {
        hull.iter()
            .copied()
            .max_by(|a, b| dist2(*a, from).total_cmp(&dist2(*b, from)))
    };
    let a = far(c)?;
    let b = far(a)?;
    let side = |p: &(f64, f64)| cross(a, b, *p);
    let p1 = hull
        .iter()
        .copied()
        .max_by(|x, y| side(x).total_cmp(&side(y)))?;
    let p2 = hull
        .iter()
        .copied()
        .min_by(|x, y| side(x).total_cmp(&side(y)))?;
    // Clockwise on screen (v down) means a positive shoelace sum: a, p1, b, p2 or reversed.
    let mut q = [a, p1, b, p2];
    if shoelace(&q) < 0.0 {
        q = [a, p2, b, p1];
    }
    let area = shoelace(&q) / 2.0;
    let sides: Vec<f64> = (0..4).map(|k| dist2(q[k], q[(k + 1) % 4]).sqrt()).collect();
    let shortest = sides.iter().copied().fold(f64::INFINITY, f64::min);
    if shortest < 10.0 || area <= 0.0 {
        return None;
    }
    // Each turn must be convex, and no side much shorter than the others (not a sliver).
    if (0..4).any(|k| cross(q[k], q[(k + 1) % 4], q[(k + 2) % 4]) <= 0.0)
        || shortest < 0.25 * sides.iter().copied().fold(0.0, f64::max)
    {
        return None;
    }
    let tol = (0.06 * shortest).max(1.5);
    let on_sides = hull.iter().all(|&p| {
        (0..4)
            .map(|k| seg_dist(p, q[k], q[(k + 1) % 4]))
            .fold(f64::INFINITY, f64::min)
            <= tol
    });
    on_sides.then_some(q)
}

fn shoelace(q: &[(f64, f64); 4]) -> f64 {
    (0..4)
        .map(|k| q[k].0 * q[(k + 1) % 4].1 - q[(k + 1) % 4].0 * q[k].1)
        .sum()
}

/// The homography taking the unit square's (0,0), (1,0), (1,1), (0,1) to `q`.
pub fn square_to_quad(q: &[(f64, f64); 4]) -> Option<Matrix3<f64>> {
    let src = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for k in 0..4 {
        let ((x, y), (u, v)) = (src[k], q[k]);
        a.set_row(
            2 * k,
            &SMatrix::<f64, 1, 8>::from_row_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]),
        );
        a.set_row(
            2 * k + 1,
            &SMatrix::<f64, 1, 8>::from_row_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]),
        );
        b[2 * k] = u;
        b[2 * k + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    Some(Matrix3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
    ))
}

fn apply(hm: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let p = hm * Vector3::new(x, y, 1.0);
    (p.x / p.z, p.y / p.z)
}

/// Mean grey level of cell (col, row) of the 6×6 grid (cells −1 and 6 are the quiet zone),
/// sampled 3×3 over its central half.
fn cell_mean(g: &Grey, hm: &Matrix3<f64>, col: f64, row: f64) -> f64 {
    let mut s = 0.0;
    for a in [0.25, 0.5, 0.75] {
        for b in [0.25, 0.5, 0.75] {
            let (x, y) = apply(hm, (col + a) / 6.0, (row + b) / 6.0);
            s += g.sample(x, y);
        }
    }
    s / 9.0
}

/// Reads the marker inside `quad`: its id and rotation, then its corners refined.
fn read_marker(g: &Grey, quad: &[(f64, f64); 4]) -> Option<Detection> {
    let hm = square_to_quad(quad)?;
    let mut border = Vec::with_capacity(20);
    let mut quiet = Vec::with_capacity(28);
    for k in -1..=6i32 {
        for l in -1..=6i32 {
            let ring = k == -1 || l == -1 || k == 6 || l == 6;
            let edge = k == 0 || l == 0 || k == 5 || l == 5;
            if ring {
                quiet.push(cell_mean(g, &hm, k as f64, l as f64));
            } else if edge {
                border.push(cell_mean(g, &hm, k as f64, l as f64));
            }
        }
    }
    quiet.sort_by(f64::total_cmp);
    let white = quiet[quiet.len() / 2];
    let black = border.iter().sum::<f64>() / border.len() as f64;
    if white - black < 20.0 {
        return None;
    }
    let mid = (white + black) / 2.0;
    if border.iter().any(|&v| v > mid) {
        return None;
    }
    let mut bits = 0u16;
    for r in 0..4 {
        for c in 0..4 {
            if cell_mean(g, &hm, (c + 1) as f64, (r + 1) as f64) > mid {
                bits |= 1 << (r * 4 + c);
            }
        }
    }
    let m = dictionary::lookup(bits)?;
    // `bits` turned `rotation` times clockwise is the code: the marker's corner j is the
    // read grid's corner j − rotation.
    let rot = m.rotation as usize;
    let ordered: [(f64, f64); 4] = std::array::from_fn(|j| quad[(j + 4 - rot) % 4]);
    let corners = refine_corners(g, &ordered)?;
    Some(Detection {
        id: m.id,
        corners,
        bit_errors: m.errors,
    })
}

/// Sub-pixel corners (see the module docs); None if an edge cannot be found or the corners
/// move implausibly far.
pub fn refine_corners(g: &Grey, quad: &[(f64, f64); 4]) -> Option<[(f64, f64); 4]> {
    let mut q = *quad;
    for _ in 0..2 {
        let lines: Option<Vec<Line>> = (0..4).map(|k| edge_line(g, &q, k)).collect();
        let lines = lines?;
        let mut next = q;
        for (k, corner) in next.iter_mut().enumerate() {
            // Corner k joins side k−1 (from corner k−1 to k) and side k (from k to k+1).
            *corner = lines[(k + 3) % 4].intersect(&lines[k])?;
        }
        q = next;
    }
    let side = (0..4)
        .map(|k| dist2(quad[k], quad[(k + 1) % 4]).sqrt())
        .fold(f64::INFINITY, f64::min);
    let moved = (0..4)
        .map(|k| dist2(q[k], quad[k]).sqrt())
        .fold(0.0, f64::max);
    (moved <= (0.2 * side).max(3.0)).then_some(q)
}

/// A line n·p = d with unit normal n.
struct Line {
    n: (f64, f64),
    d: f64,
}

impl Line {
    fn intersect(&self, o: &Line) -> Option<(f64, f64)> {
        let det = self.n.0 * o.n.1 - self.n.1 * o.n.0;
        if det.abs() < 1e-9 {
            return None;
        }
        Some((
            (self.d * o.n.1 - o.d * self.n.1) / det,
            (self.n.0 * o.d - o.n.0 * self.d) / det,
        ))
    }
}

/// The edge from corner k to corner k+1 as a fitted line.
fn edge_line(g: &Grey, q: &[(f64, f64); 4], k: usize) -> Option<Line> {
    let (a, b) = (q[k], q[(k + 1) % 4]);
    let len = dist2(a, b).sqrt();
    let t = ((b.0 - a.0) / len, (b.1 - a.1) / len);
    // Clockwise on screen with v down: the outward normal is the side direction turned left.
    let n = (t.1, -t.0);
    // The border cell across this side: a sixth of the distance to the opposite side. The
    // profile must stay inside the black border and the white quiet zone, one cell each.
    let across = [q[(k + 2) % 4], q[(k + 3) % 4]]
        .iter()
        .map(|p| -((p.0 - a.0) * n.0 + (p.1 - a.1) * n.1))
        .fold(f64::INFINITY, f64::min);
    let cell = across / 6.0;
    // A degenerate quad (NaN) is refused too.
    if cell.is_nan() || cell < MIN_CELL_PX {
        return None;
    }
    let reach = (0.45 * cell).clamp(1.0, 5.0);
    let step = 0.2;
    let m = (2.0 * reach / step).round() as usize;
    let mut pts: Vec<(f64, f64)> = Vec::new();
    let samples = ((len * 0.7) / 1.0).floor().max(4.0) as usize;
    let mut profile = vec![0.0; m + 1];
    for s in 0..samples {
        let f = 0.15 + 0.7 * (s as f64 + 0.5) / samples as f64;
        let p = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
        for (i, v) in profile.iter_mut().enumerate() {
            let o = -reach + i as f64 * step;
            *v = g.sample(p.0 + n.0 * o, p.1 + n.1 * o);
        }
        // Inside (black) first, outside (white) last.
        let ends = 3.min(m / 4).max(1);
        let black = profile[..ends].iter().sum::<f64>() / ends as f64;
        let white = profile[m + 1 - ends..].iter().sum::<f64>() / ends as f64;
        if white - black < 15.0 {
            continue;
        }
        let mid = (white + black) / 2.0;
        // The crossing of the midpoint nearest the current edge estimate (offset 0).
        let mut best: Option<f64> = None;
        for i in 0..m {
            let (v0, v1) = (profile[i] - mid, profile[i + 1] - mid);
            if v0 <= 0.0 && v1 > 0.0 {
                let o = -reach + (i as f64 + v0 / (v0 - v1)) * step;
                if best.is_none_or(|bo: f64| o.abs() < bo.abs()) {
                    best = Some(o);
                }
            }
        }
        if let Some(o) = best {
            pts.push((p.0 + n.0 * o, p.1 + n.1 * o));
        }
    }
    if pts.len() < 4 || pts.len() * 2 < samples {
        return None;
    }
    fit_line(&pts)
}

/// Total least squares line through points.
fn fit_line(pts: &[(f64, f64)]) -> Option<Line> {
    let k = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / k, a.1 + p.1 / k));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Normal: eigenvector of the scatter's smaller eigenvalue.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let n = (-theta.sin(), theta.cos());
    let d = n.0 * mx + n.1 * my;
    d.is_finite().then_some(Line { n, d })
}
