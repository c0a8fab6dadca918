//! Binary masks and RGB images, with PNG reading and writing.

use std::io::BufWriter;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}: not a readable PNG: {msg}")]
    Decode { path: String, msg: String },
    #[error("{path}: {msg}")]
    Format { path: String, msg: String },
}

/// A binary image: 0 outside, 255 inside, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Mask {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// Bounding box of the non-zero bytes of a row-major image `width` pixels wide (e.g. borrowed
/// from a frame set): (x0, y0, x1, y1) inclusive, None when all are zero. Rows are tested with
/// a branch-free OR (it vectorises; most rows are background), their ends eight bytes at a
/// time.
pub fn bounds_of(width: u32, data: &[u8]) -> Option<(u32, u32, u32, u32)> {
    let w = width as usize;
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (j, row) in data.chunks_exact(w.max(1)).enumerate() {
        if row.iter().fold(0u8, |a, &b| a | b) == 0 {
            continue;
        }
        x0 = x0.min(first_set(row) as u32);
        x1 = x1.max(last_set(row) as u32);
        y0 = y0.min(j as u32);
        y1 = j as u32;
    }
    (x0 != u32::MAX).then_some((x0, y0, x1, y1))
}

/// Index of the first non-zero byte of a row known to have one, eight bytes at a time.
fn first_set(row: &[u8]) -> usize {
    let mut chunks = row.chunks_exact(8);
    let mut at = 0;
    for c in chunks.by_ref() {
        let w = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        if w != 0 {
            return at + (w.trailing_zeros() / 8) as usize;
        }
        at += 8;
    }
    at + chunks.remainder().iter().position(|&b| b != 0).unwrap_or(0)
}

/// Index of the last non-zero byte of a row known to have one, eight bytes at a time.
fn last_set(row: &[u8]) -> usize {
    let mut chunks = row.rchunks_exact(8);
    let mut end = row.len();
    for c in chunks.by_ref() {
        let w = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        if w != 0 {
            return end - 1 - (w.leading_zeros() / 8) as usize;
        }
        end -= 8;
    }
    chunks
        .remainder()
        .iter()
        .rposition(|&b| b != 0)
        .unwrap_or(0)
}

impl Mask {
    pub fn new(width: u32, height: u32) -> Self {
        Mask {
            width,
            height,
            data: vec![0; (width * height) as usize],
        }
    }

    #[inline]
    pub fn get(&self, x: u32, y: u32) -> bool {
        self.data[(y * self.width + x) as usize] != 0
    }

    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }

    pub fn write_png(&self, path: &Path) -> Result<(), ImageError> {
        write_png(
            path,
            self.width,
            self.height,
            png::ColorType::Grayscale,
            &self.data,
        )
    }

    /// Reads a PNG of any colour type; a pixel is inside when its luminance is ≥ 128.
    pub fn read_png(path: &Path) -> Result<Self, ImageError> {
        let p = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|err| ImageError::Io {
            path: p.clone(),
            err,
        })?;
        let mut dec = png::Decoder::new(std::io::BufReader::new(file));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = dec.read_info().map_err(|e| ImageError::Decode {
            path: p.clone(),
            msg: e.to_string(),
        })?;
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| ImageError::Decode {
                path: p.clone(),
                msg: e.to_string(),
            })?;
        let (w, h) = (info.width, info.height);
        let ch = match info.color_type {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Indexed => {
                return Err(ImageError::Format {
                    path: p,
                    msg: "indexed PNG not expanded".into(),
                })
            }
        };
        if w == 0 || h == 0 {
            return Err(ImageError::Format {
                path: p,
                msg: "empty image".into(),
            });
        }
        let mut m = Mask::new(w, h);
        for i in 0..(w * h) as usize {
            let px = &buf[i * ch..i * ch + ch];
            let lum = if ch >= 3 {
                (px[0] as u32 * 3 + px[1] as u32 * 6 + px[2] as u32) / 10
            } else {
                px[0] as u32
            };
            m.data[i] = if lum >= 128 { 255 } else { 0 };
        }
        Ok(m)
    }
}

impl Mask {
    /// Bounding box of the inside pixels: (x0, y0, x1, y1) inclusive, None when empty.
    pub fn bounds(&self) -> Option<(u32, u32, u32, u32)> {
        bounds_of(self.width, &self.data)
    }

