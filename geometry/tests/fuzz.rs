//! Fuzzing the geometry crate's readers (issue 12): the OBJ reader and the PNG mask loader,
//! given files of arbitrary bytes or mutations of files the library writes itself, and the
//! cameras built from mutated rig files. Each returns a clear error or a value that keeps its
//! promises — never a panic, a hang or a huge allocation. Seeds and case counts:
//! handclay-fuzz's docs; `scripts/fuzz.sh` runs these for long.

use handclay_config::rig::RigFile;
use handclay_fuzz::{bytes, check, toml_text};
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::mesh::QuadMesh;
use handclay_geometry::Point;
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::TestCaseError;
use std::path::PathBuf;

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 4000;

/// A file for one use's inputs (the readers under test take paths), in a folder of its own
/// (tests run in parallel threads) that goes when it does.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        // In memory where there is a tmpfs: rewriting a file thousands of times on ext4 waits
        // for the disk at every truncation (auto_da_alloc), ten times the parsing itself.
        let shm = std::path::Path::new("/dev/shm");
        let root = if shm.is_dir() {
            shm.to_path_buf()
        } else {
            std::env::temp_dir()
        };
        let dir = root.join(format!("handclay-fuzz-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir.join(name))
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = self.0.parent().map(std::fs::remove_dir_all);
    }
}

// ---- OBJ ----

/// Numbers and words that OBJ indices and coordinates trip on.
const OBJ_EXTRA: &[&str] = &[
    "0",
    "-1",
    "-9",
    "4294967296",
    "-4294967297",
    "-9223372036854775808",
    "1/2/3",
    "1//1",
    "/",
    "v",
    "f",
    "vt",
    "1e400",
    "NaN",
    "-inf",
    "f 1 2 3",
    "f 1 2 3 4 5",
    "v 1 2",
    "\u{0}",
];

fn obj_seeds() -> Vec<String> {
    let cube = QuadMesh::cube(1.0, 2).to_obj_string("a 2×2-per-face cube");
    // Relative (negative) indices, texture/normal slots and a comment after a vertex.
    let relative = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 # c\nvt 0 0\nf -4/1 -3//1 -2/1/1 -1\n";
    vec![cube, relative.to_string()]
}

/// What an accepted OBJ promises: faces index existing vertices; a mesh that validates is
/// finite, and writes back as itself (17 digits round-trip).
fn obj_ok(path: &std::path::Path, data: &[u8]) -> Result<bool, TestCaseError> {
    std::fs::write(path, data).unwrap();
    let Ok(m) = QuadMesh::read_obj(path) else {
        return Ok(false);
    };
    let n = m.positions.len();
    prop_assert!(m.faces.iter().flatten().all(|&i| (i as usize) < n));
    if m.validate().is_err() {
        return Ok(true);
    }
    prop_assert!(!m.faces.is_empty());
    prop_assert!(m.positions.iter().all(|p| p.iter().all(|c| c.is_finite())));
    let again = QuadMesh::from_obj_str(&m.to_obj_string("again")).ok();
    prop_assert_eq!(again.as_ref(), Some(&m), "does not round-trip");
    Ok(true)
}

#[test]
fn obj_arbitrary_bytes() {
    let path = Scratch::new("arbitrary.obj");
    // Mostly valid UTF-8: random bytes seldom are, and the reader refuses them before parsing.
    let inputs = prop_oneof![
        1 => bytes::arbitrary(512),
        3 => toml_text::arbitrary(512).prop_map(String::into_bytes),
    ];
    check("obj_arbitrary_bytes", CASES, inputs, |b| obj_ok(&path, &b));
}

#[test]
fn obj_soup() {
    // Random sequences of the cube's lines and tokens and of words indices trip on.
    let path = Scratch::new("soup.obj");
    let cube = obj_seeds().remove(0);
    check(
        "obj_soup",
        CASES,
        toml_text::soup(&cube, OBJ_EXTRA, 48),
        |t| obj_ok(&path, t.as_bytes()),
    );
}

