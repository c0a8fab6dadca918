//! Silhouettes under real light: a background model that corrects each frame's exposure and
//! white balance, tells a cast shadow from the hand's dark side by the hand's own colour (learnt
//! from the pixels that are surely hand), falls back on texture where colour cannot tell, puts
//! anti-aliased edges where the pixel is half hand, follows slow changes of the scene, and says
//! which pixels it could not tell apart.
//!
//! Per frame, in order:
//! 1. gain: the per-channel ratio of frame to background, robustly (median, then the mean of
//!    the samples near it) over a sparse grid — an exposure or white-balance change is global;
//! 2. changed 8×8 tiles: a half-resolution test of ‖I − gE‖ against the noise; only those tiles
//!    and their neighbours are looked at again (the hand covers a fraction of a view);
//! 3. per pixel of those tiles: unchanged → background; brighter than the background, darker
//!    than any shadow, or a colour off the background's colour line (Horprasert et al. 1999)
//!    → surely foreground; otherwise "shadow-like" (the background's colour, darker);
//! 4. the foreground's colour line — the direction of the surely-foreground colours and their
//!    spread — and each shadow-like pixel decided by which line explains it better (a shadow
//!    keeps the background's chromaticity, the hand's dark side keeps skin's); where both do
//!    equally, by texture (a shadow keeps the background's texture: normalised
//!    cross-correlation of 7×7 patches, Jacques et al. 2005) if the background has some; else
//!    it is kept as foreground and counted "ambiguous";
//! 5. clean-up (opening, closing, small components, holes) over the hand's box only;
//! 6. edges: a pixel on the silhouette's boundary is foreground when its colour is at least
//!    halfway from the local background towards the local hand colour (a matting estimate of
//!    its coverage ≥ ½ — the exact silhouette's rule for a pixel's centre);
//! 7. "blind" pixels: background next to the silhouette whose colour lies on the hand's colour
//!    line — a hand there could not be seen; the view's confidence counts them;
//! 8. the background follows slow change: unchanged pixels of one row in 16 (in turn) blend
//!    into the mean at `adapt_rate`.

mod patches;
mod regions;

use super::{clean, square, Cleanup, SegmentError};
use handclay_geometry::image::{Mask, Rgb};
use patches::Patches;
use regions::{decide_regions, fill_holes, refine_edges, Crop, UNDECIDED_SHADOW};

pub(super) const TILE: usize = 8;
/// Radius of the closing whose additions may fill notches of the hand's own colour.
const NOTCH: u32 = 3;
/// One row in this many follows slow change each frame (in turn).
const ADAPT_ROWS: usize = 16;

/// The adaptive model's decision settings (`[capture.segment]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveSettings {
    /// ‖I − gE‖²/σ² below which a pixel is unchanged (χ² with 3 degrees of freedom: 21 is a
    /// false alarm in 10⁻⁴ pixels).
    pub unchanged: f64,
    /// Chromaticity distortion (σ) above which a colour is not the background's.
    pub max_chroma: f64,
    /// …and above this fraction of the pixel's brightness (a real shadow's colour shifts a
    /// little: the fill light is not the key light's colour).
    pub chroma_tolerance: f64,
    /// Brightness ratio below which a pixel is darker than any shadow.
    pub min_shadow: f64,
    /// Margin (in σ²) by which one colour line must explain a shadow-like pixel better.
    pub margin: f64,
    /// Normalised cross-correlation with the background above which a darkened, textured patch
    /// is a shadow.
    pub shadow_ncc: f64,
    /// Blend rate per frame of unchanged pixels into the background (0: fixed).
    pub adapt_rate: f64,
    /// Edges placed by the matting estimate of coverage.
    pub refine_edges: bool,
}

impl Default for AdaptiveSettings {
    fn default() -> Self {
        AdaptiveSettings {
            unchanged: 21.0,
            max_chroma: 5.0,
            chroma_tolerance: 0.03,
            min_shadow: 0.25,
            margin: 4.0,
            shadow_ncc: 0.3,
            adapt_rate: 0.02,
            refine_edges: true,
        }
    }
}

