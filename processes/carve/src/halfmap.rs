//! A view's silhouette prepared for rectangle tests: its bounding box, and one of the pixels
//! (for scanning), a signed half distance map (thesis Fig. 3.8) or a summed-area table (both
//! for O(1) tests).
//!
//! Summed-area table: u32 counts of silhouette pixels above and left of each pixel of the box,
//! with a zero row and column in front, so a rectangle's count is four look-ups and a test is
//! count == 0 (background) or count == area (inside). It is built with one add per pixel and
//! no comparisons, about a tenth of the map's cost, and tests any rectangle in four loads where
//! the map walks squares along elongated ones.
//!
//! Half distance map, one signed i16 per pixel of the silhouette's bounding box: +s at a
//! silhouette pixel where s is the side of the largest square with that pixel as its
//! minimum-(i, j) corner lying inside the silhouette, −s at a background pixel for the largest
//! background square. Everything outside the bounding box is background, so only rectangles
//! clipped to the box are ever tested and the map is exact for them.

// Lane- and pixel-indexed loops are written out on purpose: they vectorise.
#![allow(clippy::needless_range_loop)]

use crate::projection::Rect;
use handclay_geometry::image::{bounds_of, Mask};

/// Class of an octant in one view.
pub(crate) const OUT: u8 = 0;
pub(crate) const GRAY: u8 = 1;
/// Inside, and the whole projection lies in the image.
pub(crate) const IN: u8 = 2;
/// Unknown-outside mode: the part in the image is inside, some of it is outside the image.
pub(crate) const IN_PART: u8 = 3;
/// Unknown-outside mode: wholly outside the image (or behind the camera).
pub(crate) const UNSEEN: u8 = 4;

/// Results of a rectangle test.
const R_IN: u8 = 0;
const R_OUT: u8 = 1;
const R_MIXED: u8 = 2;

/// Map value standing for "background extending beyond the box".
const BIG: i16 = 16383;

/// What a view's silhouette is prepared into (besides its bounding box).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prep {
    /// The box's pixels, for scanning.
    Pixels,
    /// The signed half distance map.
    Map,
    /// The summed-area table.
    Sums,
}

/// A silhouette prepared for rectangle tests.
#[derive(Clone, Debug, Default)]
pub struct HalfMap {
    pub width: i32,
    pub height: i32,
    /// Silhouette bounding box x0..=x1, y0..=y1 (x1 < x0 when the silhouette is empty).
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
    /// Box width (row stride of `map` and `pix`).
    rw: i32,
    /// Signed half distance map over the box (empty unless built).
    map: Vec<i16>,
    /// The box's pixels, 1 inside (empty unless built).
    pix: Vec<u8>,
    /// Summed-area table, (rw + 1) × (rh + 1), row stride rw + 1 (empty unless built).
    sums: Vec<u32>,
}

impl HalfMap {
    /// Prepares `mask`: its bounding box, and what `prep` names.
    pub fn build(mask: &Mask, prep: Prep) -> HalfMap {
        let mut h = HalfMap::default();
        h.rebuild(mask.width, mask.height, &mask.data, prep);
        h
    }

