//! TOML-aware inputs, from a valid file: its values replaced by extreme numbers (huge, −0,
//! NaN, ±inf, negative, out-of-range integers) or values of another type, keys renamed
//! (duplicates, typos), lines and tables duplicated, deleted or moved, plus raw byte edits;
//! and "soup": random sequences of the file's own lines, tokens and TOML punctuation, which
//! reach deeper than random characters do.
//!
//! The scanner is deliberately loose: it only has to find spans worth editing, and whatever
//! it gets wrong becomes one more odd input for the parser under test.

use crate::bytes;
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::{select, Index};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A bare or quoted key before `=` (also inside inline tables).
    Key,
    /// A number, string, boolean, date or bare word in value position.
    Value,
    /// A whole `[table]` or `[[array.of.tables]]` header.
    Header,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Token {
    pub start: usize,
    pub end: usize,
    pub kind: Kind,
}

fn bare(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'+' | b'.' | b':')
}

/// End of the string literal starting at `i` (quote included), or the end of the text.
fn string_end(b: &[u8], i: usize) -> usize {
    let q = b[i];
    let triple = b.len() >= i + 3 && b[i + 1] == q && b[i + 2] == q;
    let mut j = if triple { i + 3 } else { i + 1 };
    while j < b.len() {
        if q == b'"' && b[j] == b'\\' {
            j += 2;
            continue;
        }
        if triple {
            if b[j] == q && b.len() >= j + 3 && b[j + 1] == q && b[j + 2] == q {
                return j + 3;
            }
        } else if b[j] == q || b[j] == b'\n' {
            return j + 1;
        }
        j += 1;
    }
    b.len()
}

/// Keys, values and headers of `text`, in order.
pub fn scan(text: &str) -> Vec<Token> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut depth, mut line_start) = (0usize, 0i32, true);
    while i < b.len() {
        let c = b[i];
        match c {
            b'\n' => {
                line_start = true;
                i += 1;
                continue;
            }
            b' ' | b'\t' | b'\r' => {
                i += 1;
                continue;
            }
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'[' if line_start && depth <= 0 => {
                let mut j = i;
                while j < b.len() && b[j] != b'\n' && b[j] != b'#' {
                    j += 1;
                }
                let end = text[i..j].rfind(']').map_or(j, |k| i + k + 1);
                out.push(Token {
                    start: i,
                    end,
                    kind: Kind::Header,
                });
                depth = 0;
                i = end;
                line_start = false;
                continue;
            }
            b'[' | b'{' => depth += 1,
            b']' | b'}' => depth -= 1,
            _ => {}
        }
        line_start = false;
        let end = if c == b'"' || c == b'\'' {
            string_end(b, i)
        } else if bare(c) {
            let mut j = i;
            while j < b.len() && bare(b[j]) {
                j += 1;
            }
            j
        } else {
            i += 1;
            continue;
        };
        let mut k = end;
        while k < b.len() && (b[k] == b' ' || b[k] == b'\t') {
            k += 1;
        }
        let kind = if k < b.len() && b[k] == b'=' {
            Kind::Key
        } else {
            Kind::Value
        };
        out.push(Token {
            start: i,
            end,
            kind,
        });
        i = end;
    }
    out
}

/// Byte ranges of the lines (newline included).
fn lines(text: &str) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut s = 0;
    for (i, c) in text.bytes().enumerate() {
        if c == b'\n' {
            v.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < text.len() {
        v.push((s, text.len()));
    }
    v
}

/// Lines that hold a key or a header (comments and blank lines are not worth editing); in a
/// text with neither, such as an OBJ file, every line with a token.
fn content_lines(text: &str) -> Vec<(usize, usize)> {
    let toks = scan(text);
    let keyless = toks.iter().all(|t| t.kind == Kind::Value);
    lines(text)
        .into_iter()
        .filter(|&(s, e)| {
            toks.iter()
                .any(|t| (keyless || t.kind != Kind::Value) && t.start >= s && t.start < e)
        })
        .collect()
}

/// Tables: from each header to the next (the keys before the first header form one too).
fn blocks(text: &str) -> Vec<(usize, usize)> {
    let mut starts: Vec<usize> = scan(text)
        .iter()
        .filter(|t| t.kind == Kind::Header)
        .map(|t| text[..t.start].rfind('\n').map_or(0, |k| k + 1))
        .collect();
    starts.insert(0, 0);
    starts.dedup();
    let mut v: Vec<(usize, usize)> = starts.windows(2).map(|w| (w[0], w[1])).collect();
    v.push((*starts.last().unwrap_or(&0), text.len()));
    v
}

/// Values of every type, and numbers at and past the limits parsers check.
pub const INTERESTING: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "+0.0",
    "1",
    "-1",
    "2",
    "0.5",
    "-0.5",
    "-1e-300",
    "5e-324",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "255",
    "256",
    "65535",
    "65536",
    "4294967295",
    "4294967296",
    "2147483648",
    "8192",
    "8193",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "1_000_000",
    "0x7fffffff",
    "0o777",
    "0b101",
    "1979-05-27T07:32:00Z",
    "07:32:00",
    "true",
    "false",
    "\"\"",
    "\"x\"",
    "''",
    "'''\nline\n'''",
    "\"\\u0000\"",
    "\"\\uD800\"",
    "\"é\"",
    "[]",
    "[1]",
    "[0.0, 0.0]",
    "[1.0, 2.0, 3.0]",
    "[1.0, 2.0, 3.0, 4.0]",
    "[nan, inf, -inf]",
    "[[]]",
    "[\"a\", 1]",
    "{}",
    "{ a = 1 }",
    "=",
    "",
];

