//! Fuzzing the octree reader (issue 12): `Octree::from_bytes` given arbitrary bytes, or octrees
//! the carver wrote with their header fields and leaf records edited, returns a clear error or
//! an octree inside the documented layout's bounds that writes back byte for byte — never a
//! panic or a huge allocation (the leaf count is read before the leaves). Seeds and case
//! counts: handclay-fuzz's docs; `scripts/fuzz.sh` runs these for long.

use handclay_carve::{CarveConfig, Carver, Leaf, Octree, MAX_LEVEL, OCTREE_MAGIC};
use handclay_config::rig::RigFile;
use handclay_fuzz::{bytes, check};
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::image::Mask;
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::TestCaseError;

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 20000;

/// A carved blob (a box seen by the thesis rig, level 4) and a one-leaf tree, as written.
fn seeds() -> Vec<Vec<u8>> {
    let rig = RigFile::parse(handclay_config::embedded::RIG_THESIS4, "thesis4").unwrap();
    let cams = rig_cameras(&rig).unwrap();
    let masks: Vec<Mask> = cams
        .iter()
        .map(|c| {
            let mut m = Mask::new(c.width, c.height);
            for y in c.height / 3..c.height / 2 {
                for x in c.width / 3..c.width / 2 {
                    m.data[(y * c.width + x) as usize] = 255;
                }
            }
            m
        })
        .collect();
    let cfg = CarveConfig {
        level: 4,
        ..CarveConfig::default()
    };
    let carved = Carver::new(&cams, cfg).unwrap().carve(&masks).unwrap();
    assert!(carved.leaves.len() > 4, "the seed octree has leaves");
    let one = Octree {
        origin: [-1.0, 2.0, -0.0],
        side: 8.0,
        level: 0,
        unknown_outside: true,
        leaves: vec![Leaf {
            x: 0,
            y: 0,
            z: 0,
            level: 0,
            color: 2,
        }],
    };
    vec![carved.to_bytes(), one.to_bytes()]
}

#[derive(Clone, Debug)]
enum Edit {
    /// Header bytes at `offset` set to `value`'s `len` low bytes, little-endian.
    Header {
        offset: usize,
        len: usize,
        value: u64,
    },
    /// One field of one leaf record: x, y, z (u16), level, color (u8).
    Leaf {
        which: Index,
        field: usize,
        value: u16,
    },
    /// Leaf records appended or dropped with the count kept right, or the count alone changed.
    Resize {
        delta: i64,
        fix_count: bool,
    },
    Bytes(bytes::Edit),
}

const F64S: &[f64] = &[
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -0.0,
    0.0,
    -1.0,
    1e-300,
    5e-324,
    1e308,
    f64::MAX,
    -512.0,
];

fn edit() -> impl Strategy<Value = Edit> {
    let u32s = prop_oneof![0u64..16, select(vec![255u64, 256, 0xffff, u32::MAX as u64])];
    let counts = prop_oneof![
        0u64..4,
        select(vec![
            u64::MAX,
            u64::MAX / 8,
            1 << 61,
            1 << 32,
            i64::MAX as u64
        ])
    ];
    let field = prop_oneof![
        u32s.clone().prop_map(|v| (8usize, 4usize, v)),
        u32s.prop_map(|v| (12, 4, v)),
        (select(vec![16usize, 24, 32, 40]), select(F64S)).prop_map(|(o, f)| (o, 8, f.to_bits())),
        counts.prop_map(|v| (48, 8, v)),
    ];
    let leaf_value = prop_oneof![
        0u16..20,
        select(vec![255u16, 256, 1023, 1024, 0x7fff, u16::MAX])
    ];
    prop_oneof![
        3 => field.prop_map(|(offset, len, value)| Edit::Header { offset, len, value }),
        3 => (any::<Index>(), 0usize..5, leaf_value)
            .prop_map(|(which, field, value)| Edit::Leaf { which, field, value }),
        1 => (-3i64..4, any::<bool>()).prop_map(|(delta, fix_count)| Edit::Resize { delta, fix_count }),
        2 => bytes::edit().prop_map(Edit::Bytes),
    ]
}

