//! Rig files: the cameras of a rig, each by its 3×4 projection matrix or by intrinsics and a
//! look-at pose. World frame: mm, z up; the hand's home pose is centred near the origin.
//!
//! ```toml
//! name = "thesis4"
//! [[camera]]
//! name = "front"
//! width = 640
//! height = 480
//! intrinsics = { fx = 700.0, fy = 700.0, cx = 320.0, cy = 240.0 }
//! look_at = { eye = [400.0, 0.0, 0.0], target = [0.0, 0.0, 0.0], up = [0.0, 0.0, 1.0] }
//! # or instead of both: projection = [[p11, p12, p13, p14], [...], [...]]
//! ```

use crate::{parse_toml, read_text, ConfigError};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    pub camera: Vec<CameraEntry>,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraEntry {
    pub name: String,
    pub width: u32,
    pub height: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<Intrinsics>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_at: Option<LookAt>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projection: Option<[[f64; 4]; 3]>,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LookAt {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
}

impl RigFile {
    /// A path to a rig file, or the name of a shipped rig (`thesis4`, `poly12`, …).
    pub fn load_or_named(arg: &str) -> Result<Self, ConfigError> {
        if let Some(text) = crate::embedded::rig(arg) {
            return Self::parse(text, &format!("embedded:rigs/{arg}.toml"));
        }
        let path = Path::new(arg);
        if !path.exists() {
            let names: Vec<&str> = crate::embedded::RIGS.iter().map(|(n, _)| *n).collect();
            return Err(ConfigError::invalid(
                arg,
                "rig",
                format!(
                    "no such file, and not a shipped rig (shipped: {})",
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
        let rig: RigFile = parse_toml(text, origin)?;
        rig.validate(origin)?;
        Ok(rig)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a rig serialises")
    }

    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        if self.camera.is_empty() {
            return Err(ConfigError::invalid(
                origin,
                "camera",
                "expected at least one [[camera]]",
            ));
        }
        for (i, c) in self.camera.iter().enumerate() {
            let key = |k: &str| format!("camera[{i}] '{}'.{k}", c.name);
            if c.width == 0 || c.height == 0 || c.width > 8192 || c.height > 8192 {
                return Err(ConfigError::invalid(
                    origin,
                    key("width/height"),
                    "expected an image size of 1..=8192 pixels",
                ));
            }
            match (&c.projection, &c.intrinsics, &c.look_at) {
                (Some(p), None, None) => {
                    if let Some((k, msg)) = bad_projection(p) {
                        return Err(ConfigError::invalid(origin, key(&k), msg));
                    }
                }
                (None, Some(k), Some(l)) => {
                    if let Some((k, msg)) = bad_intrinsics(k).or_else(|| bad_look_at(l)) {
                        return Err(ConfigError::invalid(origin, key(&k), msg));
                    }
                }
                _ => {
                    return Err(ConfigError::invalid(
                        origin,
                        key("projection"),
                        "expected either `projection` (3×4) or both `intrinsics` and `look_at`",
                    ))
                }
            }
        }
        Ok(())
    }
}

/// "NaN" / "inf" / "-inf" for a number that is not finite (TOML spells them so).
fn not_finite(v: f64) -> Option<String> {
    (!v.is_finite()).then(|| format!("{v}: expected a finite number"))
}

/// Why a projection matrix is no camera's, with the entry to blame: a NaN or infinite entry,
/// all zeros, a scale beyond what the projections can be computed at, or a singular left 3×3
/// block (every point would project onto a line or a point).
fn bad_projection(p: &[[f64; 4]; 3]) -> Option<(String, String)> {
    for (i, row) in p.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if let Some(msg) = not_finite(v) {
                return Some((format!("projection[{i}][{j}]"), msg));
            }
        }
    }
    let key = || "projection".to_string();
    let max = p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if max == 0.0 {
        return Some((key(), "all zero: expected a camera's 3×4 matrix".into()));
    }
    // P is defined up to scale, but its products must neither under- nor overflow.
    if !(1e-12..=1e15).contains(&max) {
        return Some((
            key(),
            format!("its largest entry is {max:e}: P is defined up to scale, scale it into 1e-12..=1e15"),
        ));
    }
    // Rank of the left 3×3 block, its rows scaled to unit length (row scale changes no rank).
    let mut m = [[0.0; 3]; 3];
    for (r, row) in p.iter().enumerate() {
        let n = row[..3]
            .iter()
            .map(|v| (v / max).powi(2))
            .sum::<f64>()
            .sqrt();
        if n == 0.0 {
            return Some((
                format!("projection[{r}]"),
                "the row's first three entries are zero: the matrix is degenerate (rank < 3)"
                    .into(),
            ));
        }
        for c in 0..3 {
            m[r][c] = row[c] / max / n;
        }
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    (det.abs() < 1e-9).then(|| {
        (
            key(),
            "degenerate: its left 3×3 block is singular (rank < 3), so it is no pinhole camera"
                .into(),
        )
    })
}

fn bad_intrinsics(k: &Intrinsics) -> Option<(String, String)> {
    for (name, v, positive) in [
        ("fx", k.fx, true),
        ("fy", k.fy, true),
        ("cx", k.cx, false),
        ("cy", k.cy, false),
    ] {
        // `fx > 0` alone passes inf: a camera of infinite focal length (fuzzing).
        let msg = not_finite(v).or_else(|| {
            (positive && v <= 0.0).then(|| format!("{v}: expected a focal length > 0 (pixels)"))
        });
        if let Some(msg) = msg {
            return Some((format!("intrinsics.{name}"), msg));
        }
    }
    None
}

fn bad_look_at(l: &LookAt) -> Option<(String, String)> {
    for (name, v) in [("eye", l.eye), ("target", l.target), ("up", l.up)] {
        for (i, &x) in v.iter().enumerate() {
            if let Some(msg) = not_finite(x) {
                return Some((format!("look_at.{name}[{i}]"), msg));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = "name = \"r\"\n[[camera]]\nname = \"c\"\nwidth = 64\nheight = 48\n\
        intrinsics = { fx = FX, fy = 700.0, cx = 32.0, cy = 24.0 }\n\
        look_at = { eye = [400.0, 0.0, 0.0], target = [0.0, 0.0, 0.0], up = [0.0, 0.0, 1.0] }\n";

    #[test]
    fn an_infinite_focal_length_is_refused() {
        // Found by fuzzing (thesis4.toml with `fx = inf`): `fx > 0` let it through.
        assert!(RigFile::parse(&ONE.replace("FX", "700.0"), "r.toml").is_ok());
        for fx in ["inf", "nan", "-1.0", "0.0"] {
            let e = RigFile::parse(&ONE.replace("FX", fx), "r.toml").unwrap_err();
            assert!(e.to_string().contains("intrinsics"), "{fx}: {e}");
        }
    }
}

#[cfg(test)]
mod bad_numbers {
    use super::*;

    /// thesis4 with its first camera's text replaced: `from` → `to`.
    fn thesis4_with(from: &str, to: &str) -> String {
        let t = crate::embedded::RIG_THESIS4;
        assert!(t.contains(from), "{from}");
        t.replacen(from, to, 1)
    }

    /// thesis4 with its first camera given by a projection matrix instead.
    fn projection(p: &str) -> String {
        let t = crate::embedded::RIG_THESIS4;
        let (a, b) = (
            t.find("[camera.intrinsics]").unwrap(),
            t.find("\n[[camera]]").unwrap(),
        );
        format!("{}projection = {p}\n{}", &t[..a], &t[b..])
    }

    fn error(text: &str) -> String {
        RigFile::parse(text, "my-rig.toml").unwrap_err().to_string()
    }

    #[test]
    fn nan_inf_and_degenerate_cameras_name_the_camera_and_key() {
        let front = "my-rig.toml: camera[0] 'front'.";
        for (from, to, key, why) in [
            (
                "fx = 700.0",
                "fx = nan",
                "intrinsics.fx",
                "NaN: expected a finite number",
            ),
            (
                "fy = 700.0",
                "fy = -inf",
                "intrinsics.fy",
                "-inf: expected a finite number",
            ),
            (
                "cy = 240.0",
                "cy = inf",
                "intrinsics.cy",
                "inf: expected a finite number",
            ),
            (
                "fx = 700.0",
                "fx = 0.0",
                "intrinsics.fx",
                "0: expected a focal length > 0",
            ),
            (
                "eye = [400.0, 0.0, 0.0]",
                "eye = [400.0, nan, 0.0]",
                "look_at.eye[1]",
                "NaN: expected",
            ),
            (
                "up = [0.0, 0.0, 1.0]",
                "up = [0.0, 0.0, inf]",
                "look_at.up[2]",
                "inf: expected",
            ),
        ] {
            let e = error(&thesis4_with(from, to));
            assert!(e.starts_with(&format!("{front}{key}: {why}")), "{to}: {e}");
        }
        let good = "[[700.0, 0.0, 320.0, 0.0], [0.0, 700.0, 240.0, 0.0], [0.0, 0.0, 1.0, 400.0]]";
        RigFile::parse(&projection(good), "my-rig.toml").unwrap();
        for (p, key, why) in [
            (
                good.replacen("240.0", "nan", 1),
                "projection[1][2]",
                "NaN: expected a finite",
            ),
            (
                good.replacen("400.0", "inf", 1),
                "projection[2][3]",
                "inf: expected a finite",
            ),
            (
                "[[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]".into(),
                "projection",
                "all zero",
            ),
            (
                "[[0.0, 0.0, 0.0, 5.0], [0.0, 700.0, 240.0, 0.0], [0.0, 0.0, 1.0, 400.0]]".into(),
                "projection[0]",
                "the row's first three entries are zero",
            ),
            (
                // Rows 0 and 1 parallel: rank 2.
                "[[700.0, 0.0, 320.0, 0.0], [1400.0, 0.0, 640.0, 9.0], [0.0, 0.0, 1.0, 400.0]]"
                    .into(),
                "projection",
                "degenerate: its left 3×3 block is singular",
            ),
            (
                good.replace(".0,", "e-300,").replace(".0]", "e-300]"),
                "projection",
                "its largest entry is 7e-298",
            ),
        ] {
            let e = error(&projection(&p));
            assert!(e.starts_with(&format!("{front}{key}: {why}")), "{p}: {e}");
        }
        // Any other scale and sign is the same camera, and is accepted.
        let scaled = "[[-7.0, 0.0, -3.2, 0.0], [0.0, -7.0, -2.4, 0.0], [0.0, 0.0, -0.01, -4.0]]";
        RigFile::parse(&projection(scaled), "my-rig.toml").unwrap();
    }
}
