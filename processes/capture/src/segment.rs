//! Silhouettes from colour camera images: a per-pixel background model or a chroma key, then
//! morphological clean-up and removal of small components. Pure: images in, masks out.
//!
//! Background model (Horprasert, Harwood & Davis 1999): each pixel's expected colour E and
//! spread σ per channel from N ≥ 1 empty frames. A pixel I is compared by its brightness
//! distortion α (the scale of E nearest to I, in σ units) and its chromaticity distortion
//! CD = ‖(I − αE)/σ‖: a shadow scales the background's colour (α < 1, CD small) and stays
//! background; the hand changes the colour (CD large), or is much darker than any shadow, or
//! brighter than the background.
//!
//! Not done here: the forearm cut at the wrist (thesis §3.5.3); the masks keep what the camera
//! sees of the arm.

use handclay_geometry::image::{Mask, Rgb};

pub mod adaptive;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SegmentError {
    #[error("the background model needs at least one empty frame, got none")]
    NoBackgroundFrames,
    #[error("background frame {index} is {got_w}x{got_h} pixels, the first is {want_w}x{want_h}")]
    BackgroundSize {
        index: usize,
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error("the image is {got_w}x{got_h} pixels, the background is {want_w}x{want_h}")]
    ImageSize {
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error("the masks differ in size: {a_w}x{a_h} and {b_w}x{b_h}")]
    MaskSize {
        a_w: u32,
        a_h: u32,
        b_w: u32,
        b_h: u32,
    },
    #[error("an image of {width}x{height} pixels has {got} bytes, not {want}")]
    Data {
        width: u32,
        height: u32,
        got: usize,
        want: usize,
    },
    #[error("{name} = {value}: {why}")]
    Parameter {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
}

fn check_data(img: &Rgb) -> Result<(), SegmentError> {
    let want = img.width as usize * img.height as usize * 3;
    if img.data.len() != want {
        return Err(SegmentError::Data {
            width: img.width,
            height: img.height,
            got: img.data.len(),
            want,
        });
    }
    Ok(())
}

/// `img`'s bytes are whole and it is `width` × `height` (the background's size).
fn check_image(img: &Rgb, width: u32, height: u32) -> Result<(), SegmentError> {
    check_data(img)?;
    if (img.width, img.height) != (width, height) {
        return Err(SegmentError::ImageSize {
            got_w: img.width,
            got_h: img.height,
            want_w: width,
            want_h: height,
        });
    }
    Ok(())
}

fn positive(name: &'static str, value: f64) -> Result<(), SegmentError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SegmentError::Parameter {
            name,
            value,
            why: "must be a positive number",
        })
    }
}

/// Decision thresholds of the background model.
#[derive(Clone, Copy, Debug)]
pub struct BackgroundThresholds {
    /// Chromaticity distortion (in σ) above which a pixel is foreground. Under noise alone
    /// CD² is χ² with 2 degrees of freedom: 5 is a false alarm in ~4·10⁻⁶ pixels.
    pub max_chroma: f64,
    /// Brightness ratio α below which a pixel is too dark to be a shadow (foreground).
    pub min_brightness: f64,
    /// Brightness increase (in σ of α) above which a pixel is foreground (brighter than
    /// the background can be).
    pub max_brighter: f64,
}

impl Default for BackgroundThresholds {
    fn default() -> Self {
        BackgroundThresholds {
            max_chroma: 5.0,
            min_brightness: 0.4,
            max_brighter: 6.0,
        }
    }
}

/// Per-pixel colour statistics of the empty scene.
#[derive(Clone, Debug)]
pub struct BackgroundModel {
    pub width: u32,
    pub height: u32,
    mean: Vec<[f32; 3]>,
    /// 1/σ per channel, σ including the uncertainty of the mean.
    inv_sigma: Vec<[f32; 3]>,
}