#[test]
fn obj_mutated() {
    let path = Scratch::new("mutated.obj");
    let [cube, relative] = <[String; 2]>::try_from(obj_seeds()).unwrap();
    let inputs = prop_oneof![
        toml_text::mutated(&cube, OBJ_EXTRA, 4),
        toml_text::mutated(&relative, OBJ_EXTRA, 3),
        bytes::mutated(cube.clone().into_bytes(), 4).prop_map(bytes::lossy),
    ];
    check("obj_mutated", CASES, inputs, |t| {
        obj_ok(&path, t.as_bytes())
    })
    .expect_accepted("obj_mutated");
}

// ---- PNG ----

/// The CRC-32 of PNG chunks (ISO 3309), so mutated chunks still pass the decoder's check and
/// reach the code behind it.
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in parts.iter().flat_map(|p| p.iter()) {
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

const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

#[derive(Clone, Debug)]
struct Chunk {
    kind: [u8; 4],
    data: Vec<u8>,
}

/// The chunks of a PNG the library wrote (so well-formed).
fn chunks(png: &[u8]) -> Vec<Chunk> {
    let mut v = Vec::new();
    let mut i = SIGNATURE.len();
    while i + 12 <= png.len() {
        let n = u32::from_be_bytes(png[i..i + 4].try_into().unwrap()) as usize;
        let kind = png[i + 4..i + 8].try_into().unwrap();
        v.push(Chunk {
            kind,
            data: png[i + 8..i + 8 + n].to_vec(),
        });
        i += 12 + n;
    }
    v
}

fn assemble(chunks: &[Chunk]) -> Vec<u8> {
    let mut b = SIGNATURE.to_vec();
    for c in chunks {
        b.extend_from_slice(&(c.data.len() as u32).to_be_bytes());
        b.extend_from_slice(&c.kind);
        b.extend_from_slice(&c.data);
        b.extend_from_slice(&crc32(&[&c.kind, &c.data]).to_be_bytes());
    }
    b
}

/// PNGs of every colour type and several depths, small, as the png crate writes them.
fn png_seeds() -> Vec<Vec<u8>> {
    let path = Scratch::new("seed.png");
    let mut mask = Mask::new(7, 5);
    for i in [3, 4, 10, 11, 17, 18, 30] {
        mask.data[i] = 255;
    }
    let mut out = Vec::new();
    mask.write_png(&path).unwrap();
    out.push(std::fs::read(&path).unwrap());
    Rgb::from_mask(&mask, [250, 240, 10], [5, 6, 7])
        .write_png(&path)
        .unwrap();
    out.push(std::fs::read(&path).unwrap());
    use png::{BitDepth, ColorType};
    for (color, depth, samples) in [
        (ColorType::Grayscale, BitDepth::One, 1),
        (ColorType::Grayscale, BitDepth::Sixteen, 1),
        (ColorType::GrayscaleAlpha, BitDepth::Eight, 2),
        (ColorType::Rgba, BitDepth::Sixteen, 4),
        (ColorType::Indexed, BitDepth::Four, 1),
    ] {
        let (w, h) = (9u32, 4u32);
        let bits = depth as usize * samples;
        let row = (w as usize * bits).div_ceil(8);
        let data: Vec<u8> = (0..row * h as usize).map(|i| (i * 37) as u8).collect();
        let mut b = Vec::new();
        let mut enc = png::Encoder::new(&mut b, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        if color == ColorType::Indexed {
            enc.set_palette((0..48).map(|i| (i * 5) as u8).collect::<Vec<u8>>());
            enc.set_trns(vec![0u8, 128, 255]);
        }
        enc.write_header().unwrap().write_image_data(&data).unwrap();
        out.push(b);
    }
    out
}

#[derive(Clone, Debug)]
enum PngEdit {
    /// A byte edit inside one chunk's data, its CRC made right again.
    InChunk(Index, bytes::Edit),
    /// A header field set: width, height, bit depth, colour type, compression, filter,
    /// interlace.
    Header(usize, u32),
    DuplicateChunk(Index),
    DeleteChunk(Index),
    SwapChunks(Index, Index),
    /// A chunk of another type, or a new one (an unknown critical chunk, a second IHDR).
    Retype(Index, [u8; 4]),
}

const DIMENSIONS: &[u32] = &[
    0,
    1,
    2,
    7,
    8,
    9,
    255,
    256,
    8192,
    8193,
    65535,
    65536,
    1 << 20,
    0x7fff_ffff,
    0x8000_0000,
    u32::MAX,
];

fn png_edit() -> impl Strategy<Value = PngEdit> {
    let field = prop_oneof![
        (0usize..2, select(DIMENSIONS)),
        (2usize..3, select(vec![0u32, 1, 2, 3, 4, 8, 16, 32])),
        (3usize..4, select(vec![0u32, 1, 2, 3, 4, 5, 6, 7, 255])),
        (4usize..7, select(vec![0u32, 1, 2, 255])),
    ];
    prop_oneof![
        4 => (any::<Index>(), bytes::edit()).prop_map(|(c, e)| PngEdit::InChunk(c, e)),
        3 => field.prop_map(|(f, v)| PngEdit::Header(f, v)),
        1 => any::<Index>().prop_map(PngEdit::DuplicateChunk),
        1 => any::<Index>().prop_map(PngEdit::DeleteChunk),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| PngEdit::SwapChunks(a, b)),
        1 => (any::<Index>(), select(vec![*b"IHDR", *b"PLTE", *b"IDAT", *b"IEND", *b"tRNS", *b"acTL", *b"fcTL", *b"ZZZZ", *b"zzzz"]))
            .prop_map(|(c, k)| PngEdit::Retype(c, k)),
    ]
}

fn apply_png(chunks: &mut Vec<Chunk>, e: &PngEdit) {
    if chunks.is_empty() {
        return;
    }
    let n = chunks.len();
    match e {
        PngEdit::InChunk(c, b) => bytes::apply(&mut chunks[c.index(n)].data, b),
        PngEdit::Header(field, v) => {
            if let Some(h) = chunks
                .iter_mut()
                .find(|c| &c.kind == b"IHDR" && c.data.len() == 13)
            {
                match field {
                    0 | 1 => h.data[field * 4..field * 4 + 4].copy_from_slice(&v.to_be_bytes()),
                    f => h.data[6 + f] = *v as u8,
                }
            }
        }
        PngEdit::DuplicateChunk(c) => {
            let i = c.index(n);
            chunks.insert(i, chunks[i].clone());
        }
        PngEdit::DeleteChunk(c) => {
            chunks.remove(c.index(n));
        }
        PngEdit::SwapChunks(a, b) => chunks.swap(a.index(n), b.index(n)),
        PngEdit::Retype(c, k) => chunks[c.index(n)].kind = *k,
    }
}

fn png_mutated() -> impl Strategy<Value = Vec<u8>> {
    let seeds = png_seeds();
    let structured = (select(seeds.clone()), vec(png_edit(), 1..=3)).prop_map(|(png, edits)| {
        let mut c = chunks(&png);
        for e in &edits {
            apply_png(&mut c, e);
        }
        assemble(&c)
    });
    // Plain byte edits too: they test the CRC and signature checks themselves.
    let raw = (select(seeds), vec(bytes::edit(), 1..=3)).prop_map(|(mut png, edits)| {
        for e in &edits {
            bytes::apply(&mut png, e);
        }
        png
    });
    prop_oneof![4 => structured, 1 => raw]
}

/// What an accepted mask promises: a non-empty image of 0/255 pixels, one byte each.
fn png_ok(path: &std::path::Path, data: &[u8]) -> Result<bool, TestCaseError> {
    std::fs::write(path, data).unwrap();
    let Ok(m) = Mask::read_png(path) else {
        return Ok(false);
    };
    prop_assert!(m.width > 0 && m.height > 0);
    prop_assert_eq!(m.data.len() as u64, m.width as u64 * m.height as u64);
    prop_assert!(m.data.iter().all(|&v| v == 0 || v == 255));
    Ok(true)
}

#[test]
fn png_arbitrary_bytes() {
    let path = Scratch::new("arbitrary.png");
    // The signature first, or nothing gets past the first eight bytes.
    let inputs = prop_oneof![
        bytes::arbitrary(256),
        bytes::arbitrary(256).prop_map(|b| [SIGNATURE, &b].concat()),
    ];
    check("png_arbitrary_bytes", CASES, inputs, |b| png_ok(&path, &b));
}

#[test]
fn png_mutated_chunks() {
    let path = Scratch::new("mutated.png");
    check("png_mutated_chunks", CASES, png_mutated(), |b| {
        png_ok(&path, &b)
    })
    .expect_accepted("png_mutated_chunks");
}

#[test]
fn png_seeds_are_read_as_written() {
    // The mutators start from valid files: the first two are the library's own masks.
    let path = Scratch::new("seeds.png");
    for (i, png) in png_seeds().iter().enumerate() {
        std::fs::write(&path, png).unwrap();
        let m = Mask::read_png(&path).unwrap_or_else(|e| panic!("seed {i}: {e}"));
        assert_eq!((m.width, m.height), if i < 2 { (7, 5) } else { (9, 4) });
    }
}

// ---- cameras from rig files ----

const RIG: &str = include_str!("../../config/rigs/thesis4.toml");

/// A rig file the parser accepts gives cameras that project without panicking, and a camera
/// that is built has a finite matrix (an infinite one projects every point to NaN).
fn cameras_ok(text: &str) -> Result<bool, TestCaseError> {
    let Ok(rig) = RigFile::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    let Ok(cams) = rig_cameras(&rig) else {
        return Ok(false);
    };
    for c in &cams {
        prop_assert!(
            c.p.iter().all(|v| v.is_finite()),
            "camera '{}': P = {}",
            c.name,
            c.p
        );
        let _ = c.project(&Point::new(1.0, 2.0, 3.0));
        let _ = c.centre();
    }
    Ok(true)
}

#[test]
fn cameras_from_mutated_rigs() {
    check(
        "cameras_from_mutated_rigs",
        CASES,
        toml_text::mutated(RIG, &[], 3),
        |t| cameras_ok(&t),
    )
    .expect_accepted("cameras_from_mutated_rigs");
}

// ---- what fuzzing found, kept as plain tests ----

#[test]
fn a_palette_of_the_wrong_length_is_an_error() {
    // png_mutated_chunks' minimal input: the indexed seed with four bytes inserted into its
    // PLTE (52 bytes, not a multiple of 3); png 0.17 panicked expanding it.
    const FOUND: &[u8] = &[
        137, 80, 78, 71, 13, 10, 26, 10, 0, 0, 0, 13, 73, 72, 68, 82, 0, 0, 0, 9, 0, 0, 0, 4, 4, 3,
        0, 0, 0, 174, 33, 8, 253, 0, 0, 0, 52, 80, 76, 84, 69, 0, 0, 0, 0, 0, 5, 10, 15, 20, 25,
        30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80, 85, 90, 95, 100, 105, 110, 115, 120, 125, 130,
        135, 140, 145, 150, 155, 160, 165, 170, 175, 180, 185, 190, 195, 200, 205, 210, 215, 220,
        225, 230, 235, 176, 76, 253, 213, 0, 0, 0, 3, 116, 82, 78, 83, 0, 128, 255, 236, 247, 179,
        24, 0, 0, 0, 35, 73, 68, 65, 84, 120, 1, 1, 24, 0, 231, 255, 0, 0, 37, 74, 111, 148, 0,
        185, 222, 3, 40, 77, 0, 114, 151, 188, 225, 6, 0, 43, 80, 117, 154, 191, 91, 114, 8, 119,
        185, 0, 2, 123, 0, 0, 0, 0, 73, 69, 78, 68, 174, 66, 96, 130,
    ];
    let path = Scratch::new("palette.png");
    std::fs::write(&path, FOUND).unwrap();
    let e = Mask::read_png(&path).unwrap_err().to_string();
    assert!(e.contains("palette"), "{e}");
    // Over 256 entries: the same panic one entry later.
    let indexed = png_seeds().pop().unwrap();
    let mut c = chunks(&indexed);
    let plte = c.iter_mut().find(|c| &c.kind == b"PLTE").unwrap();
    plte.data = vec![7; 3 * 257];
    std::fs::write(&path, assemble(&c)).unwrap();
    let e = Mask::read_png(&path).unwrap_err().to_string();
    assert!(e.contains("palette"), "{e}");
}
