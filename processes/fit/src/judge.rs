//! How far a fitted pose can be trusted, from the silhouettes themselves.
//!
//! The fitted skin (the renderer's own, level 2) is drawn into each view, every pixel labelled
//! with the chains whose skin covers it. Against the observed silhouette, per view:
//! - *unexplained*: silhouette pixels more than `TOLERANCE_PX` from the drawn hand (a part of
//!   the hand the fit put elsewhere);
//! - *spurious*: drawn pixels more than `TOLERANCE_PX` outside the silhouette (a part where
//!   there is no hand).
//!
//! And per chain: how much of it some view sees outside the rest of the hand's drawing (a
//! finger in front of or behind the palm in every view leaves no trace in any silhouette: the
//! silhouettes cannot say where it is), and how much of it is spurious.

use crate::context::FitContext;
use crate::silhouette::{Silhouettes, View};
use handclay_geometry::hand::volume::link_chain;
use handclay_geometry::hand::{HandPose, N_LINKS};
use handclay_geometry::raster::{scan_triangle, signed_area};

/// A fit disagrees with the silhouettes when, in some view, more than this share of the
/// silhouette is unexplained by the drawn hand, or of the drawn hand lies outside the
/// silhouette (both beyond `TOLERANCE_PX`). Measured with `eval random` (README): fits within
/// 3 mm stay under 0.3 %, fits over 8 mm are above 1.3 % or 6 %.
pub const MISMATCH_UNEXPLAINED: f64 = 0.02;
pub const MISMATCH_SPURIOUS: f64 = 0.02;
/// Pixels of disagreement forgiven (segmentation noise, rounding).
pub const TOLERANCE_PX: i32 = 2;
/// A chain is observed when some view sees at least this share of its drawn pixels, and at
/// least `VISIBLE_MIN_PX` of them, outside the rest of the hand.
pub const VISIBLE_SHARE: f64 = 0.15;
pub const VISIBLE_MIN_PX: usize = 60;
/// A pose is placed only when the views other than the one that sees most of the fitted hand
/// see, together, at least this share of it (of its skin points, each view's in its image):
/// seen by one camera alone, a hand can slide along that camera's rays — one leaving the
/// workspace was fitted 15–100 mm off, trusted, from the one view that still saw it. Measured
/// tracking a hand out of thesis4's views in six directions (15 mm a frame): every fit trusted
/// at 0.6 and above was within 7.2 mm (mean keypoint error); at 0.55 one was 9.4 mm off.
pub const OTHER_VIEWS_SHARE: f64 = 0.6;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewAgreement {
    /// Share of the silhouette's pixels unexplained, and of the drawn pixels spurious.
    pub unexplained: f64,
    pub spurious: f64,
    /// Share of the skin points in front of the camera and inside its image.
    pub in_image: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChainAgreement {
    /// Largest share over the views of the chain's drawn pixels seen outside the rest.
    pub visible: f64,
    /// Pixels of it so seen in that view.
    pub visible_px: usize,
    /// Share of the chain's drawn pixels (all views) that are spurious.
    pub spurious: f64,
    /// Share of the chain's skin points inside the images of fewer than two views: a finger
    /// out of all views but one has no depth from the cameras.
    pub seen_once: f64,
}

/// A chain with more than this share of its skin inside fewer than two views' images is
/// unobserved (a hand partly out of view).
pub const SEEN_ONCE_MAX: f64 = 0.5;

impl ChainAgreement {
    pub fn observed(&self) -> bool {
        self.visible >= VISIBLE_SHARE
            && self.visible_px >= VISIBLE_MIN_PX
            && self.seen_once <= SEEN_ONCE_MAX
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Agreement {
    pub views: Vec<ViewAgreement>,
    /// Thumb, index, middle, ring, little.
    pub chains: [ChainAgreement; 5],
    /// Per link, the share of its skin points (level 1) inside every silhouette (within a
    /// pixel): the thesis's convergence ratio, measured on the silhouettes.
    pub link_inside: [f64; N_LINKS],
    /// Share of all skin points outside some silhouette, and their mean distance outside (mm
    /// at their depth).
    pub outside: f64,
    pub mean_outside_mm: f64,
    /// Share of the skin points inside the images of fewer than two views: a part of the hand
    /// whose depth no two cameras fix (a hand partly out of view).
    pub seen_once: f64,
}

impl Agreement {
    pub fn worst_unexplained(&self) -> f64 {
        self.views.iter().map(|v| v.unexplained).fold(0.0, f64::max)
    }
    pub fn worst_spurious(&self) -> f64 {
        self.views.iter().map(|v| v.spurious).fold(0.0, f64::max)
    }

    /// Whether the fit disagrees with the silhouettes (see `MISMATCH_UNEXPLAINED`).
    pub fn mismatch(&self) -> bool {
        self.worst_unexplained() > MISMATCH_UNEXPLAINED || self.worst_spurious() > MISMATCH_SPURIOUS
    }

    /// The share of the fitted hand that the views other than the one seeing most of it see,
    /// summed over them (each view's share of the skin points in its image).
    pub fn other_views(&self) -> f64 {
        let shares = self.views.iter().map(|v| v.in_image);
        shares.clone().sum::<f64>() - shares.fold(0.0, f64::max)
    }

    /// Whether too little of the hand is seen twice to place it (`OTHER_VIEWS_SHARE`; a rig of
    /// one camera has only the one).
    pub fn out_of_view(&self) -> bool {
        self.views.len() > 1 && self.other_views() < OTHER_VIEWS_SHARE
    }
}

/// Whether any pixel within `r` (a square) of (x, y) is set in the 0/1 image.
#[inline]
fn near(img: &[u8], w: usize, h: usize, x: usize, y: usize, r: usize) -> bool {
    let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
    for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
        if img[yy * w + x0..=yy * w + x1].iter().any(|&v| v != 0) {
            return true;
        }
    }
    false
}

/// Pixels per cell side of the comparison grid: the drawing and the silhouette are compared
/// at the centres of every `CELL`-th pixel in each axis (the same pixels in both).
const CELL: i32 = 2;

/// Draws the posed skin over the view's ROI grown by a margin, on the grid of `CELL`: per cell,
/// bit 0 the palm, bit 1 + c chain c. Returns the labels, the box (x0, y0, w, h) in cells (x0,
/// y0 in pixels) and the drawn cells that fell outside the box (inside the image).
fn draw(
    view: &View,
    points: &[[f64; 3]],
    tris: &[([u32; 3], u8)],
) -> (Vec<u8>, (i32, i32, i32, i32), usize) {
    let m = crate::silhouette::MARGIN_PX;
    let r = view.roi;
    let (x0, y0) = ((r.x0 - m).max(0), (r.y0 - m).max(0));
    let x1 = (r.x0 + r.w + m).min(view.width as i32);
    let y1 = (r.y0 + r.h + m).min(view.height as i32);
    let (w, h) = (
        ((x1 - x0).max(0) + CELL - 1) / CELL,
        ((y1 - y0).max(0) + CELL - 1) / CELL,
    );
    let (iw, ih) = (
        (view.width as i32 + CELL - 1) / CELL,
        (view.height as i32 + CELL - 1) / CELL,
    );
    let mut lab = vec![0u8; (w * h) as usize];
    let mut beyond = 0usize;
    let c = CELL as f64;
    for (t, bit) in tris {
        let tri = [
            points[t[0] as usize],
            points[t[1] as usize],
            points[t[2] as usize],
        ];
        if tri.iter().any(|p| p[2] <= 1.0) || signed_area(&tri) >= 0.0 {
            continue;
        }
        // Cell (i, j) stands for pixel (x0 + CELL·i, y0 + CELL·j): its centre maps to i + ½.
        let to_cells = |ox: f64, oy: f64| {
            tri.map(|p| {
                [
                    (p[0] - ox - 0.5) / c + 0.5,
                    (p[1] - oy - 0.5) / c + 0.5,
                    p[2],
                ]
            })
        };
        let (lw, lab_ref) = (w as usize, &mut lab);
        scan_triangle(
            to_cells(x0 as f64, y0 as f64),
            w as u32,
            h as u32,
            |j, i0, i1| {
                let row = j as usize * lw;
                for v in &mut lab_ref[row + i0 as usize..=row + i1 as usize] {
                    *v |= bit;
                }
            },
        );
        let lx = tri.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        let hx = tri.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        let ly = tri.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        let hy = tri.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        if lx < x0 as f64 || ly < y0 as f64 || hx >= x1 as f64 || hy >= y1 as f64 {
            // Cells beyond the box: the whole image's grid (origin 0, 0) of this triangle.
            let (bx0, by0) = (x0 / CELL, y0 / CELL);
            scan_triangle(to_cells(0.0, 0.0), iw as u32, ih as u32, |j, i0, i1| {
                let (j, i0, i1) = (j as i32, i0 as i32, i1 as i32);
                if j < by0 || j >= by0 + h {
                    beyond += (i1 - i0 + 1) as usize;
                } else {
                    let inside = (i1.min(bx0 + w - 1) - i0.max(bx0) + 1).max(0);
                    beyond += (i1 - i0 + 1 - inside) as usize;
                }
            });
        }
    }
    (lab, (x0, y0, w, h), beyond)
}

/// The agreement of `pose` with the silhouettes. The skin is drawn at level 1 (its polygons
/// lie within a pixel of the renderer's level-2 ones, well inside the tolerance), on the grid
/// of `CELL`.
pub fn agreement(ctx: &FitContext, sil: &Silhouettes, pose: &HandPose) -> Agreement {
    let model = &*ctx.model;
    let level = 1;
    let posed = model.pose(pose, level);
    let links = &model.point_link[level];
    let tris: Vec<([u32; 3], u8)> = ctx.surfaces[level]
        .triangles
        .iter()
        .map(|t| {
            // The chain most of the triangle's corners belong to.
            let c = |k: usize| link_chain(links[t[k] as usize] as usize).map_or(0, |c| c + 1);
            let (a, b, d) = (c(0), c(1), c(2));
            let bit = if a == b || a == d {
                a
            } else if b == d {
                b
            } else {
                a
            };
            (*t, 1u8 << bit)
        })
        .collect();
    let mut out = Agreement::default();
    // Skin points inside every silhouette, per link.
    let mut worst_out = vec![0.0f64; posed.surface.len()];
    let mut views_in = vec![0u8; posed.surface.len()];
    let mut chain_px = [0usize; 5];
    let mut chain_spurious = [0usize; 5];
    let tol = (TOLERANCE_PX / CELL) as usize;
    for view in &sil.views {
        let pts: Vec<[f64; 3]> = posed
            .surface
            .iter()
            .map(|x| {
                let h = view.p * x.push(1.0);
                [h.x / h.z, h.y / h.z, h.z]
            })
            .collect();
        let mut in_image = 0;
        for (k, q) in pts.iter().enumerate() {
            if q[2] > 0.0 && view.in_image(q[0], q[1]) {
                in_image += 1;
                views_in[k] = views_in[k].saturating_add(1);
            }
        }
        for (k, q) in pts.iter().enumerate() {
            if let Some((d, _)) = view.distance(q[0], q[1]) {
                let mm = (d - 1.0).max(0.0) * q[2] / view.focal;
                worst_out[k] = worst_out[k].max(mm);
            }
        }
        let (lab, (bx, by, w, h), beyond) = draw(view, &pts, &tris);
        let (wu, hu) = (w as usize, h as usize);
        // The silhouette on the same cells (the view's ROI lies inside the box).
        let mut obs = vec![0u8; wu * hu];
        let mut area = 0usize;
        for j in 0..hu {
            let y = by + CELL * j as i32;
            for i in 0..wu {
                // 2: known silhouette, 1: silhouette in an unknown region (`with_unknown`): a
                // hand may lie there but need not explain it.
                let (x, known) = (bx + CELL * i as i32, view.known_px(bx + CELL * i as i32, y));
                let v = if known { 2 } else { view.inside_px(x, y) as u8 };
                obs[j * wu + i] = v;
                area += known as usize;
            }
        }
        let (mut unexplained, mut spurious, mut n_drawn) = (0usize, beyond, beyond);
        let mut visible = [0usize; 5];
        let mut total = [0usize; 5];
        for y in 0..hu {
            let mut x = 0;
            while x < wu {
                let i = y * wu + x;
                // Background in both, eight pixels at a time.
                if x + 8 <= wu {
                    let a = u64::from_ne_bytes(lab[i..i + 8].try_into().expect("8 bytes"));
                    let b = u64::from_ne_bytes(obs[i..i + 8].try_into().expect("8 bytes"));
                    if a | b == 0 {
                        x += 8;
                        continue;
                    }
                }
                x += 1;
                let x = x - 1;
                let l = lab[i];
                let o = obs[i] != 0;
                if l == 0 {
                    // Silhouette the drawing misses, by more than the tolerance?
                    if obs[i] == 2 && !near(&lab, wu, hu, x, y, tol) {
                        unexplained += 1;
                    }
                    continue;
                }
                n_drawn += 1;
                let bad = !o && !near(&obs, wu, hu, x, y, tol);
                if bad {
                    spurious += 1;
                }
                for c in 0..5 {
                    let bit = 1u8 << (c + 1);
                    if l & bit != 0 {
                        total[c] += 1;
                        if bad {
                            chain_spurious[c] += 1;
                        }
                        // Seen only if nothing else covers the pixel and it is in the silhouette.
                        if l == bit && o {
                            visible[c] += 1;
                        }
                    }
                }
            }
        }
        out.views.push(ViewAgreement {
            unexplained: unexplained as f64 / area.max(1) as f64,
            spurious: spurious as f64 / n_drawn.max(1) as f64,
            in_image: in_image as f64 / pts.len().max(1) as f64,
        });
        for c in 0..5 {
            chain_px[c] += total[c];
            let share = visible[c] as f64 / total[c].max(1) as f64;
            if share > out.chains[c].visible {
                out.chains[c].visible = share;
                out.chains[c].visible_px = visible[c] * (CELL * CELL) as usize;
            }
        }
    }
    for c in 0..5 {
        out.chains[c].spurious = chain_spurious[c] as f64 / chain_px[c].max(1) as f64;
    }
    let (mut inside, mut total) = ([0usize; N_LINKS], [0usize; N_LINKS]);
    let (mut n_out, mut sum_out) = (0usize, 0.0);
    for (k, &d) in worst_out.iter().enumerate() {
        let l = links[k] as usize;
        total[l] += 1;
        if d <= 0.0 {
            inside[l] += 1;
        } else {
            n_out += 1;
            sum_out += d;
        }
    }
    for l in 0..N_LINKS {
        out.link_inside[l] = if total[l] > 0 {
            inside[l] as f64 / total[l] as f64
        } else {
            1.0
        };
    }
    out.outside = n_out as f64 / worst_out.len().max(1) as f64;
    out.seen_once =
        views_in.iter().filter(|&&n| n < 2).count() as f64 / views_in.len().max(1) as f64;
    let (mut once, mut all) = ([0usize; 5], [0usize; 5]);
    for (k, &n) in views_in.iter().enumerate() {
        if let Some(c) = link_chain(links[k] as usize) {
            all[c] += 1;
            once[c] += (n < 2) as usize;
        }
    }
    // A rig of one camera has no second view to ask (as `out_of_view`).
    if sil.views.len() >= 2 {
        for c in 0..5 {
            out.chains[c].seen_once = once[c] as f64 / all[c].max(1) as f64;
        }
    } else {
        out.seen_once = 0.0;
    }
    out.mean_outside_mm = if n_out > 0 {
        sum_out / n_out as f64
    } else {
        0.0
    };
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(shares: &[f64]) -> Agreement {
        Agreement {
            views: shares
                .iter()
                .map(|&in_image| ViewAgreement {
                    in_image,
                    ..ViewAgreement::default()
                })
                .collect(),
            ..Agreement::default()
        }
    }

    #[test]
    fn a_hand_seen_by_one_camera_cannot_be_placed() {
        assert!(!seen(&[1.0, 1.0, 1.0, 1.0]).out_of_view());
        // The other views' shares add up: partly out of three views is still seen twice.
        assert!(!seen(&[1.0, 0.3, 0.2, 0.1]).out_of_view());
        let one = seen(&[0.0, 1.0, 0.2, 0.1]);
        assert!(one.out_of_view());
        assert!((one.other_views() - 0.3).abs() < 1e-12);
        assert!(seen(&[0.7, 0.5, 0.0, 0.0]).out_of_view());
        // A rig of one camera has no second view to ask.
        assert!(!seen(&[1.0]).out_of_view());
    }
}