impl BackgroundModel {
    /// The model from empty frames. `noise` is the sensor's σ in grey levels when there is
    /// one frame (nothing to measure it from); with several, a pixel's σ is the larger of its
    /// own spread and the image's average spread (a handful of frames measures one pixel's
    /// spread poorly), and never below one grey level (quantisation).
    pub fn from_frames(frames: &[Rgb], noise: f64) -> Result<Self, SegmentError> {
        positive("noise", noise)?;
        let first = frames.first().ok_or(SegmentError::NoBackgroundFrames)?;
        for (index, f) in frames.iter().enumerate() {
            check_data(f)?;
            if (f.width, f.height) != (first.width, first.height) {
                return Err(SegmentError::BackgroundSize {
                    index,
                    got_w: f.width,
                    got_h: f.height,
                    want_w: first.width,
                    want_h: first.height,
                });
            }
        }
        let n = (first.width * first.height) as usize;
        let nf = frames.len() as f64;
        let mut mean = vec![[0.0f32; 3]; n];
        let mut var = vec![[0.0f32; 3]; n];
        let mut total = [0.0f64; 3];
        for k in 0..n {
            for c in 0..3 {
                let s: f64 = frames.iter().map(|f| f.data[k * 3 + c] as f64).sum();
                let m = s / nf;
                let v = if frames.len() > 1 {
                    frames
                        .iter()
                        .map(|f| (f.data[k * 3 + c] as f64 - m).powi(2))
                        .sum::<f64>()
                        / (nf - 1.0)
                } else {
                    0.0
                };
                mean[k][c] = m as f32;
                var[k][c] = v as f32;
                total[c] += v;
            }
        }
        let floor = total.map(|t| {
            if frames.len() > 1 {
                (t / n.max(1) as f64).max(1.0)
            } else {
                noise * noise
            }
        });
        // I − αE has the noise of I and of the mean of N frames.
        let spread = 1.0 + 1.0 / nf;
        let inv_sigma = var
            .iter()
            .map(|v| {
                let mut s = [0.0f32; 3];
                for c in 0..3 {
                    s[c] = (1.0 / ((v[c] as f64).max(floor[c]) * spread).sqrt()) as f32;
                }
                s
            })
            .collect();
        Ok(BackgroundModel {
            width: first.width,
            height: first.height,
            mean,
            inv_sigma,
        })
    }

    /// Foreground (255) where the image differs from the background by more than its noise
    /// and more than a shadow would make it.
    pub fn foreground(&self, img: &Rgb, t: &BackgroundThresholds) -> Result<Mask, SegmentError> {
        check_image(img, self.width, self.height)?;
        positive("max_chroma", t.max_chroma)?;
        positive("max_brighter", t.max_brighter)?;
        let mut m = Mask::new(img.width, img.height);
        for (k, px) in img.data.chunks_exact(3).enumerate() {
            let (e, s) = (self.mean[k], self.inv_sigma[k]);
            let (mut ie, mut ee) = (0.0f64, 0.0f64);
            for c in 0..3 {
                let (i, e) = (px[c] as f64 * s[c] as f64, e[c] as f64 * s[c] as f64);
                ie += i * e;
                ee += e * e;
            }
            let fg = if ee < 1e-9 {
                // A black background pixel: anything visibly brighter is foreground.
                px.iter()
                    .zip(s)
                    .any(|(&i, s)| i as f64 * s as f64 > t.max_chroma)
            } else {
                let alpha = ie / ee;
                let cd2: f64 = (0..3)
                    .map(|c| ((px[c] as f64 - alpha * e[c] as f64) * s[c] as f64).powi(2))
                    .sum();
                cd2 > t.max_chroma * t.max_chroma
                    || alpha < t.min_brightness
                    || (alpha - 1.0) * ee.sqrt() > t.max_brighter
            };
            if fg {
                m.data[k] = 255;
            }
        }
        Ok(m)
    }
}

/// A coloured backdrop's key: a pixel is background when its chromaticity (r, g, b)/(r+g+b)
/// is within `tolerance` of the key's — shading and shadows on the backdrop change its
/// brightness, not its chromaticity — or when it is too dark to tell (a deep shadow).
#[derive(Clone, Copy, Debug)]
pub struct ChromaKey {
    pub key: [u8; 3],
    /// Euclidean distance in chromaticity (0..√2); 0.1 by default.
    pub tolerance: f64,
    /// Mean grey level below which a pixel is background (its chromaticity is mostly noise).
    pub dark_level: f64,
}

