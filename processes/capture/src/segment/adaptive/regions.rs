//! The adaptive model's work on whole regions: the hand's box worked on alone, holes filled,
//! undecided regions given to hand or shadow, edges placed at half coverage.

use super::super::{components, square};
use super::{dot, TILE};
use crate::segment::Cleanup;
use handclay_geometry::image::{Mask, Rgb};

/// A rectangle of the image (the hand's box with a margin) worked on alone.
pub(super) struct Crop {
    x0: usize,
    y0: usize,
    pub(super) w: usize,
    pub(super) h: usize,
    /// The full image's width.
    stride: usize,
}

impl Crop {
    /// The box of the active tiles with at least 3 foreground pixels (`label` 1 in a `w` ×
    /// `h` image; noise leaves lone ones), with a margin for the clean-up; None when there
    /// are none.
    pub(super) fn around(
        label: &[u8],
        w: usize,
        h: usize,
        active: &[bool],
        tw: usize,
        cleanup: &Cleanup,
    ) -> Option<Crop> {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (t, _) in active.iter().enumerate().filter(|(_, &a)| a) {
            let (tx, ty) = (t % tw, t / tw);
            let mut n = 0;
            for y in ty * TILE..((ty + 1) * TILE).min(h) {
                for x in tx * TILE..((tx + 1) * TILE).min(w) {
                    n += usize::from(label[y * w + x] == 1);
                }
            }
            if n >= 3 {
                x0 = x0.min(tx * TILE);
                y0 = y0.min(ty * TILE);
                x1 = x1.max(((tx + 1) * TILE).min(w));
                y1 = y1.max(((ty + 1) * TILE).min(h));
            }
        }
        if x0 == usize::MAX {
            return None;
        }
        let pad = (cleanup.open.max(cleanup.close) as usize + 2) * 2 + 8;
        let (x0, y0) = (x0.saturating_sub(pad), y0.saturating_sub(pad));
        let (x1, y1) = ((x1 + pad).min(w), (y1 + pad).min(h));
        Some(Crop {
            x0,
            y0,
            w: x1 - x0,
            h: y1 - y0,
            stride: w,
        })
    }

    pub(super) fn global(&self, x: usize, y: usize) -> usize {
        (self.y0 + y) * self.stride + self.x0 + x
    }

    /// The crop of an image's labels as a mask: inside where the label is `inside`.
    pub(super) fn cut_label(&self, label: &[u8], inside: u8) -> Mask {
        let mut out = Mask::new(self.w as u32, self.h as u32);
        for y in 0..self.h {
            let k = self.global(0, y);
            for (o, &l) in out.data[y * self.w..(y + 1) * self.w]
                .iter_mut()
                .zip(&label[k..k + self.w])
            {
                *o = (l == inside) as u8 * 255;
            }
        }
        out
    }

    pub(super) fn paste(&self, part: &Mask, m: &mut Mask) {
        for y in 0..self.h {
            let k = self.global(0, y);
            m.data[k..k + self.w].copy_from_slice(&part.data[y * self.w..(y + 1) * self.w]);
        }
    }
}

/// Fills the holes of `m` (background enclosed by the silhouette, inside the crop) up to
/// `max_hole` pixels, and those of which at least half the pixels could be hand
/// (`could_be_hand`, by global index: undecided, or unchanged on a wall of the hand's colour)
/// that are
/// under 1/64 of the silhouette (a real gap, between thumb and finger, is larger); returns the
/// pixels filled of the latter kind.
pub(super) fn fill_holes(
    m: &mut Mask,
    crop: &Crop,
    max_hole: usize,
    could_be_hand: &dyn Fn(usize) -> bool,
) -> usize {
    let area = m.count();
    let (label, holes) = components(m, false, false);
    let mut score = vec![0usize; holes.len()];
    for (c, &l) in label.iter().enumerate() {
        if l != 0 && !holes[l as usize - 1].1 && could_be_hand(crop.global(c % crop.w, c / crop.w))
        {
            score[l as usize - 1] += 1;
        }
    }
    let fill: Vec<bool> = holes
        .iter()
        .zip(&score)
        .map(|(&(a, border), &s)| !border && (a <= max_hole || (a * 64 <= area && s * 2 >= a)))
        .collect();
    let mut filled = 0;
    for (v, &l) in m.data.iter_mut().zip(&label) {
        if l != 0 && fill[l as usize - 1] {
            *v = 255;
            filled += usize::from(holes[l as usize - 1].0 > max_hole);
        }
    }
    filled
}

/// Shadow by [`decide_regions`]: background, but a hole of it in the hand may be filled.
pub(super) const UNDECIDED_SHADOW: u8 = 6;