impl AdaptiveSettings {
    pub fn validate(&self) -> Result<(), SegmentError> {
        for (name, v) in [
            ("unchanged", self.unchanged),
            ("max_chroma", self.max_chroma),
            ("margin", self.margin),
        ] {
            super::positive(name, v)?;
        }
        for (name, v) in [
            ("chroma_tolerance", self.chroma_tolerance),
            ("min_shadow", self.min_shadow),
            ("shadow_ncc", self.shadow_ncc),
            ("adapt_rate", self.adapt_rate),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(SegmentError::Parameter {
                    name,
                    value: v,
                    why: "must be in 0..=1",
                });
            }
        }
        Ok(())
    }
}

/// What one view's segmentation found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewReport {
    /// The frame's exposure / white balance against the background, per channel.
    pub gain: [f32; 3],
    /// Silhouette pixels.
    pub foreground: usize,
    /// Silhouette pixels that both the background (in shadow) and the hand explain.
    pub ambiguous: usize,
    /// Background pixels next to the silhouette where a hand would look like the background.
    pub blind: usize,
    /// 1 − (ambiguous + blind) / foreground: how much of what the view shows is certain.
    pub confidence: f64,
    /// Fraction of the image looked at per pixel (the changed tiles).
    pub examined: f64,
}

/// The foreground's colour line: unit direction and spread (radians) of its colours.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ColourLine {
    dir: [f32; 3],
    spread2: f32,
}

/// Per-pixel statistics of the empty scene and what the model has learnt since.
#[derive(Clone, Debug)]
pub struct AdaptiveBackground {
    pub width: u32,
    pub height: u32,
    mean: Vec<[f32; 3]>,
    /// 1/σ² per pixel (one σ for the three channels), σ including the mean's uncertainty.
    inv_var: Vec<f32>,
    /// σ² per pixel.
    var: Vec<f32>,
    /// Grey-level variance of each pixel's 7×7 background patch, over its noise variance.
    texture: Vec<f32>,
    skin: Option<ColourLine>,
    gain: [f32; 3],
    /// Which of the `ADAPT_ROWS` row sets adapts next.
    phase: usize,
    /// Scratch: per pixel of the active tiles, the 3×3 means of frame and background and
    /// the inverse variance of their difference.
    pooled: Vec<([f32; 3], [f32; 3], f32)>,
    /// Scratch: each pixel's label (a fresh image a frame was ~0.3 ms of page faults).
    label: Vec<u8>,
}