impl ChromaKey {
    pub fn new(key: [u8; 3]) -> Self {
        ChromaKey {
            key,
            tolerance: 0.1,
            dark_level: 20.0,
        }
    }

    pub fn foreground(&self, img: &Rgb) -> Result<Mask, SegmentError> {
        check_data(img)?;
        positive("tolerance", self.tolerance)?;
        let sum: u32 = self.key.iter().map(|&v| v as u32).sum();
        if sum == 0 {
            return Err(SegmentError::Parameter {
                name: "key",
                value: 0.0,
                why: "black has no chromaticity: choose a coloured key",
            });
        }
        let key = self.key.map(|v| v as f64 / sum as f64);
        let mut m = Mask::new(img.width, img.height);
        for (k, px) in img.data.chunks_exact(3).enumerate() {
            let s: f64 = px.iter().map(|&v| v as f64).sum();
            if s < 3.0 * self.dark_level {
                continue;
            }
            let d2: f64 = (0..3).map(|c| (px[c] as f64 / s - key[c]).powi(2)).sum();
            if d2 > self.tolerance * self.tolerance {
                m.data[k] = 255;
            }
        }
        Ok(m)
    }
}

/// Morphological clean-up of a raw foreground mask.
#[derive(Clone, Copy, Debug)]
pub struct Cleanup {
    /// Opening radius (square structuring element of side 2r+1): removes specks and spurs.
    pub open: u32,
    /// Closing radius: fills pinholes and cracks.
    pub close: u32,
    /// Components (8-connected) smaller than this many pixels are removed…
    pub min_area: usize,
    /// …and so are those smaller than this fraction of the largest (the hand).
    pub min_fraction: f64,
    /// Holes (4-connected background enclosed by foreground) up to this many pixels are filled.
    pub max_hole: usize,
}

impl Default for Cleanup {
    fn default() -> Self {
        Cleanup {
            open: 1,
            close: 1,
            min_area: 50,
            min_fraction: 0.05,
            max_hole: 16,
        }
    }
}

/// Dilation (`grow`) or erosion of a mask by a (2r+1)² square: r passes of the 3×3 square
/// (their Minkowski sum), each a row then a column pass of byte-wise OR / AND over whole rows
/// (it vectorises). Outside the image counts as background for dilation and as foreground for
/// erosion, so that a hand cut by the image border is not eaten from there.
fn square(m: &Mask, r: u32, grow: bool) -> Mask {
    let (w, h) = (m.width as usize, m.height as usize);
    // Masks hold 0 and 255, or any non-zero for set: 0 / 255 for the byte-wise AND.
    let mut data: Vec<u8> = m
        .data
        .iter()
        .map(|&v| if v != 0 { 255 } else { 0 })
        .collect();
    if w == 0 || h == 0 {
        return m.clone();
    }
    let pad: u8 = if grow { 0 } else { 255 };
    let op = |a: u8, b: u8| if grow { a | b } else { a & b };
    let mut rows = vec![0u8; w * h];
    let mut line = vec![pad; w + 2];
    for _ in 0..r {
        for y in 0..h {
            line[1..w + 1].copy_from_slice(&data[y * w..(y + 1) * w]);
            let out = &mut rows[y * w..(y + 1) * w];
            for (x, o) in out.iter_mut().enumerate() {
                *o = op(op(line[x], line[x + 1]), line[x + 2]);
            }
        }
        for y in 0..h {
            let (up, down) = (y.checked_sub(1), (y + 1 < h).then_some(y + 1));
            let out = &mut data[y * w..(y + 1) * w];
            out.copy_from_slice(&rows[y * w..(y + 1) * w]);
            for n in [up, down] {
                match n {
                    Some(n) => {
                        for (o, &v) in out.iter_mut().zip(&rows[n * w..(n + 1) * w]) {
                            *o = op(*o, v);
                        }
                    }
                    None => out.iter_mut().for_each(|o| *o = op(*o, pad)),
                }
            }
        }
    }
    Mask {
        width: m.width,
        height: m.height,
        data,
    }
}

