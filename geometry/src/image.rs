//! Binary masks and RGB images, with PNG reading and writing.

use std::io::{BufWriter, Read, Seek};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}: not a readable PNG: {msg}")]
    Decode { path: String, msg: String },
    #[error("{path}: {msg}")]
    Format { path: String, msg: String },
    #[error("{path}: the image is {got_w}x{got_h} pixels, expected {want_w}x{want_h}")]
    Size {
        path: String,
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
}

/// Largest image side read (a rig file's cameras are at most this wide and high): a PNG
/// header may claim any size, and its pixels are allocated before they are decoded.
pub const MAX_SIDE: u32 = 8192;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// What a file that is not a PNG is, from its first bytes (for the error message).
fn sniff(head: &[u8]) -> Option<&'static str> {
    Some(match head {
        [0xff, 0xd8, 0xff, ..] => "JPEG",
        [b'G', b'I', b'F', b'8', ..] => "GIF",
        [b'B', b'M', ..] => "BMP",
        [b'I', b'I', 42, 0, ..] | [b'M', b'M', 0, 42, ..] => "TIFF",
        [b'R', b'I', b'F', b'F', _, _, _, _, b'W', b'E', b'B', b'P', ..] => "WebP",
        [b'P', b'1'..=b'6', ..] => "PNM",
        _ => return None,
    })
}

/// Opens a PNG and reads its header: the file's signature checked first so that an empty
/// file, a JPEG renamed .png or a huge size is named as such rather than as a decoder error.
fn open_png(path: &Path) -> Result<png::Reader<std::io::BufReader<std::fs::File>>, ImageError> {
    let p = path.display().to_string();
    let io = |err| ImageError::Io {
        path: p.clone(),
        err,
    };
    let format = |msg: String| ImageError::Format {
        path: p.clone(),
        msg,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut head = [0u8; 12];
    let n = file.by_ref().take(12).read(&mut head).map_err(io)?;
    if len == 0 {
        return Err(format("empty file (0 bytes), not a PNG".into()));
    }
    if n < 8 || head[..8] != PNG_SIGNATURE {
        return Err(format(match sniff(&head[..n]) {
            Some(kind) => format!("not a PNG but a {kind} file"),
            None => "not a PNG: it does not start with the PNG signature".into(),
        }));
    }
    file.rewind().map_err(io)?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    // Palette and low bit depths to 8-bit grey or RGB(A), transparency to alpha, 16 bits to 8.
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let reader = dec.read_info().map_err(|e| decode_error(path, e))?;
    let (w, h) = reader.info().size();
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format(format!(
            "the image is {w}x{h} pixels: expected 1..={MAX_SIDE} on each side"
        )));
    }
    // png 0.17 takes a PLTE of any length and then panics expanding it (a length that is not
    // a multiple of 3, or over 256 entries; found by fuzzing): refuse it here.
    if let (png::ColorType::Indexed, Some(pal)) = (reader.info().color_type, &reader.info().palette)
    {
        if pal.is_empty() || pal.len() % 3 != 0 || pal.len() > 3 * 256 {
            return Err(format(format!(
                "its palette (PLTE) is {} bytes: expected 1 to 256 RGB entries (3 bytes each)",
                pal.len()
            )));
        }
    }
    Ok(reader)
}

fn decode_error(path: &Path, e: png::DecodingError) -> ImageError {
    let msg = match &e {
        png::DecodingError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            let len = std::fs::metadata(path).map_or(0, |m| m.len());
            format!("truncated: the file ends after {len} bytes, before its image does")
        }
        _ => e.to_string(),
    };
    ImageError::Decode {
        path: path.display().to_string(),
        msg,
    }
}

