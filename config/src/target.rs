//! Calibration target files: square fiducial markers (handclay's 4×4-bit dictionary, ids
//! 0..[`DICTIONARY_SIZE`]) on the planar faces of a rigid object, e.g. the six faces of a box.
//! `handclay calibrate --images` finds the markers in each camera's image and calibrates the
//! camera from their corners, so the faces a camera sees must not all lie in one plane (DLT
//! needs non-coplanar points): a target whose markers are all coplanar is refused here.
//!
//! ```toml
//! name = "box"
//! # Optional: where the target stands in the world (mm, z up). world = R·p + t with
//! # R = Rz(rz)·Ry(ry)·Rx(rx) (degrees, x first). Default: identity.
//! placement = { rotation_deg = [65.0, 40.0, 30.0], translation = [0.0, 0.0, 0.0] }
//!
//! [[face]]
//! name = "+x"
//! origin = [50.0, -50.0, -50.0]   # the face's bottom-left corner, seen from outside (mm)
//! right = [0.0, 1.0, 0.0]         # the face's x axis (seen from outside: to the right)
//! up = [0.0, 0.0, 1.0]            # its y axis (up); the markers face right × up
//! size = [100.0, 100.0]           # width (along right) and height (along up), mm
//! [[face.marker]]
//! id = 0                          # dictionary id, unique in the file
//! centre = [25.0, 75.0]           # the marker's centre on the face (mm from origin, x right, y up)
//! size = 36.0                     # side of its black square (mm): 6 cells, 1 of border each side
//! ```
//!
//! Every marker needs a white quiet zone of one cell (size / 6) around its black square, on its
//! face: markers may not overlap each other's quiet zones nor leave the face.

use crate::{parse_toml, read_text, ConfigError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Number of marker ids of handclay's dictionary (geometry's `calibration::dictionary`).
pub const DICTIONARY_SIZE: u32 = 31;
/// Cells per side of a marker: one border cell on each side of the 4×4 bits.
pub const MARKER_CELLS: f64 = 6.0;