/// Connected components of the pixels equal to `value` (8- or 4-connected): a label per pixel
/// (0 = not `value`, else 1 + index) and each component's area and whether it touches the border.
/// By runs: each row's runs of `value` joined (union–find) to the previous row's runs they
/// touch, so the work is per run, not per pixel and neighbour.
fn components(m: &Mask, value: bool, eight: bool) -> (Vec<u32>, Vec<(usize, bool)>) {
    let (w, h) = (m.width as usize, m.height as usize);
    // Runs as (row, x0, x1 exclusive).
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    let mut row_start = Vec::with_capacity(h + 1);
    for y in 0..h {
        row_start.push(runs.len());
        let row = &m.data[y * w..(y + 1) * w];
        let mut x = 0;
        while x < w {
            if (row[x] != 0) != value {
                x += 1;
                continue;
            }
            let x0 = x;
            while x < w && (row[x] != 0) == value {
                x += 1;
            }
            runs.push((y, x0, x));
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let reach = usize::from(eight);
    for y in 1..h {
        let (prev, cur) = (
            row_start[y - 1]..row_start[y],
            row_start[y]..row_start[y + 1],
        );
        let mut j = prev.start;
        for i in cur {
            let (_, a0, a1) = runs[i];
            // Previous-row runs overlapping [a0 − reach, a1 + reach).
            while j < prev.end && runs[j].2 + reach <= a0 {
                j += 1;
            }
            let mut k = j;
            while k < prev.end && runs[k].1 < a1 + reach {
                let (ri, rk) = (root(&mut parent, i), root(&mut parent, k));
                if ri != rk {
                    parent[ri.max(rk)] = ri.min(rk);
                }
                k += 1;
            }
        }
    }
    let mut id = vec![0u32; runs.len()];
    let mut comps: Vec<(usize, bool)> = Vec::new();
    let mut label = vec![0u32; w * h];
    for i in 0..runs.len() {
        let r = root(&mut parent, i);
        if r == i {
            comps.push((0, false));
            id[i] = comps.len() as u32;
        } else {
            id[i] = id[r];
        }
        let (y, x0, x1) = runs[i];
        let c = &mut comps[id[i] as usize - 1];
        c.0 += x1 - x0;
        c.1 |= y == 0 || y == h - 1 || x0 == 0 || x1 == w;
        label[y * w + x0..y * w + x1].fill(id[i]);
    }
    (label, comps)
}

/// Opening, closing, small components removed, small holes filled.
pub fn clean(raw: &Mask, c: &Cleanup) -> Result<Mask, SegmentError> {
    if !(0.0..=1.0).contains(&c.min_fraction) {
        return Err(SegmentError::Parameter {
            name: "min_fraction",
            value: c.min_fraction,
            why: "must be in 0..=1",
        });
    }
    let opened = square(&square(raw, c.open, false), c.open, true);
    let mut m = square(&square(&opened, c.close, true), c.close, false);
    let (label, comps) = components(&m, true, true);
    let largest = comps.iter().map(|c| c.0).max().unwrap_or(0);
    let keep: Vec<bool> = comps
        .iter()
        .map(|&(a, _)| a >= c.min_area && a as f64 >= c.min_fraction * largest as f64)
        .collect();
    for (v, &l) in m.data.iter_mut().zip(&label) {
        if l != 0 && !keep[l as usize - 1] {
            *v = 0;
        }
    }
    if c.max_hole > 0 {
        let (label, holes) = components(&m, false, false);
        for (v, &l) in m.data.iter_mut().zip(&label) {
            if l != 0 {
                let (area, border) = holes[l as usize - 1];
                if !border && area <= c.max_hole {
                    *v = 255;
                }
            }
        }
    }
    Ok(m)
}

/// Intersection over union of two masks' set pixels (1 when both are empty).
pub fn iou(a: &Mask, b: &Mask) -> Result<f64, SegmentError> {
    if (a.width, a.height) != (b.width, b.height) || a.data.len() != b.data.len() {
        return Err(SegmentError::MaskSize {
            a_w: a.width,
            a_h: a.height,
            b_w: b.width,
            b_h: b.height,
        });
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.data.iter().zip(&b.data) {
        inter += usize::from(x != 0 && y != 0);
        union += usize::from(x != 0 || y != 0);
    }
    Ok(if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use handclay_geometry::rng::Rng;

    const W: u32 = 96;
    const H: u32 = 72;

    /// A textured background: 8-px squares of distinct cool colours.
    fn texture(x: u32, y: u32) -> [f64; 3] {
        let cell = ((x / 8) * 7 + (y / 8) * 13) % 5;
        [
            [60.0, 90.0, 160.0],
            [120.0, 120.0, 120.0],
            [50.0, 140.0, 80.0],
            [150.0, 110.0, 190.0],
            [200.0, 200.0, 210.0],
        ][cell as usize]
    }

    /// `f(x, y)` gives a pixel's noise-free colour; Gaussian noise of σ = 3 is added.
    fn image(rng: &mut Rng, f: impl Fn(u32, u32) -> [f64; 3]) -> Rgb {
        let mut img = Rgb::new(W, H, [0; 3]);
        for y in 0..H {
            for x in 0..W {
                let c = f(x, y).map(|v| (v + 3.0 * rng.gauss()).round().clamp(0.0, 255.0) as u8);
                img.put(x as i64, y as i64, c);
            }
        }
        img
    }

    fn disc(x: u32, y: u32, cx: f64, cy: f64, r: f64) -> bool {
        (x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2) <= r * r
    }

    fn truth(f: impl Fn(u32, u32) -> bool) -> Mask {
        let mut m = Mask::new(W, H);
        for y in 0..H {
            for x in 0..W {
                if f(x, y) {
                    m.data[(y * W + x) as usize] = 255;
                }
            }
        }
        m
    }

    fn model(rng: &mut Rng) -> BackgroundModel {
        let frames: Vec<Rgb> = (0..3).map(|_| image(rng, texture)).collect();
        BackgroundModel::from_frames(&frames, 3.0).unwrap()
    }

    #[test]
    fn a_shadow_on_the_textured_background_stays_background() {
        let mut rng = Rng::new(1);
        let bg = model(&mut rng);
        // A soft-edged shadow: brightness × 0.55 in the middle, chromaticity kept.
        let img = image(&mut rng, |x, y| {
            let d = ((x as f64 - 48.0).powi(2) + (y as f64 - 36.0).powi(2)).sqrt();
            let k = 1.0 - 0.45 * (1.0 - (d - 18.0) / 6.0).clamp(0.0, 1.0);
            texture(x, y).map(|v| v * k)
        });
        let raw = bg
            .foreground(&img, &BackgroundThresholds::default())
            .unwrap();
        assert!(
            raw.count() <= 3,
            "{} shadow pixels called foreground",
            raw.count()
        );
        assert_eq!(clean(&raw, &Cleanup::default()).unwrap().count(), 0);
        // The same darkening with a colour change is not a shadow.
        let tinted = image(&mut rng, |x, y| {
            let c = texture(x, y);
            if disc(x, y, 48.0, 36.0, 12.0) {
                [c[0] * 0.55 + 30.0, c[1] * 0.55, c[2] * 0.4]
            } else {
                c
            }
        });
        let raw = bg
            .foreground(&tinted, &BackgroundThresholds::default())
            .unwrap();
        let want = truth(|x, y| disc(x, y, 48.0, 36.0, 12.0));
        assert!(iou(&raw, &want).unwrap() > 0.9);
    }

    #[test]
    fn a_skin_coloured_object_is_found_with_its_shadow_left_out() {
        let mut rng = Rng::new(2);
        let bg = model(&mut rng);
        let inside = |x, y| disc(x, y, 40.0, 30.0, 16.0);
        let img = image(&mut rng, |x, y| {
            if inside(x, y) {
                // Shaded skin, dark at one side.
                let k = 0.45 + 0.55 * (x as f64 - 24.0) / 32.0;
                [205.0 * k, 150.0 * k, 120.0 * k]
            } else if disc(x, y, 48.0, 38.0, 16.0) {
                texture(x, y).map(|v| v * 0.6)
            } else {
                texture(x, y)
            }
        });
        let raw = bg
            .foreground(&img, &BackgroundThresholds::default())
            .unwrap();
        let got = clean(&raw, &Cleanup::default()).unwrap();
        let want = truth(inside);
        let score = iou(&got, &want).unwrap();
        assert!(score > 0.98, "IoU {score}");
    }

    #[test]
    fn chroma_key_finds_the_object_and_keeps_the_boards_shadow_out() {
        let mut rng = Rng::new(3);
        let key = [40u8, 75, 190];
        let inside = |x, y| disc(x, y, 50.0, 34.0, 14.0);
        let img = image(&mut rng, |x, y| {
            let b = key.map(|v| v as f64 * (1.1 - 0.3 * x as f64 / W as f64));
            if inside(x, y) {
                [190.0, 140.0, 112.0]
            } else if disc(x, y, 58.0, 42.0, 14.0) {
                b.map(|v| v * 0.6)
            } else {
                b
            }
        });
        let raw = ChromaKey::new(key).foreground(&img).unwrap();
        let got = clean(&raw, &Cleanup::default()).unwrap();
        let score = iou(&got, &truth(inside)).unwrap();
        assert!(score > 0.98, "IoU {score}");
        assert!(matches!(
            ChromaKey::new([0, 0, 0]).foreground(&img),
            Err(SegmentError::Parameter { name: "key", .. })
        ));
    }

    #[test]
    fn small_components_and_holes_are_removed_and_the_largest_kept() {
        let mut raw = truth(|x, y| disc(x, y, 30.0, 30.0, 15.0) || disc(x, y, 80.0, 20.0, 3.0));
        raw.data[(60 * W + 10) as usize] = 255; // a speck
        raw.data[(30 * W + 30) as usize] = 0; // a pinhole
        for x in 24..29 {
            for y in 28..31 {
                raw.data[(y * W + x) as usize] = 0; // a 15-px hole: under max_hole
            }
        }
        let got = clean(&raw, &Cleanup::default()).unwrap();
        let want = truth(|x, y| disc(x, y, 30.0, 30.0, 15.0));
        let score = iou(&got, &want).unwrap();
        assert!(score > 0.99, "IoU {score}");
        assert!(!got.get(80, 20), "the 29-px blob is gone");
        assert!(!got.get(10, 60), "the speck is gone");
        assert!(got.get(30, 30) && got.get(26, 29), "the holes are filled");
        // With no size limits the blob stays.
        let keep_all = Cleanup {
            min_area: 0,
            min_fraction: 0.0,
            ..Cleanup::default()
        };
        assert!(clean(&raw, &keep_all).unwrap().get(80, 20));
    }

    #[test]
    fn sizes_and_empty_sets_are_errors_not_panics() {
        let mut rng = Rng::new(4);
        assert_eq!(
            BackgroundModel::from_frames(&[], 3.0).unwrap_err(),
            SegmentError::NoBackgroundFrames
        );
        let a = image(&mut rng, texture);
        let small = Rgb::new(W - 1, H, [0; 3]);
        assert!(matches!(
            BackgroundModel::from_frames(&[a.clone(), small.clone()], 3.0),
            Err(SegmentError::BackgroundSize { index: 1, .. })
        ));
        let bg = BackgroundModel::from_frames(std::slice::from_ref(&a), 3.0).unwrap();
        assert!(matches!(
            bg.foreground(&small, &BackgroundThresholds::default()),
            Err(SegmentError::ImageSize { got_w: 95, .. })
        ));
        let mut torn = a.clone();
        torn.data.pop();
        assert!(matches!(
            bg.foreground(&torn, &BackgroundThresholds::default()),
            Err(SegmentError::Data { .. })
        ));
        assert!(matches!(
            BackgroundModel::from_frames(&[a], f64::NAN),
            Err(SegmentError::Parameter { name: "noise", .. })
        ));
        assert!(matches!(
            iou(&Mask::new(2, 2), &Mask::new(2, 3)),
            Err(SegmentError::MaskSize { .. })
        ));
        assert_eq!(iou(&Mask::new(2, 2), &Mask::new(2, 2)).unwrap(), 1.0);
    }
}
