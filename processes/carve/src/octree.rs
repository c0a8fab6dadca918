//! The carved octree as a flat list of leaf records, and its byte layout.
//!
//! Byte layout (all little-endian), as written by `handclay carve --out`:
//! ```text
//! offset size  field
//!  0      8    magic  b"HCOCTRE1"
//!  8      4    u32    level L (finest level; root = 0)
//! 12      4    u32    flags: bit 0 = unknown-outside mode
//! 16     24    f64×3  origin: minimum corner of the root cube (mm, world frame)
//! 40      8    f64    side of the root cube (mm)
//! 48      8    u64    n, number of leaves
//! 56    8·n    leaves: u16 x, u16 y, u16 z, u8 level, u8 color
//! ```
//! A leaf at level l with integer coordinates (x, y, z) covers
//! origin + [x, x+1) × [y, y+1) × [z, z+1) · side / 2^l. Color 2 = BLACK (inside in every view),
//! 1 = GRAY (undecided at the final level, so l = L). WHITE space has no leaves. Leaves are in
//! depth-first order, children ordered dx + 2·dy + 4·dz.

use crate::CarveError;

pub const OCTREE_MAGIC: &[u8; 8] = b"HCOCTRE1";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Color {
    White = 0,
    Gray = 1,
    Black = 2,
}

/// One leaf: 8 bytes, no padding, pointer-free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(C)]
pub struct Leaf {
    pub x: u16,
    pub y: u16,
    pub z: u16,
    pub level: u8,
    /// [`Color`] as u8: 2 BLACK, 1 GRAY.
    pub color: u8,
}

impl Leaf {
    pub fn is_black(&self) -> bool {
        self.color == Color::Black as u8
    }
}

/// The carved octree.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Octree {
    /// Minimum corner of the root cube (mm).
    pub origin: [f64; 3],
    /// Side of the root cube (mm).
    pub side: f64,
    /// Finest level.
    pub level: u8,
    pub unknown_outside: bool,
    pub leaves: Vec<Leaf>,
}

impl Octree {
    /// Side of a finest cell (mm).
    pub fn cell(&self) -> f64 {
        self.side / (1u64 << self.level) as f64
    }

    pub fn black_leaves(&self) -> usize {
        self.leaves.iter().filter(|l| l.is_black()).count()
    }

    pub fn gray_leaves(&self) -> usize {
        self.leaves.len() - self.black_leaves()
    }

    /// Volume (mm³) of the inner (BLACK) and outer (BLACK + GRAY) model.
    pub fn volumes(&self) -> (f64, f64) {
        let (mut inner, mut outer) = (0.0, 0.0);
        for l in &self.leaves {
            let s = self.side / (1u64 << l.level) as f64;
            let v = s * s * s;
            outer += v;
            if l.is_black() {
                inner += v;
            }
        }
        (inner, outer)
    }

    /// The part on the near side of a plane (`normal · (p − point) ≤ 0`): leaves wholly beyond
    /// go, leaves across it are split down to the finest level, where a cell with any part on
    /// the near side stays, GRAY (the model ends there: undecided). Depth-first order is kept.
    pub fn clipped(&self, point: [f64; 3], normal: [f64; 3]) -> Octree {
        let mut out = Octree {
            leaves: Vec::with_capacity(self.leaves.len()),
            ..self.clone_empty()
        };
        for l in &self.leaves {
            self.clip_leaf(*l, &point, &normal, &mut out.leaves);
        }
        out
    }

    /// The same cube and level, no leaves.
    pub fn clone_empty(&self) -> Octree {
        Octree {
            origin: self.origin,
            side: self.side,
            level: self.level,
            unknown_outside: self.unknown_outside,
            leaves: Vec::new(),
        }
    }

    /// [`Octree::clipped`] of one leaf, into `out`.
    pub(crate) fn clip_leaf(&self, l: Leaf, point: &[f64; 3], n: &[f64; 3], out: &mut Vec<Leaf>) {
        let side = self.side / (1u64 << l.level) as f64;
        let xyz = [l.x, l.y, l.z];
        // The corners' distances are linear in the corner: their extremes take each axis's
        // negative or positive part of the normal.
        let (mut lo, mut hi) = (0.0, 0.0);
        for k in 0..3 {
            let d = self.origin[k] + xyz[k] as f64 * side - point[k];
            lo += n[k] * d + (n[k] * side).min(0.0);
            hi += n[k] * d + (n[k] * side).max(0.0);
        }
        if hi <= 0.0 {
            out.push(l);
        } else if lo < 0.0 {
            if l.level >= self.level {
                out.push(Leaf {
                    color: Color::Gray as u8,
                    ..l
                });
                return;
            }
            for k in 0..8u16 {
                let child = Leaf {
                    x: 2 * l.x + (k & 1),
                    y: 2 * l.y + ((k >> 1) & 1),
                    z: 2 * l.z + ((k >> 2) & 1),
                    level: l.level + 1,
                    color: l.color,
                };
                self.clip_leaf(child, point, n, out);
            }
        }
    }