/// Labels each 8-connected region of the `at` pixels (labelled 1 on entry) 1 (hand) or
/// [`UNDECIDED_SHADOW`]: shadow when the shadow it touches darkens the wall as much as the region is
/// darkened (`alpha`: brightness against the background; a cast shadow's ratio runs on across
/// the wall's colours), else by which of the two its 4-neighbours outside it are more often
/// (a region touching no hand is not hand).
pub(super) fn decide_regions(
    label: &mut [u8],
    w: usize,
    h: usize,
    at: &[usize],
    alpha: &dyn Fn(usize) -> f32,
) {
    const PENDING: u8 = 4;
    for &k in at {
        label[k] = PENDING;
    }
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for &start in at {
        if label[start] != PENDING {
            continue;
        }
        label[start] = 5;
        stack.push(start);
        members.clear();
        let (mut hand, mut shadow) = (0usize, 0usize);
        let (mut a_in, mut a_shadow) = (0.0f32, 0.0f32);
        while let Some(k) = stack.pop() {
            members.push(k);
            a_in += alpha(k);
            let (x, y) = ((k % w) as isize, (k / w) as isize);
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0)
                        || nx < 0
                        || ny < 0
                        || nx >= w as isize
                        || ny >= h as isize
                    {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    match label[q] {
                        PENDING => {
                            label[q] = 5;
                            stack.push(q);
                        }
                        1 if dx == 0 || dy == 0 => hand += 1,
                        3 if dx == 0 || dy == 0 => {
                            shadow += 1;
                            a_shadow += alpha(q);
                        }
                        _ => {}
                    }
                }
            }
        }
        let same_shadow =
            shadow > 0 && (a_in / members.len() as f32 - a_shadow / shadow as f32).abs() < 0.1;
        let to = if same_shadow || shadow >= hand {
            UNDECIDED_SHADOW
        } else {
            1
        };
        for &k in &members {
            label[k] = to;
        }
    }
}

/// Each pixel on the silhouette's boundary (either side) set by its coverage estimate: its
/// colour's position between the local background (the mean scaled by the nearby
/// background's brightness ratio, so a shadow is allowed for) and the nearby hand's colour.
/// `mask` is the crop's.
pub(super) fn refine_edges(
    mask: &Mask,
    crop: &Crop,
    img: &Rgb,
    mean: &[[f32; 3]],
    g: [f32; 3],
    inv_var: &[f32],
) -> Mask {
    let (w, h) = (crop.w, crop.h);
    let inner = square(mask, 1, false);
    let outer = square(mask, 1, true);
    let mut out = mask.clone();
    let px = |k: usize| -> [f32; 3] {
        [
            img.data[k * 3] as f32,
            img.data[k * 3 + 1] as f32,
            img.data[k * 3 + 2] as f32,
        ]
    };
    let bg = |k: usize| -> [f32; 3] { [0, 1, 2].map(|c| (mean[k][c] * g[c]).min(255.0)) };
    for y in 0..h {
        for x in 0..w {
            let c = y * w + x;
            // The boundary band: not interior foreground and not exterior background.
            if inner.data[c] != 0 || outer.data[c] == 0 {
                continue;
            }
            let (mut f, mut nf) = ([0.0f32; 3], 0.0f32);
            let (mut ib, mut bb) = (0.0f32, 0.0f32);
            for yy in y.saturating_sub(2)..(y + 3).min(h) {
                for xx in x.saturating_sub(2)..(x + 3).min(w) {
                    let (q, kq) = (yy * w + xx, crop.global(xx, yy));
                    if inner.data[q] != 0 {
                        // The nearest hand pixels are most like the edge's own (shading).
                        let (dx, dy) = (xx as f32 - x as f32, yy as f32 - y as f32);
                        let wt = 1.0 / (dx * dx + dy * dy).max(1.0);
                        let v = px(kq);
                        for i in 0..3 {
                            f[i] += wt * v[i];
                        }
                        nf += wt;
                    } else if outer.data[q] == 0 {
                        let (v, b) = (px(kq), bg(kq));
                        ib += dot(v, b);
                        bb += dot(b, b);
                    }
                }
            }
            if nf == 0.0 || bb <= 0.0 {
                continue;
            }
            let k = crop.global(x, y);
            let f = f.map(|v| v / nf);
            let b = bg(k).map(|v| v * ib / bb);
            let i = px(k);
            let fb = [f[0] - b[0], f[1] - b[1], f[2] - b[2]];
            let span = dot(fb, fb);
            // Hand and background too alike here to place the edge: keep the decision.
            if span * inv_var[k] < 27.0 {
                continue;
            }
            let cov = dot([i[0] - b[0], i[1] - b[1], i[2] - b[2]], fb) / span;
            out.data[c] = if cov >= 0.5 { 255 } else { 0 };
        }
    }
    out
}