/// The size of the PNG at `path` from its header (its signature and header checked, the
/// pixels not decoded): a cheap check of many files before any is read.
pub fn png_size(path: &Path) -> Result<(u32, u32), ImageError> {
    Ok(open_png(path)?.info().size())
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

    /// Reads a PNG as a silhouette. Any colour type and bit depth is taken: a pixel is
    /// inside when its luminance — grey, or 0.3 R + 0.6 G + 0.1 B; palettes looked up; 16-bit
    /// samples by their high byte; low bit depths scaled to 0..=255 — composited over black
    /// by its alpha (transparent is outside) is at least 128. Empty files, other formats,
    /// truncated files and images over `MAX_SIDE` are errors naming the file.
    pub fn read_png(path: &Path) -> Result<Self, ImageError> {
        Self::read(path, None)
    }

    /// As [`Mask::read_png`], refusing (before decoding its pixels) an image that is not
    /// `width` × `height`: a silhouette must be its camera's image.
    pub fn read_png_sized(path: &Path, width: u32, height: u32) -> Result<Self, ImageError> {
        Self::read(path, Some((width, height)))
    }

    fn read(path: &Path, want: Option<(u32, u32)>) -> Result<Self, ImageError> {
        let p = path.display().to_string();
        let mut reader = open_png(path)?;
        let (w, h) = reader.info().size();
        if let Some((want_w, want_h)) = want.filter(|&s| s != (w, h)) {
            return Err(ImageError::Size {
                path: p,
                got_w: w,
                got_h: h,
                want_w,
                want_h,
            });
        }
        let (ct, depth) = reader.output_color_type();
        let ch = match ct {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            // EXPAND turns palettes into RGB(A); anything else is a decoder we do not know.
            png::ColorType::Indexed => 0,
        };
        if ch == 0 || depth != png::BitDepth::Eight {
            return Err(ImageError::Format {
                path: p,
                msg: format!("{ct:?} at {depth:?} bits is not expanded to 8-bit samples"),
            });
        }
        let mut buf = vec![0; reader.output_buffer_size()];
        reader
            .next_frame(&mut buf)
            .map_err(|e| decode_error(path, e))?;
        let mut m = Mask::new(w, h);
        for (px, out) in buf.chunks_exact(ch).zip(m.data.iter_mut()) {
            let lum = if ch >= 3 {
                (px[0] as u32 * 3 + px[1] as u32 * 6 + px[2] as u32) / 10
            } else {
                px[0] as u32
            };
            let lum = if ch % 2 == 0 {
                lum * px[ch - 1] as u32 / 255
            } else {
                lum
            };
            *out = if lum >= 128 { 255 } else { 0 };
        }
        Ok(m)
    }
}

impl Mask {
    /// Bounding box of the inside pixels: (x0, y0, x1, y1) inclusive, None when empty.
    pub fn bounds(&self) -> Option<(u32, u32, u32, u32)> {
        bounds_of(self.width, &self.data)
    }