fn apply(b: &mut Vec<u8>, e: &Edit) {
    let leaves = b.len().saturating_sub(56) / 8;
    match *e {
        Edit::Header { offset, len, value } if b.len() >= offset + len => {
            b[offset..offset + len].copy_from_slice(&value.to_le_bytes()[..len]);
        }
        Edit::Header { .. } => {}
        Edit::Leaf {
            ref which,
            field,
            value,
        } if leaves > 0 => {
            let at = 56 + 8 * which.index(leaves);
            match field {
                0..=2 => {
                    b[at + 2 * field..at + 2 * field + 2].copy_from_slice(&value.to_le_bytes())
                }
                f => b[at + 3 + f] = value as u8,
            }
        }
        Edit::Leaf { .. } => {}
        Edit::Resize { delta, fix_count } => {
            let n = (leaves as i64 + delta).max(0) as usize;
            if delta > 0 && leaves > 0 {
                // Repeat the last record (a duplicate leaf, still in range).
                let last = b[b.len() - 8..].to_vec();
                for _ in 0..delta {
                    b.extend_from_slice(&last);
                }
            } else {
                b.truncate(56 + 8 * n);
            }
            if fix_count && b.len() >= 56 {
                let n = (b.len() as u64 - 56) / 8;
                b[48..56].copy_from_slice(&n.to_le_bytes());
            }
        }
        Edit::Bytes(ref x) => bytes::apply(b, x),
    }
}

fn mutated() -> impl Strategy<Value = Vec<u8>> {
    (select(seeds()), vec(edit(), 1..=3)).prop_map(|(mut b, edits)| {
        for e in &edits {
            apply(&mut b, e);
        }
        b
    })
}

/// What an accepted octree promises: the layout's bounds, finite geometry, and the same bytes
/// when written again (flags other than bit 0 aside, which the reader drops).
fn octree_ok(b: &[u8]) -> Result<bool, TestCaseError> {
    let Ok(o) = Octree::from_bytes(b) else {
        return Ok(false);
    };
    prop_assert!(o.level <= MAX_LEVEL);
    prop_assert!(
        o.origin.iter().all(|v| v.is_finite()),
        "origin {:?}",
        o.origin
    );
    prop_assert!(o.side.is_finite() && o.side > 0.0, "side {}", o.side);
    prop_assert_eq!(o.leaves.len() as u64, (b.len() as u64 - 56) / 8);
    for l in &o.leaves {
        let lim = 1u32 << l.level;
        prop_assert!(l.level <= o.level && (1..=2).contains(&l.color), "{l:?}");
        prop_assert!(
            (l.x as u32) < lim && (l.y as u32) < lim && (l.z as u32) < lim,
            "{l:?}"
        );
    }
    prop_assert!(o.cell() > 0.0);
    let mut again = o.to_bytes();
    again[12..16].copy_from_slice(&b[12..16]);
    prop_assert!(again == b, "does not write back as read");
    Ok(true)
}

#[test]
fn octree_arbitrary_bytes() {
    // Also with the magic and a plausible header first, or nothing passes the first check.
    let header = (0u32..12, any::<u32>(), any::<[f64; 4]>(), 0u64..40);
    let inputs = prop_oneof![
        bytes::arbitrary(256),
        (header, bytes::arbitrary(320)).prop_map(|((level, flags, f, n), rest)| {
            let mut b = OCTREE_MAGIC.to_vec();
            b.extend_from_slice(&level.to_le_bytes());
            b.extend_from_slice(&flags.to_le_bytes());
            for v in f {
                b.extend_from_slice(&v.to_le_bytes());
            }
            b.extend_from_slice(&n.to_le_bytes());
            b.extend_from_slice(&rest[..rest.len().min(8 * n as usize)]);
            b
        }),
    ];
    check("octree_arbitrary_bytes", CASES, inputs, |b| octree_ok(&b));
}

#[test]
fn octree_mutated() {
    check("octree_mutated", CASES, mutated(), |b| octree_ok(&b)).expect_accepted("octree_mutated");
}
