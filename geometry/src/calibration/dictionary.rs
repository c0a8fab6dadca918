//! handclay's marker dictionary: 31 codes of 4×4 bits (bit `r·4 + c` is the cell in row r from
//! the top and column c from the left; 1 = white), chosen so that any two codes, in any of their
//! four rotations, and any code against its own rotations, differ in at least [`MIN_DISTANCE`]
//! bits. Reading with up to [`MAX_CORRECTION`] wrong bits therefore never yields a wrong id
//! (2·1 < 5), and a marker's rotation is never ambiguous.
//!
//! The codes are generated, not listed: candidates in a fixed pseudo-random order (k·0x9E37 +
//! 0x1234 mod 2¹⁶ visits every 16-bit word once), keeping those with 5..=11 white bits (no
//! near-uniform squares, which backdrops and shadows are full of) that are far enough from all
//! kept so far. A test pins the first codes, so ids never change silently.

use std::sync::OnceLock;

/// Number of ids; config's `target::DICTIONARY_SIZE` repeats it (checked by a test).
pub const SIZE: usize = 31;
/// Smallest Hamming distance between codes over all rotations.
pub const MIN_DISTANCE: u32 = 5;
/// Bit errors accepted when reading a marker.
pub const MAX_CORRECTION: u32 = 1;

/// The code turned a quarter turn clockwise (as the marker would appear turned so).
pub fn rotate(code: u16) -> u16 {
    let mut out = 0u16;
    for r in 0..4 {
        for c in 0..4 {
            // new[r][c] = old[3 − c][r]
            let bit = (code >> ((3 - c) * 4 + r)) & 1;
            out |= bit << (r * 4 + c);
        }
    }
    out
}

fn generate() -> Vec<u16> {
    let mut codes: Vec<u16> = Vec::with_capacity(SIZE);
    for k in 0..=u16::MAX {
        let x = k.wrapping_mul(0x9E37).wrapping_add(0x1234);
        if !(5..=11).contains(&x.count_ones()) {
            continue;
        }
        let r1 = rotate(x);
        let (r2, r3) = (rotate(r1), rotate(rotate(r1)));
        if [r1, r2, r3]
            .iter()
            .any(|r| (r ^ x).count_ones() < MIN_DISTANCE)
        {
            continue;
        }
        let far = codes.iter().all(|&c| {
            let mut t = c;
            (0..4).all(|_| {
                let ok = (t ^ x).count_ones() >= MIN_DISTANCE;
                t = rotate(t);
                ok
            })
        });
        if far {
            codes.push(x);
            if codes.len() == SIZE {
                break;
            }
        }
    }
    codes
}

/// The codes by id.
pub fn codes() -> &'static [u16] {
    static CODES: OnceLock<Vec<u16>> = OnceLock::new();
    CODES.get_or_init(generate)
}

/// The id and rotation of a code read from an image: `bits` turned `rotation` quarter turns
/// clockwise equals the dictionary's code (within [`MAX_CORRECTION`] bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    pub id: u32,
    pub rotation: u8,
    pub errors: u32,
}

/// Looks a read code up: the best id over the four rotations, if close enough.
pub fn lookup(bits: u16) -> Option<Match> {
    let mut best: Option<Match> = None;
    let mut t = bits;
    for rotation in 0..4u8 {
        for (id, &c) in codes().iter().enumerate() {
            let errors = (c ^ t).count_ones();
            if errors <= MAX_CORRECTION && best.is_none_or(|b| errors < b.errors) {
                best = Some(Match {
                    id: id as u32,
                    rotation,
                    errors,
                });
            }
        }
        t = rotate(t);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dictionary_is_full_far_apart_and_stable() {
        let c = codes();
        assert_eq!(c.len(), SIZE);
        assert_eq!(SIZE as u32, handclay_config::target::DICTIONARY_SIZE);
        // Pinned: changing the generator would silently renumber every printed target.
        assert_eq!(&c[..4], &[0x1234, 0xb06b, 0x4ea2, 0x65b5]);
        let mut min = u32::MAX;
        for (i, &a) in c.iter().enumerate() {
            let mut t = a;
            for r in 0..4 {
                for (j, &b) in c.iter().enumerate() {
                    if i != j || r != 0 {
                        min = min.min((t ^ b).count_ones());
                    }
                }
                t = rotate(t);
            }
        }
        assert!(min >= MIN_DISTANCE, "{min}");
    }

    #[test]
    fn every_rotation_and_one_flipped_bit_reads_back() {
        for (id, &c) in codes().iter().enumerate() {
            let mut seen = c;
            for turned in 0..4u8 {
                for flip in 0..17 {
                    let bits = if flip == 16 { seen } else { seen ^ (1 << flip) };
                    let m = lookup(bits).expect("reads");
                    assert_eq!(m.id as usize, id);
                    // `seen` is the code turned `turned` times; turning back completes 4.
                    assert_eq!((m.rotation + turned) % 4, 0);
                }
                seen = rotate(seen);
            }
            assert_eq!(rotate(rotate(rotate(rotate(c)))), c);
        }
        assert_eq!(lookup(0), None);
        assert_eq!(lookup(0xffff), None);
    }
}