    /// The mask grown by `r` pixels in every direction (a (2r+1)² square: a separable
    /// running maximum, rows then columns, over the inside's bounding box grown by `r`).
    pub fn dilated(&self, r: u32) -> Mask {
        let (w, h) = (self.width as usize, self.height as usize);
        if r == 0 || self.data.len() != w * h {
            return self.clone();
        }
        let Some((x0, y0, x1, y1)) = self.bounds() else {
            return self.clone();
        };
        let r = r as usize;
        let (x0, y0) = (
            (x0 as usize).saturating_sub(r),
            (y0 as usize).saturating_sub(r),
        );
        let (x1, y1) = ((x1 as usize + r).min(w - 1), (y1 as usize + r).min(h - 1));
        // Grows along lines of `n` pixels `stride` apart, starting at each of `starts`.
        let grow = |src: &[u8],
                    out: &mut [u8],
                    starts: &mut dyn Iterator<Item = usize>,
                    n: usize,
                    stride: usize| {
            for start in starts {
                let at = |i: usize| start + i * stride;
                let mut last: Option<usize> = None;
                for i in 0..n {
                    if src[at(i)] != 0 {
                        last = Some(i);
                    }
                    if last.is_some_and(|l| i - l <= r) {
                        out[at(i)] = 255;
                    }
                }
                last = None;
                for i in (0..n).rev() {
                    if src[at(i)] != 0 {
                        last = Some(i);
                    }
                    if last.is_some_and(|l| l - i <= r) {
                        out[at(i)] = 255;
                    }
                }
            }
        };
        let mut rows = vec![0u8; w * h];
        grow(
            &self.data,
            &mut rows,
            &mut (y0..=y1).map(|y| y * w + x0),
            x1 - x0 + 1,
            1,
        );
        let mut data = vec![0u8; w * h];
        grow(
            &rows,
            &mut data,
            &mut (x0..=x1).map(|x| y0 * w + x),
            y1 - y0 + 1,
            w,
        );
        Mask {
            width: self.width,
            height: self.height,
            data,
        }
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

    /// Reads a PNG as an 8-bit RGB camera image: grey is copied to the three channels, alpha
    /// composited over black, palettes looked up, 16-bit samples taken by their high byte. The
    /// same files are refused as by [`Mask::read_png`] (empty, other formats, truncated, huge).
    pub fn read_png(path: &Path) -> Result<Self, ImageError> {
        let mut reader = open_png(path)?;
        let (w, h) = reader.info().size();
        let (ct, depth) = reader.output_color_type();
        let ch = match ct {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Indexed => 0,
        };
        if ch == 0 || depth != png::BitDepth::Eight {
            return Err(ImageError::Format {
                path: path.display().to_string(),
                msg: format!("{ct:?} at {depth:?} bits is not expanded to 8-bit samples"),
            });
        }
        let mut buf = vec![0; reader.output_buffer_size()];
        reader
            .next_frame(&mut buf)
            .map_err(|e| decode_error(path, e))?;
        let mut img = Rgb::new(w, h, [0; 3]);
        for (px, out) in buf.chunks_exact(ch).zip(img.data.chunks_exact_mut(3)) {
            let a = if ch % 2 == 0 { px[ch - 1] as u32 } else { 255 };
            for (c, o) in out.iter_mut().enumerate() {
                let v = if ch >= 3 { px[c] } else { px[0] } as u32;
                *o = (v * a / 255) as u8;
            }
        }
        Ok(img)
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

#[cfg(test)]
mod tests {
    #[test]
    fn dilation_grows_a_pixel_into_a_square_and_keeps_the_border() {
        let mut m = Mask::new(9, 7);
        m.data[3 * 9 + 4] = 255;
        m.data[0] = 255;
        let d = m.dilated(2);
        // The centre pixel's 5 × 5 square and the corner's 3 × 3 quarter, which share
        // (2, 1) and (2, 2); nothing else.
        assert_eq!(d.count(), 25 + 9 - 2);
        for (x, y) in [(2, 1), (6, 5), (4, 3), (0, 0), (2, 2)] {
            assert!(d.get(x, y), "({x}, {y})");
        }
        for (x, y) in [(1, 3), (7, 3), (4, 6), (3, 0)] {
            assert!(!d.get(x, y), "({x}, {y})");
        }
        assert_eq!(m.dilated(0), m);
    }

    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("hc-image-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A PNG of `w` × `h` from raw samples, with a palette and transparency when given.
    fn encode(
        ct: png::ColorType,
        depth: png::BitDepth,
        (w, h): (u32, u32),
        data: &[u8],
        palette: Option<&[u8]>,
        trns: Option<&[u8]>,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(ct);
        enc.set_depth(depth);
        if let Some(p) = palette {
            enc.set_palette(p.to_vec());
        }
        if let Some(t) = trns {
            enc.set_trns(t.to_vec());
        }
        enc.write_header().unwrap().write_image_data(data).unwrap();
        out
    }

    /// The 4 × 2 test pattern: inside at (1, 0), (2, 0) and (3, 1).
    fn pattern() -> Mask {
        let mut m = Mask::new(4, 2);
        for i in [1, 2, 7] {
            m.data[i] = 255;
        }
        m
    }

    #[test]
    fn every_colour_type_and_depth_reads_as_the_same_silhouette() {
        use png::{BitDepth as B, ColorType as C};
        let d = dir("formats");
        let want = pattern();
        let on = |i: usize| want.data[i] != 0;
        let per =
            |f: &dyn Fn(bool) -> Vec<u8>| -> Vec<u8> { (0..8).flat_map(|i| f(on(i))).collect() };
        let grey16 = per(&|o| {
            if o {
                vec![0x80, 0x00]
            } else {
                vec![0x7f, 0xff]
            }
        });
        let rgb = per(&|o| {
            if o {
                vec![200, 200, 200]
            } else {
                vec![90, 60, 30]
            }
        });
        let rgba = per(&|o| {
            if o {
                vec![255, 255, 255, 255]
            } else {
                vec![255, 255, 255, 0]
            }
        });
        let ga = per(&|o| if o { vec![255, 200] } else { vec![255, 100] });
        let rgb16 = per(&|o| if o { vec![0xff; 6] } else { vec![0; 6] });
        // 1-bit grey, 4 pixels a row: 0b0110_0000, 0b0001_0000.
        let grey1 = [0b0110_0000u8, 0b0001_0000];
        let idx: Vec<u8> = (0..8).map(|i| on(i) as u8).collect();
        let cases: Vec<(&str, Vec<u8>)> = vec![
            (
                "grey8",
                encode(C::Grayscale, B::Eight, (4, 2), &want.data, None, None),
            ),
            (
                "grey16",
                encode(C::Grayscale, B::Sixteen, (4, 2), &grey16, None, None),
            ),
            (
                "grey1",
                encode(C::Grayscale, B::One, (4, 2), &grey1, None, None),
            ),
            ("rgb8", encode(C::Rgb, B::Eight, (4, 2), &rgb, None, None)),
            (
                "rgb16",
                encode(C::Rgb, B::Sixteen, (4, 2), &rgb16, None, None),
            ),
            // White everywhere, the background transparent (as image editors save masks).
            (
                "rgba8",
                encode(C::Rgba, B::Eight, (4, 2), &rgba, None, None),
            ),
            (
                "grey-alpha",
                encode(C::GrayscaleAlpha, B::Eight, (4, 2), &ga, None, None),
            ),
            (
                "palette",
                encode(
                    C::Indexed,
                    B::Eight,
                    (4, 2),
                    &idx,
                    Some(&[10, 10, 10, 250, 250, 250]),
                    None,
                ),
            ),
            (
                "palette-trns",
                encode(
                    C::Indexed,
                    B::Eight,
                    (4, 2),
                    &idx,
                    Some(&[255, 255, 255, 255, 255, 255]),
                    Some(&[0, 255]),
                ),
            ),
        ];
        for (name, bytes) in cases {
            let p = d.join(format!("{name}.png"));
            std::fs::write(&p, bytes).unwrap();
            let m = Mask::read_png(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(m, want, "{name}");
            assert_eq!(Mask::read_png_sized(&p, 4, 2).unwrap(), want, "{name}");
            assert_eq!(png_size(&p).unwrap(), (4, 2), "{name}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn files_that_are_not_silhouettes_are_named_errors() {
        let d = dir("bad");
        let good = d.join("good.png");
        pattern().write_png(&good).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let err = |name: &str, content: &[u8]| {
            let p = d.join(name);
            std::fs::write(&p, content).unwrap();
            let e = Mask::read_png(&p).unwrap_err().to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
            e
        };
        let e = err("empty.png", b"");
        assert!(e.ends_with("empty file (0 bytes), not a PNG"), "{e}");
        let e = err("photo.png", b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00");
        assert!(e.ends_with("not a PNG but a JPEG file"), "{e}");
        let e = err("text.png", b"hello");
        assert!(e.contains("does not start with the PNG signature"), "{e}");
        let cut = bytes.len() - 20;
        let e = err("cut.png", &bytes[..cut]);
        assert!(
            e.contains(&format!("truncated: the file ends after {cut} bytes")),
            "{e}"
        );
        // Cut inside the header: the size is not known either.
        let e = err("cut-header.png", &bytes[..20]);
        assert!(e.contains("truncated"), "{e}");
        // A header claiming 100000 × 1 pixels is refused before anything is allocated.
        let mut huge = bytes.clone();
        huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        let crc = crc32(&huge[12..29]);
        huge[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = err("huge.png", &huge);
        assert!(e.contains("100000x2 pixels: expected 1..=8192"), "{e}");
        let e = Mask::read_png_sized(&good, 640, 480)
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("good.png: the image is 4x2 pixels, expected 640x480"),
            "{e}"
        );
        let e = Mask::read_png(&d.join("missing.png"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("missing.png") && e.contains("No such file"),
            "{e}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// CRC-32 of a PNG chunk's type and data (ISO 3309), to forge a header.
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
}