/// TOML for an f64, whichever it is (Rust's `NaN`/`inf` spellings are not TOML's).
pub fn float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

fn texts(text: &str, kind: Kind) -> Vec<String> {
    let mut v: Vec<String> = scan(text)
        .iter()
        .filter(|t| t.kind == kind)
        .map(|t| text[t.start..t.end].to_string())
        .collect();
    v.sort();
    v.dedup();
    if v.is_empty() {
        v.push("x".into());
    }
    v
}

/// A replacement for a value: extreme numbers, other types, the file's own values, and
/// `extra` (say, paths that name devices or folders).
pub fn replacement(text: &str, extra: &[&str]) -> BoxedStrategy<String> {
    let mut special: Vec<String> = INTERESTING.iter().map(|s| s.to_string()).collect();
    special.extend(extra.iter().map(|s| s.to_string()));
    prop_oneof![
        4 => select(special),
        2 => any::<f64>().prop_map(float),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        1 => (-3i64..300).prop_map(|v| v.to_string()),
        2 => select(texts(text, Kind::Value)),
    ]
    .boxed()
}

#[derive(Clone, Debug)]
pub enum Edit {
    Value {
        which: Index,
        with: String,
    },
    Key {
        which: Index,
        to: String,
    },
    DuplicateLine(Index),
    DeleteLine(Index),
    /// A line cut out and put back elsewhere, usually in another table.
    MoveLine(Index, Index),
    DuplicateBlock(Index),
    DeleteBlock(Index),
    Bytes(bytes::Edit),
}

fn splice(text: &mut String, s: usize, e: usize, with: &str) {
    text.replace_range(s..e, with);
}

fn pick<T: Copy>(v: &[T], i: &Index) -> Option<T> {
    (!v.is_empty()).then(|| v[i.index(v.len())])
}

/// Applies one edit (re-scanning, since earlier edits move everything).
pub fn apply(text: &mut String, e: &Edit) {
    let of_kind = |t: &str, k: Kind| -> Vec<(usize, usize)> {
        scan(t)
            .iter()
            .filter(|x| x.kind == k)
            .map(|x| (x.start, x.end))
            .collect()
    };
    match e {
        Edit::Value { which, with } => {
            if let Some((s, e)) = pick(&of_kind(text, Kind::Value), which) {
                splice(text, s, e, with);
            }
        }
        Edit::Key { which, to } => {
            if let Some((s, e)) = pick(&of_kind(text, Kind::Key), which) {
                splice(text, s, e, to);
            }
        }
        Edit::DuplicateLine(i) => {
            if let Some((s, e)) = pick(&content_lines(text), i) {
                let mut l = text[s..e].to_string();
                if !l.ends_with('\n') {
                    l.insert(0, '\n');
                }
                text.insert_str(e, &l);
            }
        }
        Edit::DeleteLine(i) => {
            if let Some((s, e)) = pick(&content_lines(text), i) {
                splice(text, s, e, "");
            }
        }
        Edit::MoveLine(from, to) => {
            if let Some((s, e)) = pick(&content_lines(text), from) {
                let mut l = text[s..e].to_string();
                if !l.ends_with('\n') {
                    l.push('\n');
                }
                splice(text, s, e, "");
                let at = pick(&lines(text), to).map_or(text.len(), |(s, _)| s);
                text.insert_str(at, &l);
            }
        }
        Edit::DuplicateBlock(i) => {
            if let Some((s, e)) = pick(&blocks(text), i) {
                let mut b = text[s..e].to_string();
                if !text[..e].ends_with('\n') {
                    b.insert(0, '\n');
                }
                text.insert_str(e, &b);
            }
        }
        Edit::DeleteBlock(i) => {
            if let Some((s, e)) = pick(&blocks(text), i) {
                splice(text, s, e, "");
            }
        }
        Edit::Bytes(b) => {
            let mut raw = std::mem::take(text).into_bytes();
            bytes::apply(&mut raw, b);
            *text = bytes::lossy(raw);
        }
    }
}