    /// Segmentation-like noise on the boundary: `passes` times, boundary pixels are eroded or
    /// dilated by one pixel in random patches about `patch` pixels across (a smooth random
    /// field decides which), so the outline wanders by up to `passes` pixels.
    pub fn jitter_boundary(&mut self, rng: &mut crate::rng::Rng, passes: u32, patch: u32) {
        let (w, h) = (self.width as i64, self.height as i64);
        let patch = patch.max(1) as i64;
        for _ in 0..passes {
            // Value noise on a coarse lattice, sign taken per pixel (bilinear).
            let (gw, gh) = (w / patch + 2, h / patch + 2);
            let lattice: Vec<f64> = (0..gw * gh).map(|_| rng.range(-1.0, 1.0)).collect();
            let field = |x: i64, y: i64| {
                let (fx, fy) = (x as f64 / patch as f64, y as f64 / patch as f64);
                let (ix, iy) = (fx.floor() as i64, fy.floor() as i64);
                let (tx, ty) = (fx - ix as f64, fy - iy as f64);
                let at = |i: i64, j: i64| lattice[(j.min(gh - 1) * gw + i.min(gw - 1)) as usize];
                let a = at(ix, iy) * (1.0 - tx) + at(ix + 1, iy) * tx;
                let b = at(ix, iy + 1) * (1.0 - tx) + at(ix + 1, iy + 1) * tx;
                a * (1.0 - ty) + b * ty
            };
            let src = self.data.clone();
            let get = |x: i64, y: i64| {
                x >= 0 && y >= 0 && x < w && y < h && src[(y * w + x) as usize] != 0
            };
            for y in 0..h {
                for x in 0..w {
                    let inside = get(x, y);
                    let edge = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                        .iter()
                        .any(|(dx, dy)| get(x + dx, y + dy) != inside);
                    if !edge {
                        continue;
                    }
                    let n = field(x, y);
                    let k = (y * w + x) as usize;
                    if inside && n < -0.2 {
                        self.data[k] = 0;
                    } else if !inside && n > 0.2 {
                        self.data[k] = 255;
                    }
                }
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Rgb {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl Rgb {
    pub fn new(width: u32, height: u32, fill: [u8; 3]) -> Self {
        let mut data = Vec::with_capacity((width * height * 3) as usize);
        for _ in 0..width * height {
            data.extend_from_slice(&fill);
        }
        Rgb {
            width,
            height,
            data,
        }
    }

    #[inline]
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = ((y as u32 * self.width + x as u32) * 3) as usize;
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    pub fn from_mask(m: &Mask, on: [u8; 3], off: [u8; 3]) -> Self {
        let mut img = Rgb::new(m.width, m.height, off);
        for (i, &v) in m.data.iter().enumerate() {
            if v != 0 {
                img.data[i * 3..i * 3 + 3].copy_from_slice(&on);
            }
        }
        img
    }

    /// Copies `src` with its top-left corner at (x, y).
    pub fn blit(&mut self, src: &Rgb, x: u32, y: u32) {
        for row in 0..src.height.min(self.height.saturating_sub(y)) {
            let n = src.width.min(self.width.saturating_sub(x)) as usize * 3;
            let d = (((y + row) * self.width + x) * 3) as usize;
            let s = (row * src.width * 3) as usize;
            self.data[d..d + n].copy_from_slice(&src.data[s..s + n]);
        }
    }

    /// Images side by side in rows of `per_row`, with a gap.
    pub fn tile(images: &[Rgb], per_row: usize, gap: u32, bg: [u8; 3]) -> Rgb {
        let per_row = per_row.max(1);
        let cw = images.iter().map(|i| i.width).max().unwrap_or(1);
        let ch = images.iter().map(|i| i.height).max().unwrap_or(1);
        let cols = per_row.min(images.len().max(1)) as u32;
        let rows = images.len().div_ceil(per_row).max(1) as u32;
        let mut out = Rgb::new(
            cols * cw + (cols + 1) * gap,
            rows * ch + (rows + 1) * gap,
            bg,
        );
        for (k, img) in images.iter().enumerate() {
            let (c, r) = ((k % per_row) as u32, (k / per_row) as u32);
            out.blit(img, gap + c * (cw + gap), gap + r * (ch + gap));
        }
        out
    }

    /// A line, for skeleton overlays.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), c: [u8; 3], thick: i64) {
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).clamp(1, 20_000);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            for dy in -thick / 2..=thick / 2 {
                for dx in -thick / 2..=thick / 2 {
                    self.put(x.floor() as i64 + dx, y.floor() as i64 + dy, c);
                }
            }
        }
    }

    pub fn dot(&mut self, p: (f64, f64), r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(p.0.floor() as i64 + dx, p.1.floor() as i64 + dy, c);
                }
            }
        }
    }

    pub fn write_png(&self, path: &Path) -> Result<(), ImageError> {
        write_png(
            path,
            self.width,
            self.height,
            png::ColorType::Rgb,
            &self.data,
        )
    }
}

fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    ct: png::ColorType,
    data: &[u8],
) -> Result<(), ImageError> {
    let p = path.display().to_string();
    let file = std::fs::File::create(path).map_err(|err| ImageError::Io {
        path: p.clone(),
        err,
    })?;
    let mut enc = png::Encoder::new(BufWriter::new(file), w, h);
    enc.set_color(ct);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut wr = enc.write_header().map_err(|e| ImageError::Format {
        path: p.clone(),
        msg: e.to_string(),
    })?;
    wr.write_image_data(data).map_err(|e| ImageError::Format {
        path: p,
        msg: e.to_string(),
    })?;
    Ok(())
}
