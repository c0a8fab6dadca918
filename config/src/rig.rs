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
                    if !p.iter().flatten().all(|v| v.is_finite()) {
                        return Err(ConfigError::invalid(
                            origin,
                            key("projection"),
                            "expected finite numbers",
                        ));
                    }
                }
                (None, Some(k), Some(l)) => {
                    if !(k.fx > 0.0 && k.fy > 0.0 && k.cx.is_finite() && k.cy.is_finite()) {
                        return Err(ConfigError::invalid(
                            origin,
                            key("intrinsics"),
                            "expected fx, fy > 0 and finite cx, cy",
                        ));
                    }
                    if !l
                        .eye
                        .iter()
                        .chain(&l.target)
                        .chain(&l.up)
                        .all(|v| v.is_finite())
                    {
                        return Err(ConfigError::invalid(
                            origin,
                            key("look_at"),
                            "expected finite numbers",
                        ));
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
