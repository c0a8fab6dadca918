//! Byte-level inputs: arbitrary bytes, and a valid input with a few byte edits (flips,
//! insertions, deletions, truncation, duplicated runs). Edits are values of their own, so
//! proptest shrinks a failure to the fewest, smallest edits of the valid input.

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::{select, Index};

/// Bytes that steer parsers: separators, quotes, digits, signs, high bits, NUL.
pub const INTERESTING: &[u8] = &[
    0x00, 0xff, 0x7f, 0x80, 0xc3, b'\n', b'\r', b'\t', b' ', b'"', b'\'', b'[', b']', b'{', b'}',
    b'=', b'#', b'.', b',', b'-', b'+', b'/', b'\\', b'0', b'1', b'9', b'e', b'n', b'i',
];

#[derive(Clone, Debug)]
pub enum Edit {
    Flip {
        at: Index,
        bit: u8,
    },
    Set {
        at: Index,
        byte: u8,
    },
    Insert {
        at: Index,
        bytes: Vec<u8>,
    },
    Delete {
        at: Index,
        len: usize,
    },
    Truncate {
        at: Index,
    },
    /// A copy of `len` bytes at `at` inserted after them (repeated records, keys, chunks).
    Duplicate {
        at: Index,
        len: usize,
    },
}

fn byte() -> impl Strategy<Value = u8> {
    prop_oneof![select(INTERESTING), any::<u8>()]
}

pub fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), 0u8..8).prop_map(|(at, bit)| Edit::Flip { at, bit }),
        (any::<Index>(), byte()).prop_map(|(at, byte)| Edit::Set { at, byte }),
        (any::<Index>(), vec(byte(), 1..8)).prop_map(|(at, bytes)| Edit::Insert { at, bytes }),
        (any::<Index>(), 1usize..32).prop_map(|(at, len)| Edit::Delete { at, len }),
        any::<Index>().prop_map(|at| Edit::Truncate { at }),
        (any::<Index>(), 1usize..64).prop_map(|(at, len)| Edit::Duplicate { at, len }),
    ]
}

/// Applies one edit; positions are taken modulo the current length (insertions may also go
/// at the very end).
pub fn apply(data: &mut Vec<u8>, e: &Edit) {
    let n = data.len();
    match e {
        Edit::Insert { at, bytes } => {
            let i = at.index(n + 1);
            data.splice(i..i, bytes.iter().copied());
        }
        _ if n == 0 => {}
        Edit::Flip { at, bit } => data[at.index(n)] ^= 1 << (bit % 8),
        Edit::Set { at, byte } => data[at.index(n)] = *byte,
        Edit::Delete { at, len } => {
            let i = at.index(n);
            data.drain(i..(i + len).min(n));
        }
        Edit::Truncate { at } => data.truncate(at.index(n)),
        Edit::Duplicate { at, len } => {
            let i = at.index(n);
            let run = data[i..(i + len).min(n)].to_vec();
            let j = i + run.len();
            data.splice(j..j, run);
        }
    }
}

/// Any bytes, up to `max_len` of them.
pub fn arbitrary(max_len: usize) -> impl Strategy<Value = Vec<u8>> {
    vec(any::<u8>(), 0..=max_len)
}

/// `seed` with 1 to `max_edits` byte edits.
pub fn mutated(seed: Vec<u8>, max_edits: usize) -> impl Strategy<Value = Vec<u8>> {
    vec(edit(), 1..=max_edits.max(1)).prop_map(move |edits| {
        let mut d = seed.clone();
        for e in &edits {
            apply(&mut d, e);
        }
        d
    })
}

/// Bytes as a text parser sees a file: invalid UTF-8 replaced (`read_to_string` refuses it
/// before any parser runs, so only the text that gets through is worth fuzzing).
pub fn lossy(b: Vec<u8>) -> String {
    String::from_utf8_lossy(&b).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::test_runner::TestRunner;

    #[test]
    fn edits_stay_in_bounds_and_change_the_length_as_they_say() {
        let mut runner = TestRunner::deterministic();
        let inputs = (vec(any::<u8>(), 0..16), edit());
        runner
            .run(&inputs, |(mut d, e)| {
                let n = d.len();
                apply(&mut d, &e);
                let m = d.len();
                match e {
                    Edit::Flip { .. } | Edit::Set { .. } => prop_assert_eq!(m, n),
                    Edit::Insert { bytes, .. } => prop_assert_eq!(m, n + bytes.len()),
                    Edit::Delete { len, .. } => prop_assert!(m < n.max(1) && m + len >= n),
                    Edit::Truncate { .. } => prop_assert!(m < n.max(1)),
                    Edit::Duplicate { len, .. } => prop_assert!(m <= n + len && (n == 0 || m > n)),
                }
                Ok(())
            })
            .unwrap();
    }
}