    /// Prepares a `width` × `height` silhouette (row-major, non-zero inside; `data` may be
    /// borrowed straight from a frame set) into `prep`, reusing buffers.
    pub fn rebuild(&mut self, width: u32, height: u32, data: &[u8], prep: Prep) {
        let (w, hgt) = (width as usize, height as usize);
        debug_assert_eq!(data.len(), w * hgt);
        self.width = w as i32;
        self.height = hgt as i32;
        self.map.clear();
        self.pix.clear();
        self.sums.clear();
        let Some((x0, y0, x1, y1)) = bounds_of(width, &data[..w * hgt]) else {
            (self.x0, self.y0, self.x1, self.y1, self.rw) = (0, 0, -1, -1, 0);
            return;
        };
        let (x0, y0, x1, y1) = (x0 as usize, y0 as usize, x1 as usize, y1 as usize);
        (self.x0, self.y0, self.x1, self.y1) = (x0 as i32, y0 as i32, x1 as i32, y1 as i32);
        let rw = x1 - x0 + 1;
        let rh = y1 - y0 + 1;
        self.rw = rw as i32;
        match prep {
            Prep::Pixels => {
                self.pix.reserve(rw * rh);
                for j in y0..=y1 {
                    let row = &data[j * w + x0..=j * w + x1];
                    self.pix.extend(row.iter().map(|&b| (b != 0) as u8));
                }
            }
            Prep::Map => {
                self.map.resize(rw * rh, 0);
                build_map(data, w, x0, y0, rw, rh, &mut self.map);
            }
            Prep::Sums => {
                self.sums.resize((rw + 1) * (rh + 1), 0);
                build_sums(data, w, x0, y0, rw, rh, &mut self.sums);
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.x1 < self.x0
    }

    /// Bytes held by the map and pixel copy.
    pub fn heap_bytes(&self) -> usize {
        self.map.capacity() * 2 + self.pix.capacity() + self.sums.capacity() * 4
    }

    /// Signed map value at image pixel (i, j) inside the box (for tests and inspection).
    pub fn value(&self, i: i32, j: i32) -> i16 {
        self.map[((j - self.y0) * self.rw + (i - self.x0)) as usize]
    }

    /// Classifies a projected rectangle in this view (`OUT`, `GRAY`, `IN`, and in
    /// unknown-outside mode also `IN_PART`, `UNSEEN`), testing with the map or by scanning.
    #[inline]
    pub(crate) fn classify(&self, r: Rect, unknown: bool, prep: Prep) -> u8 {
        if r.i0 == Rect::BEHIND_ALL {
            return if unknown { UNSEEN } else { OUT };
        }
        if r.i0 == Rect::BEHIND_PART {
            return GRAY;
        }
        let (i0, j0, i1, j1) = (r.i0 as i32, r.j0 as i32, r.i1 as i32, r.j1 as i32);
        // Clip to the image.
        let (ci0, cj0) = (i0.max(0), j0.max(0));
        let (ci1, cj1) = (i1.min(self.width - 1), j1.min(self.height - 1));
        if ci0 > ci1 || cj0 > cj1 {
            return if unknown { UNSEEN } else { OUT };
        }
        let full = ci0 == i0 && cj0 == j0 && ci1 == i1 && cj1 == j1;
        // Clip to the silhouette's box; outside it all is background.
        let (bi0, bj0) = (ci0.max(self.x0), cj0.max(self.y0));
        let (bi1, bj1) = (ci1.min(self.x1), cj1.min(self.y1));
        let in_box = bi0 <= bi1 && bj0 <= bj1;
        let background_outside_box = !(bi0 == ci0 && bj0 == cj0 && bi1 == ci1 && bj1 == cj1);
        // A background-only result is OUT if the whole projection is seen, else the unseen
        // part keeps it undecided (default mode: outside the image is background, so OUT).
        let out = if full || !unknown { OUT } else { GRAY };
        if !in_box {
            return out;
        }
        let t = match prep {
            Prep::Sums => self.test_sums(bi0, bj0, bi1, bj1),
            Prep::Map => self.test_map(bi0, bj0, bi1, bj1),
            Prep::Pixels => self.test_scan(bi0, bj0, bi1, bj1),
        };
        match t {
            R_OUT => out,
            R_IN if !background_outside_box => {
                if full {
                    IN
                } else if unknown {
                    IN_PART
                } else {
                    GRAY
                }
            }
            _ => GRAY,
        }
    }

    /// Rectangle (image pixels, inside the box) tested by covering it with squares of the
    /// shorter side along the longer one: all inside → R_IN, all background → R_OUT.
    #[inline]
    fn test_map(&self, i0: i32, j0: i32, i1: i32, j1: i32) -> u8 {
        let (x0, y0) = (i0 - self.x0, j0 - self.y0);
        let (w, h) = (i1 - i0 + 1, j1 - j0 + 1);
        let rw = self.rw;
        let at = |x: i32, y: i32| self.map[(y * rw + x) as usize];
        let (s, len, horizontal) = if w >= h { (h, w, true) } else { (w, h, false) };
        let first = at(x0, y0);
        let want_in = if first >= s as i16 {
            true
        } else if first <= -(s as i16) {
            false
        } else {
            return R_MIXED;
        };
        let mut k = s;
        while k < len {
            // The last square is flush with the far end.
            let off = k.min(len - s);
            let m = if horizontal {
                at(x0 + off, y0)
            } else {
                at(x0, y0 + off)
            };
            let ok = if want_in {
                m >= s as i16
            } else {
                m <= -(s as i16)
            };
            if !ok {
                return R_MIXED;
            }
            k += s;
        }
        if want_in {
            R_IN
        } else {
            R_OUT
        }
    }

    /// The same test from the summed-area table: four look-ups.
    #[inline]
    fn test_sums(&self, i0: i32, j0: i32, i1: i32, j1: i32) -> u8 {
        let stride = (self.rw + 1) as usize;
        let (x0, x1) = ((i0 - self.x0) as usize, (i1 - self.x0) as usize + 1);
        let (y0, y1) = ((j0 - self.y0) as usize, (j1 - self.y0) as usize + 1);
        let s = &self.sums;
        // Wrapping: the four terms' sum is exact even where a partial difference is not.
        let count = s[y1 * stride + x1]
            .wrapping_sub(s[y0 * stride + x1])
            .wrapping_sub(s[y1 * stride + x0])
            .wrapping_add(s[y0 * stride + x0]);
        let area = ((x1 - x0) * (y1 - y0)) as u32;
        if count == 0 {
            R_OUT
        } else if count == area {
            R_IN
        } else {
            R_MIXED
        }
    }

    /// The same test by looking at every pixel (the "no maps" variants).
    #[inline]
    fn test_scan(&self, i0: i32, j0: i32, i1: i32, j1: i32) -> u8 {
        let (x0, x1) = ((i0 - self.x0) as usize, (i1 - self.x0) as usize);
        let rw = self.rw as usize;
        let (mut any_in, mut any_out) = (false, false);
        for y in (j0 - self.y0) as usize..=(j1 - self.y0) as usize {
            for &p in &self.pix[y * rw + x0..=y * rw + x1] {
                if p != 0 {
                    any_in = true;
                } else {
                    any_out = true;
                }
            }
            if any_in && any_out {
                return R_MIXED;
            }
        }
        if any_in {
            R_IN
        } else {
            R_OUT
        }
    }
}

/// Largest same-class square at each pixel of the box, bottom-right to top-left:
/// side = min(run to the right, run downwards, 1 + side at the diagonal neighbour).
/// Beyond the box is background of unbounded extent (a virtual row and column).
fn build_map(data: &[u8], w: usize, x0: usize, y0: usize, rw: usize, rh: usize, map: &mut [i16]) {
    // Previous (lower) row: classes, downward runs and square sides, with a virtual column.
    let mut prev_c = vec![0u8; rw + 1];
    let mut prev_down = vec![BIG - 1; rw + 1];
    let mut prev_mag = vec![BIG - 1; rw + 1];
    let mut cur_c = vec![0u8; rw + 1];
    let mut cur_down = vec![BIG - 1; rw + 1];
    let mut cur_mag = vec![BIG - 1; rw + 1];
    for y in (0..rh).rev() {
        let row = &data[(y0 + y) * w + x0..(y0 + y) * w + x0 + rw];
        for x in 0..rw {
            cur_c[x] = (row[x] != 0) as u8;
        }
        // Down and diagonal terms: independent per pixel (vectorisable).
        for x in 0..rw {
            let c = cur_c[x];
            let d = if c == prev_c[x] { prev_down[x] + 1 } else { 1 };
            let g = if c == prev_c[x + 1] {
                prev_mag[x + 1] + 1
            } else {
                1
            };
            let d = d.min(BIG);
            cur_down[x] = d;
            cur_mag[x] = d.min(g);
        }
        // Right runs: sequential.
        let (mut run, mut rc) = (BIG - 1, 0u8);
        for x in (0..rw).rev() {
            let c = cur_c[x];
            run = if c == rc { (run + 1).min(BIG) } else { 1 };
            rc = c;
            cur_mag[x] = cur_mag[x].min(run);
        }
        let out = &mut map[y * rw..(y + 1) * rw];
        for x in 0..rw {
            out[x] = if cur_c[x] != 0 {
                cur_mag[x]
            } else {
                -cur_mag[x]
            };
        }
        std::mem::swap(&mut prev_c, &mut cur_c);
        std::mem::swap(&mut prev_down, &mut cur_down);
        std::mem::swap(&mut prev_mag, &mut cur_mag);
    }
}

/// Summed-area table of the box, (rw + 1) × (rh + 1) with a leading zero row and column:
/// `sums[(y + 1) * stride + x + 1]` counts the silhouette pixels in box rows 0..=y, columns
/// 0..=x. Each row is a running sum (sequential, one add a pixel) added to the row above
/// (vectorised).
fn build_sums(data: &[u8], w: usize, x0: usize, y0: usize, rw: usize, rh: usize, sums: &mut [u32]) {
    let stride = rw + 1;
    sums[..stride].fill(0);
    for y in 0..rh {
        let row = &data[(y0 + y) * w + x0..(y0 + y) * w + x0 + rw];
        let (above, below) = sums.split_at_mut((y + 1) * stride);
        let above = &above[y * stride..];
        let cur = &mut below[..stride];
        cur[0] = 0;
        let mut run = 0u32;
        for x in 0..rw {
            run += (row[x] != 0) as u32;
            cur[x + 1] = run;
        }
        for x in 1..stride {
            cur[x] += above[x];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every way of testing a rectangle agrees with looking at its pixels, on random blobs
    /// with holes, rows of 1 to 37 pixels (the 8-byte row scans' remainders) and rectangles
    /// of every shape.
    #[test]
    fn sums_and_map_agree_with_scanning() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u32| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % n as u64) as i32
        };
        for case in 0..60 {
            let (w, h) = (1 + next(37) as u32, 1 + next(29) as u32);
            let mut m = Mask::new(w, h);
            for _ in 0..1 + next(5) {
                let (cx, cy, r) = (next(w), next(h), 1 + next(9));
                let hole = next(4) == 0;
                for y in 0..h as i32 {
                    for x in 0..w as i32 {
                        if (x - cx).pow(2) + (y - cy).pow(2) <= r * r {
                            m.data[(y as u32 * w + x as u32) as usize] = if hole { 0 } else { 255 };
                        }
                    }
                }
            }
            let scan = HalfMap::build(&m, Prep::Pixels);
            let map = HalfMap::build(&m, Prep::Map);
            let sums = HalfMap::build(&m, Prep::Sums);
            assert_eq!(
                (scan.x0, scan.y0, scan.x1, scan.y1),
                (sums.x0, sums.y0, sums.x1, sums.y1)
            );
            for _ in 0..200 {
                let (i0, j0) = (next(w + 6) - 3, next(h + 6) - 3);
                let (i1, j1) = (i0 + next(w + 2), j0 + next(h + 2));
                let r = Rect {
                    i0: i0 as i16,
                    j0: j0 as i16,
                    i1: i1 as i16,
                    j1: j1 as i16,
                };
                for unknown in [false, true] {
                    let want = scan.classify(r, unknown, Prep::Pixels);
                    assert_eq!(
                        map.classify(r, unknown, Prep::Map),
                        want,
                        "case {case} map {r:?}"
                    );
                    assert_eq!(
                        sums.classify(r, unknown, Prep::Sums),
                        want,
                        "case {case} sums {r:?}"
                    );
                }
            }
        }
    }
}