pub(super) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl AdaptiveBackground {
    /// The model from empty frames (as [`super::BackgroundModel::from_frames`]: `noise` is
    /// the sensor's σ when there is one frame).
    pub fn from_frames(frames: &[Rgb], noise: f64) -> Result<Self, SegmentError> {
        let classic = super::BackgroundModel::from_frames(frames, noise)?;
        let (w, h) = (classic.width as usize, classic.height as usize);
        let inv_var: Vec<f32> = classic
            .inv_sigma
            .iter()
            .map(|s| {
                let var = s.iter().map(|&v| 1.0 / (v * v)).sum::<f32>() / 3.0;
                1.0 / var
            })
            .collect();
        let grey: Vec<f32> = classic.mean.iter().map(|m| m[0] + m[1] + m[2]).collect();
        let mut texture = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let (mut s, mut s2, mut n) = (0.0f32, 0.0f32, 0.0f32);
                for yy in y.saturating_sub(3)..(y + 4).min(h) {
                    for xx in x.saturating_sub(3)..(x + 4).min(w) {
                        let g = grey[yy * w + xx];
                        s += g;
                        s2 += g * g;
                        n += 1.0;
                    }
                }
                let var = (s2 / n - (s / n).powi(2)).max(0.0);
                // A grey value (sum of three channels) has 3σ² of noise.
                texture[y * w + x] = var * inv_var[y * w + x] / 3.0;
            }
        }
        Ok(AdaptiveBackground {
            width: classic.width,
            height: classic.height,
            mean: classic.mean,
            var: inv_var.iter().map(|v| 1.0 / v).collect(),
            inv_var,
            texture,
            skin: None,
            gain: [1.0; 3],
            phase: 0,
            pooled: Vec::new(),
            label: Vec::new(),
        })
    }

    /// Learns the background again from new empty frames (the scene or the light changed);
    /// the hand's colour is learnt afresh too (what the old background called hand may have
    /// been wall).
    pub fn relearn(&mut self, frames: &[Rgb], noise: f64) -> Result<(), SegmentError> {
        *self = Self::from_frames(frames, noise)?;
        Ok(())
    }

    /// The frame's per-channel gain against the background: the median ratio over a sparse
    /// grid, then the mean of the samples within 8 % of it (hand and shadow fall outside).
    fn estimate_gain(&self, img: &Rgb) -> [f32; 3] {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut ratios: [Vec<f32>; 3] = Default::default();
        for y in (2..h).step_by(5) {
            for x in (2..w).step_by(5) {
                let k = y * w + x;
                let (e, px) = (self.mean[k], &img.data[k * 3..k * 3 + 3]);
                if (0..3).all(|c| e[c] >= 12.0 && e[c] < 245.0 && px[c] < 250) {
                    for c in 0..3 {
                        ratios[c].push(px[c] as f32 / e[c]);
                    }
                }
            }
        }
        let n = ratios[0].len();
        if n < 100 {
            return self.gain;
        }
        let med = [0, 1, 2].map(|c| {
            let mut v = ratios[c].clone();
            let (_, m, _) = v.select_nth_unstable_by(n / 2, f32::total_cmp);
            *m
        });
        let (mut sum, mut count) = ([0.0f64; 3], 0usize);
        for ((&r, &g), &b) in ratios[0].iter().zip(&ratios[1]).zip(&ratios[2]) {
            let rgb = [r, g, b];
            if (0..3).all(|c| (rgb[c] / med[c] - 1.0).abs() < 0.08) {
                for (s, v) in sum.iter_mut().zip(rgb) {
                    *s += v as f64;
                }
                count += 1;
            }
        }
        if count < 50 {
            return med;
        }
        sum.map(|s| (s / count as f64) as f32)
    }

    /// The 3×3 means of frame and gain-corrected background for tile (tx, ty)'s pixels (the
    /// neighbours inside the image), and the inverse variance of their difference.
    fn pool_tile(
        &self,
        img: &Rgb,
        g: [f32; 3],
        tx: usize,
        ty: usize,
        out: &mut [([f32; 3], [f32; 3], f32)],
    ) {
        let (w, h) = (self.width as usize, self.height as usize);
        let (x0, y0) = ((tx * TILE).saturating_sub(1), (ty * TILE).saturating_sub(1));
        let (x1, y1) = (((tx + 1) * TILE + 1).min(w), ((ty + 1) * TILE + 1).min(h));
        let (lw, lh) = (x1 - x0, y1 - y0);
        // Row sums over three pixels (sliding), then columns.
        let mut rows = [([0.0f32; 3], [0.0f32; 3], 0.0f32, 0.0f32); (TILE + 2) * (TILE + 2)];
        for ly in 0..lh {
            let base = (y0 + ly) * w + x0;
            let at = |lx: usize| {
                let k = base + lx;
                let d = &img.data[k * 3..k * 3 + 3];
                let e = self.mean[k];
                // The sensor clips: a brighter exposure cannot show more than 255.
                let b = [0, 1, 2].map(|c| (e[c] * g[c]).min(255.0));
                ([d[0] as f32, d[1] as f32, d[2] as f32], b, self.var[k])
            };
            let mut acc = ([0.0f32; 3], [0.0f32; 3], 0.0f32, 0.0f32);
            let add =
                |acc: &mut ([f32; 3], [f32; 3], f32, f32), v: ([f32; 3], [f32; 3], f32), s: f32| {
                    for c in 0..3 {
                        acc.0[c] += s * v.0[c];
                        acc.1[c] += s * v.1[c];
                    }
                    acc.2 += s * v.2;
                    acc.3 += s;
                };
            add(&mut acc, at(0), 1.0);
            for lx in 0..lw {
                if lx + 1 < lw {
                    add(&mut acc, at(lx + 1), 1.0);
                }
                if lx >= 2 {
                    add(&mut acc, at(lx - 2), -1.0);
                }
                rows[ly * (TILE + 2) + lx] = acc;
            }
        }
        for y in ty * TILE..((ty + 1) * TILE).min(h) {
            let ly = y - y0;
            for x in tx * TILE..((tx + 1) * TILE).min(w) {
                let lx = x - x0;
                let (mut si, mut sb, mut sv, mut n) = ([0.0f32; 3], [0.0f32; 3], 0.0f32, 0.0f32);
                for yy in ly.saturating_sub(1)..(ly + 2).min(lh) {
                    let r = rows[yy * (TILE + 2) + lx];
                    for c in 0..3 {
                        si[c] += r.0[c];
                        sb[c] += r.1[c];
                    }
                    sv += r.2;
                    n += r.3;
                }
                // The mean of n differences has variance Σσ²/n².
                let inv_n = 1.0 / n;
                out[y * w + x] = (si.map(|v| v * inv_n), sb.map(|v| v * inv_n), n * n / sv);
            }
        }
    }

    /// The silhouette of `img` and what the view showed; the model learns from the frame (the
    /// hand's colour, slow changes of the background).
    pub fn segment(
        &mut self,
        img: &Rgb,
        s: &AdaptiveSettings,
        cleanup: &Cleanup,
    ) -> Result<(Mask, ViewReport), SegmentError> {
        super::check_image(img, self.width, self.height)?;
        s.validate()?;
        let (w, h) = (self.width as usize, self.height as usize);
        let g = self.estimate_gain(img);
        self.gain = g;
        let mut label = std::mem::take(&mut self.label);
        label.clear();
        label.resize(w * h, 0);
        let px = |k: usize| -> [f32; 3] {
            let d = &img.data[k * 3..k * 3 + 3];
            [d[0] as f32, d[1] as f32, d[2] as f32]
        };
        let bg = |k: usize| -> [f32; 3] {
            let e = self.mean[k];
            [0, 1, 2].map(|c| (e[c] * g[c]).min(255.0))
        };
        let unchanged = s.unchanged as f32;
        let changed = |k: usize| -> bool {
            let (i, b) = (px(k), bg(k));
            let d = [i[0] - b[0], i[1] - b[1], i[2] - b[2]];
            dot(d, d) * self.inv_var[k] >= unchanged
        };

        // 2. Changed tiles, from every other pixel of every other row, and their neighbours.
        let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let mut hit = vec![false; tw * th];
        for y in (0..h).step_by(2) {
            for x in (0..w).step_by(2) {
                if changed(y * w + x) {
                    hit[(y / TILE) * tw + x / TILE] = true;
                }
            }
        }
        let mut active = vec![false; tw * th];
        for ty in 0..th {
            for tx in 0..tw {
                if hit[ty * tw + tx] {
                    for ny in ty.saturating_sub(1)..(ty + 2).min(th) {
                        for nx in tx.saturating_sub(1)..(tx + 2).min(tw) {
                            active[ny * tw + nx] = true;
                        }
                    }
                }
            }
        }
        let examined = active.iter().filter(|&&a| a).count();

        // 3. Per pixel of the active tiles, on 3×3 means of frame and background (a third of
        //    the noise: a dark hand over a dark wall differs by little, but everywhere):
        //    0 unchanged, 1 surely foreground, 2 shadow-like.
        let (t_chroma, tol2) = (
            (s.max_chroma * s.max_chroma) as f32,
            (s.chroma_tolerance * s.chroma_tolerance) as f32,
        );
        let min_shadow = s.min_shadow as f32;
        let mut dir_sum = [0.0f64; 3];
        let mut dirs: Vec<[f32; 3]> = Vec::new();
        let mut sure = 0usize;
        let mut shadow_like = Vec::new();
        let mut pooled = std::mem::take(&mut self.pooled);
        pooled.resize(w * h, ([0.0; 3], [0.0; 3], 0.0));
        for ty in 0..th {
            for tx in 0..tw {
                if !active[ty * tw + tx] {
                    continue;
                }
                self.pool_tile(img, g, tx, ty, &mut pooled);
                for y in ty * TILE..((ty + 1) * TILE).min(h) {
                    for x in tx * TILE..((tx + 1) * TILE).min(w) {
                        let k = y * w + x;
                        let (i, b, iv) = pooled[k];
                        let d = [i[0] - b[0], i[1] - b[1], i[2] - b[2]];
                        if dot(d, d) * iv < unchanged {
                            continue;
                        }
                        let (bb, ib, ii) = (dot(b, b), dot(i, b), dot(i, i));
                        let fg = if bb < 1.0 {
                            true
                        } else {
                            let alpha = ib / bb;
                            let perp2 = (ii - alpha * ib).max(0.0);
                            (alpha > 1.0 && (alpha - 1.0).powi(2) * bb * iv > unchanged)
                                || alpha < min_shadow
                                || (perp2 * iv > t_chroma && perp2 > tol2 * ii)
                        };
                        if fg {
                            label[k] = 1;
                            sure += 1;
                            if ii > 40.0 * 40.0 {
                                let n = ii.sqrt();
                                let d = [i[0] / n, i[1] / n, i[2] / n];
                                for c in 0..3 {
                                    dir_sum[c] += d[c] as f64;
                                }
                                if sure.is_multiple_of(3) {
                                    dirs.push(d);
                                }
                            }
                        } else {
                            label[k] = 2;
                            shadow_like.push(k);
                        }
                    }
                }
            }
        }

        // 4. The foreground's colour line, then each shadow-like pixel.
        let line = colour_line(dir_sum, &dirs).or(self.skin);
        if let Some(l) = line {
            self.skin = Some(match self.skin {
                // Slowly in the rig; the first frame learns it outright.
                Some(old) if dirs.len() >= 30 => blend_line(old, l, 0.3),
                _ => l,
            });
        }
        let line = self.skin;
        let margin = s.margin as f32;
        let (mut ambiguous_at, mut textured_at) = (Vec::new(), Vec::new());
        for &k in &shadow_like {
            let (i, b, iv) = pooled[k];
            let (bb, ib, ii) = (dot(b, b), dot(i, b), dot(i, i));
            let r_shadow = (ii - ib * ib / bb).max(0.0) * iv;
            let fg = match line {
                // Nothing known of the hand's colour: the classic rule (darker than 0.4 of the
                // background is not a shadow).
                None => ib / bb < 0.4,
                Some(l) => {
                    let r_hand = l.distance2(i, iv);
                    if r_hand + margin < r_shadow {
                        true
                    } else if r_shadow + margin < r_hand {
                        false
                    } else if self.texture[k] >= 1.0 {
                        textured_at.push(k);
                        false
                    } else {
                        ambiguous_at.push(k);
                        true
                    }
                }
            };
            label[k] = if fg { 1 } else { 3 };
        }
        // Both colour lines explain these; the wall has texture here: a shadow keeps it.
        if !textured_at.is_empty() {
            // Summed-area tables over the pixels' box, or each patch summed alone if fewer.
            let patches = Patches::new(img, &self.mean, w, h, &textured_at);
            for &k in &textured_at {
                if patches.ncc(img, &self.mean, k) < s.shadow_ncc {
                    label[k] = 1;
                }
            }
        }
        // Neither colour nor texture tells: each connected region of these goes with what it
        // touches more, decided shadow or surely hand (a shadow on a wall of skin's colour
        // runs on into the shadow on the walls around it; the hand's dark side into the hand).
        let alpha = |k: usize| {
            let (i, b, _) = pooled[k];
            dot(i, b) / dot(b, b).max(1.0)
        };
        decide_regions(&mut label, w, h, &ambiguous_at, &alpha);
        self.pooled = pooled;

        // 5.–7. Within the box of the tiles with some foreground: clean-up, holes where the
        //    hand cannot be told from the wall filled, edges at half coverage, blind pixels.
        let skin_like =
            |k: usize| -> bool { line.is_some_and(|l| l.distance2(bg(k), self.inv_var[k]) < 6.0) };
        let mut mask = Mask::new(self.width, self.height);
        let (mut filled, mut blind, mut foreground) = (0usize, 0usize, 0usize);
        if let Some(crop) = Crop::around(&label, w, h, &active, tw, cleanup) {
            // Holes in one pass: the small ones, and those the hand could be in.
            let no_holes = Cleanup {
                max_hole: 0,
                ..*cleanup
            };
            let mut m = clean(&crop.cut_label(&label, 1), &no_holes)?;
            filled = fill_holes(&mut m, &crop, cleanup.max_hole, &|k| {
                label[k] == UNDECIDED_SHADOW || (label[k] == 0 && skin_like(k))
            });
            // Notches at the outline where the wall has the hand's colour: what a closing of
            // the silhouette adds there (a hand over such a wall is invisible, and a notch cut
            // into one view carves the hand away in all).
            let closed = square(&square(&m, NOTCH, true), NOTCH, false);
            for (c, (v, &z)) in m.data.iter_mut().zip(&closed.data).enumerate() {
                let k = crop.global(c % crop.w, c / crop.w);
                if *v == 0 && z != 0 && label[k] == 0 && skin_like(k) {
                    *v = 255;
                    filled += 1;
                }
            }
            if s.refine_edges {
                m = refine_edges(&m, &crop, img, &self.mean, g, &self.inv_var);
            }
            if line.is_some() {
                let near = square(&m, 6, true);
                for y in 0..crop.h {
                    for x in 0..crop.w {
                        let c = y * crop.w + x;
                        if near.data[c] != 0 && m.data[c] == 0 && skin_like(crop.global(x, y)) {
                            blind += 1;
                        }
                    }
                }
            }
            foreground = m.count();
            crop.paste(&m, &mut mask);
        }
        let ambiguous = filled + ambiguous_at.len();
        let confidence = if foreground == 0 {
            1.0
        } else {
            (1.0 - (ambiguous + blind) as f64 / foreground as f64).max(0.0)
        };

        // 8. Slow change: unchanged pixels of one row in 16, away from the hand.
        if s.adapt_rate > 0.0 {
            let rate = s.adapt_rate as f32;
            let inv_g = g.map(|v| if v > 0.0 { 1.0 / v } else { 1.0 });
            for y in (self.phase..h).step_by(ADAPT_ROWS) {
                for x in 0..w {
                    let k = y * w + x;
                    if label[k] != 0 || mask.data[k] != 0 {
                        continue;
                    }
                    let i = px(k);
                    let e = self.mean[k];
                    let d = [0, 1, 2].map(|c| i[c] - e[c] * g[c]);
                    if dot(d, d) * self.inv_var[k] >= unchanged {
                        continue;
                    }
                    for c in 0..3 {
                        self.mean[k][c] += rate * (i[c] * inv_g[c] - self.mean[k][c]);
                    }
                }
            }
            self.phase = (self.phase + 1) % ADAPT_ROWS;
        }
        self.label = label;
        Ok((
            mask,
            ViewReport {
                gain: g,
                foreground,
                ambiguous,
                blind,
                confidence,
                examined: examined as f64 / (tw * th) as f64,
            },
        ))
    }
}