pub fn edit(text: &str, extra: &[&str]) -> impl Strategy<Value = Edit> {
    let mut keys = texts(text, Kind::Key);
    keys.extend(
        ["bogus", "\"\"", "name.x", "a b", "\"quoted key\"", "Name"]
            .iter()
            .map(|s| s.to_string()),
    );
    prop_oneof![
        6 => (any::<Index>(), replacement(text, extra))
            .prop_map(|(which, with)| Edit::Value { which, with }),
        2 => (any::<Index>(), select(keys)).prop_map(|(which, to)| Edit::Key { which, to }),
        1 => any::<Index>().prop_map(Edit::DuplicateLine),
        1 => any::<Index>().prop_map(Edit::DeleteLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::MoveLine(a, b)),
        1 => any::<Index>().prop_map(Edit::DuplicateBlock),
        1 => any::<Index>().prop_map(Edit::DeleteBlock),
        1 => bytes::edit().prop_map(Edit::Bytes),
    ]
}

/// `seed` with 1 to `max_edits` edits.
pub fn mutated(seed: &str, extra: &[&str], max_edits: usize) -> impl Strategy<Value = String> {
    let seed = seed.to_string();
    // Mostly one edit: a single bad value is what a validator must catch, and the rest of the
    // file stays valid enough to reach it.
    let n = max_edits.max(1);
    let edits =
        prop_oneof![3 => vec(edit(&seed, extra), 1..=1), 1 => vec(edit(&seed, extra), 1..=n)];
    edits.prop_map(move |edits| {
        let mut t = seed.clone();
        for e in &edits {
            apply(&mut t, e);
        }
        t
    })
}

/// Up to `max_parts` of the seed's content lines, tokens, TOML punctuation and interesting
/// values, concatenated.
pub fn soup(seed: &str, extra: &[&str], max_parts: usize) -> impl Strategy<Value = String> {
    let mut vocab: Vec<String> = content_lines(seed)
        .iter()
        .map(|&(s, e)| seed[s..e].to_string())
        .collect();
    vocab.extend(scan(seed).iter().map(|t| seed[t.start..t.end].to_string()));
    vocab.extend(
        [
            " = ", "=", "\n", " ", "[", "]", "[[", "]]", "{", "}", ",", ".", "\"", "'", "#",
            "\"\"\"", "\\",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    vocab.extend(INTERESTING.iter().map(|s| s.to_string()));
    vocab.extend(extra.iter().map(|s| s.to_string()));
    vocab.sort();
    vocab.dedup();
    vec(select(vocab), 0..=max_parts).prop_map(|parts| parts.concat())
}

/// Arbitrary text: random bytes as a text file reader passes them on.
pub fn arbitrary(max_len: usize) -> impl Strategy<Value = String> {
    prop_oneof![
        bytes::arbitrary(max_len).prop_map(bytes::lossy),
        any::<String>(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# c\nname = \"r\" # x\n[[camera]]\nwidth = 640\nlook_at = { eye = [1.0, -2], up = [0, 0, 1] }\nprojection = [\n  [1, 2],\n  [3, 4],\n]\n[tools]\na.b = 'q'\n";

    #[test]
    fn the_scanner_finds_keys_values_and_headers() {
        let toks: Vec<(Kind, &str)> = scan(SAMPLE)
            .iter()
            .map(|t| (t.kind, &SAMPLE[t.start..t.end]))
            .collect();
        use Kind::*;
        assert_eq!(
            toks,
            [
                (Key, "name"),
                (Value, "\"r\""),
                (Header, "[[camera]]"),
                (Key, "width"),
                (Value, "640"),
                (Key, "look_at"),
                (Key, "eye"),
                (Value, "1.0"),
                (Value, "-2"),
                (Key, "up"),
                (Value, "0"),
                (Value, "0"),
                (Value, "1"),
                (Key, "projection"),
                (Value, "1"),
                (Value, "2"),
                (Value, "3"),
                (Value, "4"),
                (Header, "[tools]"),
                (Key, "a.b"),
                (Value, "'q'"),
            ]
        );
        assert_eq!(blocks(SAMPLE).len(), 3);
        assert_eq!(content_lines(SAMPLE).len(), 7);
    }

    #[test]
    fn floats_are_spelled_as_toml_spells_them() {
        assert_eq!(float(f64::NAN), "nan");
        assert_eq!(float(f64::NEG_INFINITY), "-inf");
        assert_eq!(float(-0.0), "-0.0");
        assert_eq!(float(1e300), "1e300");
    }
}