/// Shipped targets by name, for `--target NAME` without a path.
pub const SHIPPED: &[(&str, &str)] = &[("box", include_str!("../targets/box.toml"))];

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    #[serde(default)]
    pub placement: Placement,
    pub face: Vec<Face>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    #[serde(default)]
    pub translation: [f64; 3],
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Face {
    pub name: String,
    pub origin: [f64; 3],
    pub right: [f64; 3],
    pub up: [f64; 3],
    pub size: [f64; 2],
    #[serde(default)]
    pub marker: Vec<Marker>,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Marker {
    pub id: u32,
    pub centre: [f64; 2],
    pub size: f64,
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: V3) -> Option<V3> {
    let n = dot(a, a).sqrt();
    (n > 1e-12 && n.is_finite()).then(|| a.map(|v| v / n))
}

impl Face {
    /// Unit right and up axes (validated orthogonal) and the outward normal right × up.
    pub fn axes(&self) -> (V3, V3, V3) {
        let r = unit(self.right).unwrap_or([1.0, 0.0, 0.0]);
        let u = unit(self.up).unwrap_or([0.0, 1.0, 0.0]);
        (r, u, cross(r, u))
    }

    /// A point of the face plane in the target's frame: origin + x·right + y·up.
    pub fn point(&self, x: f64, y: f64) -> V3 {
        let (r, u, _) = self.axes();
        [0, 1, 2].map(|k| self.origin[k] + x * r[k] + y * u[k])
    }
}

impl TargetFile {
    /// A path to a target file, or the name of a shipped target (`box`).
    pub fn load_or_named(arg: &str) -> Result<Self, ConfigError> {
        if let Some((name, text)) = SHIPPED.iter().find(|(n, _)| *n == arg) {
            return Self::parse(text, &format!("embedded:targets/{name}.toml"));
        }
        let path = Path::new(arg);
        if !path.exists() {
            let names: Vec<&str> = SHIPPED.iter().map(|(n, _)| *n).collect();
            return Err(ConfigError::invalid(
                arg,
                "target",
                format!(
                    "no such file, and not a shipped target (shipped: {})",
                    names.join(", ")
                ),
            ));
        }
        Self::load(path)
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&read_text(path)?, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let t: TargetFile = parse_toml(text, origin)?;
        t.validate(origin)?;
        Ok(t)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a target serialises")
    }

    /// Number of markers over all faces.
    pub fn marker_count(&self) -> usize {
        self.face.iter().map(|f| f.marker.len()).sum()
    }

    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: String, msg: String| Err(ConfigError::invalid(origin, key, msg));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&self.placement.rotation_deg) || !finite(&self.placement.translation) {
            return bad(
                "placement".into(),
                "expected finite numbers (NaN or inf found)".into(),
            );
        }
        if self.face.is_empty() {
            return bad("face".into(), "expected at least one [[face]]".into());
        }
        let mut seen: Vec<(u32, String)> = Vec::new();
        for (fi, f) in self.face.iter().enumerate() {
            let key = |k: &str| format!("face[{fi}] '{}'.{k}", f.name);
            for (k, v) in [
                ("origin", &f.origin[..]),
                ("right", &f.right),
                ("up", &f.up),
            ] {
                if !finite(v) {
                    return bad(key(k), "expected finite numbers (NaN or inf found)".into());
                }
            }
            let (Some(r), Some(u)) = (unit(f.right), unit(f.up)) else {
                return bad(key("right/up"), "expected non-zero axis vectors".into());
            };
            if dot(r, u).abs() > 1e-6 {
                return bad(
                    key("right/up"),
                    format!(
                        "the axes are not orthogonal (cos = {:.3e}); the face is a rectangle",
                        dot(r, u)
                    ),
                );
            }
            if !(finite(&f.size) && f.size[0] > 0.0 && f.size[1] > 0.0) {
                return bad(
                    key("size"),
                    format!("{:?}: expected a width and height > 0 (mm)", f.size),
                );
            }
            for (mi, m) in f.marker.iter().enumerate() {
                let mkey =
                    |k: &str| format!("face[{fi}] '{}'.marker[{mi}] (id {}).{k}", f.name, m.id);
                if m.id >= DICTIONARY_SIZE {
                    return bad(
                        mkey("id"),
                        format!("expected an id below {DICTIONARY_SIZE} (the dictionary's size)"),
                    );
                }
                if let Some((_, other)) = seen.iter().find(|(id, _)| *id == m.id) {
                    return bad(
                        mkey("id"),
                        format!(
                            "duplicate id: also on face '{other}'; every marker needs its own id"
                        ),
                    );
                }
                seen.push((m.id, f.name.clone()));
                if !(m.size.is_finite() && m.size > 0.0 && finite(&m.centre)) {
                    return bad(
                        mkey("size/centre"),
                        "expected finite numbers and a size > 0 (mm)".into(),
                    );
                }
                // The black square plus one cell of white quiet zone must lie on the face.
                let half = m.size / 2.0 * (MARKER_CELLS + 2.0) / MARKER_CELLS;
                let (cx, cy) = (m.centre[0], m.centre[1]);
                if cx - half < -1e-9
                    || cy - half < -1e-9
                    || cx + half > f.size[0] + 1e-9
                    || cy + half > f.size[1] + 1e-9
                {
                    return bad(
                        mkey("centre"),
                        format!(
                            "the marker with its quiet zone ({:.1} mm square) leaves the {}×{} mm face",
                            2.0 * half,
                            f.size[0],
                            f.size[1]
                        ),
                    );
                }
                for (mj, o) in f.marker.iter().enumerate().take(mi) {
                    // Quiet zones may touch; the black squares must stay a cell apart.
                    let gap = (m.size + o.size) / 2.0 + m.size.max(o.size) / MARKER_CELLS;
                    if (cx - o.centre[0]).abs() < gap - 1e-9
                        && (cy - o.centre[1]).abs() < gap - 1e-9
                    {
                        return bad(
                            mkey("centre"),
                            format!("overlaps marker[{mj}] (id {}) or its quiet zone", o.id),
                        );
                    }
                }
            }
        }
        if seen.is_empty() {
            return bad("face.marker".into(), "the target has no markers".into());
        }
        self.check_not_coplanar(origin)
    }

    /// DLT needs corners off one plane: refuse a target whose marked faces share one plane.
    fn check_not_coplanar(&self, origin: &str) -> Result<(), ConfigError> {
        let marked: Vec<&Face> = self.face.iter().filter(|f| !f.marker.is_empty()).collect();
        let scale = marked
            .iter()
            .flat_map(|f| f.origin.iter().chain(&f.size))
            .fold(1.0f64, |m, v| m.max(v.abs()));
        let (_, _, n0) = marked[0].axes();
        let o0 = marked[0].origin;
        let off_plane = marked.iter().any(|f| {
            let (_, _, n) = f.axes();
            let far = f.point(f.size[0], f.size[1]);
            cross(n, n0).iter().any(|v| v.abs() > 1e-6)
                || dot(sub(f.origin, o0), n0).abs() > 1e-6 * scale
                || dot(sub(far, o0), n0).abs() > 1e-6 * scale
        });
        if off_plane {
            Ok(())
        } else {
            Err(ConfigError::invalid(
                origin,
                "face",
                "all markers lie in one plane: DLT calibration needs non-coplanar points, so \
                 the target needs markers on at least two faces that are not in one plane",
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        SHIPPED[0].1.to_string()
    }

    #[test]
    fn the_shipped_box_parses() {
        let t = TargetFile::load_or_named("box").unwrap();
        assert_eq!(t.face.len(), 6);
        assert_eq!(t.marker_count(), 24);
        let again = TargetFile::parse(&t.to_toml(), "round-trip").unwrap();
        assert_eq!(again, t);
    }

    #[test]
    fn bad_targets_name_what_is_wrong() {
        let cases: Vec<(String, &str)> = vec![
            (
                shipped().replacen("id = 1\n", "id = 0\n", 1),
                "duplicate id",
            ),
            (
                shipped().replacen("id = 1\n", "id = 31\n", 1),
                "expected an id below 31",
            ),
            (
                shipped().replacen("size = 36.0", "size = nan", 1),
                "expected finite",
            ),
            (
                shipped().replacen("origin = [50.0", "origin = [nan", 1),
                "expected finite numbers",
            ),
            (
                shipped().replacen("up = [0.0, 0.0, 1.0]", "up = [0.0, 0.5, 1.0]", 1),
                "not orthogonal",
            ),
            (
                shipped().replacen("size = 36.0", "size = 80.0", 1),
                "leaves the",
            ),
            (
                shipped().replacen("centre = [25.0, 75.0]", "centre = [40.0, 70.0]", 1),
                "overlaps",
            ),
            (shipped() + "\nbogus = 1\n", "unknown field"),
        ];
        for (text, want) in cases {
            let e = TargetFile::parse(&text, "t.toml").unwrap_err().to_string();
            assert!(e.contains(want), "want {want:?}: {e}");
            assert!(e.starts_with("t.toml"), "{e}");
        }
    }

    #[test]
    fn a_coplanar_target_is_refused() {
        let one_face = "name = \"flat\"\n[[face]]\nname = \"a\"\norigin = [0.0, 0.0, 0.0]\n\
            right = [1.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nsize = [100.0, 100.0]\n\
            [[face.marker]]\nid = 0\ncentre = [25.0, 25.0]\nsize = 30.0\n\
            [[face.marker]]\nid = 1\ncentre = [75.0, 75.0]\nsize = 30.0\n";
        let e = TargetFile::parse(one_face, "flat.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("non-coplanar"), "{e}");
        // A second face in the same plane is still coplanar; tilted out of it, it is not.
        let second = "[[face]]\nname = \"b\"\norigin = [200.0, 0.0, 0.0]\n\
            right = [1.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nsize = [100.0, 100.0]\n\
            [[face.marker]]\nid = 2\ncentre = [50.0, 50.0]\nsize = 30.0\n";
        let two = format!("{one_face}{second}");
        assert!(TargetFile::parse(&two, "flat.toml").is_err());
        let tilted = two.replacen(
            "up = [0.0, 1.0, 0.0]\nsize = [100.0, 100.0]\n[[face.marker]]\nid = 2",
            "up = [0.0, 0.0, 1.0]\nsize = [100.0, 100.0]\n[[face.marker]]\nid = 2",
            1,
        );
        TargetFile::parse(&tilted, "box.toml").unwrap();
    }
}