    /// The layout documented in the module comment.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(56 + 8 * self.leaves.len());
        b.extend_from_slice(OCTREE_MAGIC);
        b.extend_from_slice(&(self.level as u32).to_le_bytes());
        b.extend_from_slice(&(self.unknown_outside as u32).to_le_bytes());
        for o in self.origin {
            b.extend_from_slice(&o.to_le_bytes());
        }
        b.extend_from_slice(&self.side.to_le_bytes());
        b.extend_from_slice(&(self.leaves.len() as u64).to_le_bytes());
        for l in &self.leaves {
            b.extend_from_slice(&l.x.to_le_bytes());
            b.extend_from_slice(&l.y.to_le_bytes());
            b.extend_from_slice(&l.z.to_le_bytes());
            b.push(l.level);
            b.push(l.color);
        }
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Octree, CarveError> {
        let bad = |m: &str| CarveError::Format(m.to_string());
        if b.len() < 56 || &b[0..8] != OCTREE_MAGIC {
            return Err(bad("not a handclay octree (magic HCOCTRE1)"));
        }
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let level = u32_at(8);
        if level > crate::MAX_LEVEL as u32 {
            return Err(bad("level out of range"));
        }
        let flags = u32_at(12);
        let origin = [f64_at(16), f64_at(24), f64_at(32)];
        let side = f64_at(40);
        // Cells are origin + coordinates × side / 2^l: a NaN, infinite or non-positive side or
        // origin gives no cube at all, a subnormal side cells of size 0 (found by fuzzing: they
        // were read as given).
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(bad("origin is not finite"));
        }
        if !(side.is_normal() && side > 0.0) {
            return Err(bad("side of the root cube is not a positive number (mm)"));
        }
        let n = u64::from_le_bytes(b[48..56].try_into().unwrap());
        if (b.len() as u64 - 56) / 8 != n || !(b.len() - 56).is_multiple_of(8) {
            return Err(bad("length does not match the leaf count"));
        }
        let mut leaves = Vec::with_capacity(n as usize);
        for c in b[56..].chunks_exact(8) {
            let l = Leaf {
                x: u16::from_le_bytes([c[0], c[1]]),
                y: u16::from_le_bytes([c[2], c[3]]),
                z: u16::from_le_bytes([c[4], c[5]]),
                level: c[6],
                color: c[7],
            };
            let lim = 1u32 << l.level.min(16);
            if l.level as u32 > level
                || !(1..=2).contains(&l.color)
                || l.x as u32 >= lim
                || l.y as u32 >= lim
                || l.z as u32 >= lim
            {
                return Err(bad("leaf out of range"));
            }
            leaves.push(l);
        }
        Ok(Octree {
            origin,
            side,
            level: level as u8,
            unknown_outside: flags & 1 != 0,
            leaves,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(origin: [f64; 3], side: f64) -> Vec<u8> {
        let o = Octree {
            origin,
            side,
            ..Octree::default()
        };
        o.to_bytes()
    }

    #[test]
    fn a_clipped_cube_keeps_its_near_side() {
        // One inner leaf for the whole 16 mm cube, finest cells 1 mm.
        let cube = Octree {
            origin: [0.0; 3],
            side: 16.0,
            level: 4,
            unknown_outside: false,
            leaves: vec![Leaf {
                color: Color::Black as u8,
                ..Leaf::default()
            }],
        };
        // On cells' faces: exactly the lower half, all inner.
        let half = cube.clipped([0.0, 0.0, 8.0], [0.0, 0.0, 1.0]);
        assert_eq!(half.volumes(), (2048.0, 2048.0));
        // Across cells: the finest layer it crosses stays, undecided (GRAY); leaves keep
        // depth-first order.
        let c = cube.clipped([0.0, 0.0, 8.5], [0.0, 0.0, 1.0]);
        assert_eq!(c.volumes(), (2048.0, 2304.0));
        assert_eq!(c.gray_leaves(), 256);
        let key = |l: &Leaf| {
            let s = 1u32 << (4 - l.level);
            let (x, y, z) = (l.x as u32 * s, l.y as u32 * s, l.z as u32 * s);
            (0..4).rev().fold(0u32, |k, b| {
                k << 3 | ((x >> b) & 1) | ((y >> b) & 1) << 1 | ((z >> b) & 1) << 2
            })
        };
        assert!(c.leaves.windows(2).all(|w| key(&w[0]) < key(&w[1])));
        // Beyond everything, and before it.
        assert!(cube.clipped([0.0; 3], [0.0, 0.0, 1.0]).leaves.is_empty());
        assert_eq!(cube.clipped([0.0, 0.0, 20.0], [0.0, 0.0, 1.0]), cube);
    }

    #[test]
    fn the_root_cube_must_be_a_cube() {
        // Found by fuzzing: a 56-byte header with side 0 (and origin [0, 0, -0]) was accepted.
        let found = header([0.0, 0.0, -0.0], 0.0);
        let e = Octree::from_bytes(&found).unwrap_err().to_string();
        assert!(e.contains("side"), "{e}");
        for side in [f64::NAN, f64::INFINITY, -1.0, 5e-324] {
            assert!(
                Octree::from_bytes(&header([0.0; 3], side)).is_err(),
                "{side}"
            );
        }
        let e = Octree::from_bytes(&header([f64::NAN, -256.0, -256.0], 512.0)).unwrap_err();
        assert!(e.to_string().contains("origin"), "{e}");
        let ok = header([-256.0; 3], 512.0);
        assert_eq!(Octree::from_bytes(&ok).unwrap().to_bytes(), ok);
    }
}