impl ColourLine {
    /// Squared distance of colour `i` from the line in units of its noise (1/`iv`) and the
    /// line's own spread at that brightness.
    fn distance2(&self, i: [f32; 3], iv: f32) -> f32 {
        let (ii, along) = (dot(i, i), dot(i, self.dir));
        (ii - along * along).max(0.0) / (1.0 / iv + self.spread2 * ii)
    }
}

/// The direction of the colours `dirs` were sampled from (`sum` of all of them) and their
/// spread: the 75th percentile of their squared distance from it.
fn colour_line(sum: [f64; 3], dirs: &[[f32; 3]]) -> Option<ColourLine> {
    if dirs.len() < 30 {
        return None;
    }
    let n = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
    if n <= 0.0 {
        return None;
    }
    let dir = sum.map(|v| (v / n) as f32);
    let mut d2: Vec<f32> = dirs
        .iter()
        .map(|d| {
            let a = dot(*d, dir);
            (1.0 - a * a).max(0.0)
        })
        .collect();
    let q = d2.len() * 3 / 4;
    let (_, v, _) = d2.select_nth_unstable_by(q, f32::total_cmp);
    Some(ColourLine {
        dir,
        spread2: v.max(1e-4),
    })
}

fn blend_line(old: ColourLine, new: ColourLine, w: f32) -> ColourLine {
    let d = [0, 1, 2].map(|c| old.dir[c] * (1.0 - w) + new.dir[c] * w);
    let n = dot(d, d).sqrt();
    ColourLine {
        dir: d.map(|v| v / n),
        spread2: old.spread2 * (1.0 - w) + new.spread2 * w,
    }
}
