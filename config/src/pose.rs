//! Pose files: named hand poses as joint angles in degrees from the open flat hand.
//!
//! ```toml
//! [[pose]]
//! name = "Pose-C"
//! index_mp_flex = 50.0          # any of DOF_NAMES; missing ones are 0 (wrist: the hand's home)
//! ```
//! Finger DIP angles left out follow the coupling DIP = 2/3 PIP when it is on (the default).

use crate::{parse_toml, read_text, ConfigError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The 31 degrees of freedom, in the order of the model's parameter vector.
pub const DOF_NAMES: [&str; 31] = [
    "thumb_cm_abd",
    "thumb_cm_flex",
    "thumb_mp_abd",
    "thumb_mp_flex",
    "thumb_ip",
    "index_cm",
    "index_mp_abd",
    "index_mp_flex",
    "index_pip",
    "index_dip",
    "middle_cm",
    "middle_mp_abd",
    "middle_mp_flex",
    "middle_pip",
    "middle_dip",
    "ring_cm",
    "ring_mp_abd",
    "ring_mp_flex",
    "ring_pip",
    "ring_dip",
    "little_cm",
    "little_mp_abd",
    "little_mp_flex",
    "little_pip",
    "little_dip",
    "wrist_rx",
    "wrist_ry",
    "wrist_rz",
    "wrist_tx",
    "wrist_ty",
    "wrist_tz",
];

pub fn dof_index(name: &str) -> Option<usize> {
    DOF_NAMES.iter().position(|n| *n == name)
}

/// The largest joint angle (°) or wrist translation (mm) a pose may name: far beyond any hand,
/// and small enough that differences and interpolations between poses stay finite (found by
/// fuzzing: a sequence key at x = 1.8e308 made the in-between poses inf and NaN).
pub const MAX_VALUE: f64 = 1e6;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    pub pose: Vec<PoseEntry>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct PoseEntry {
    pub name: String,
    #[serde(default)]
    pub note: Option<String>,
    #[serde(flatten)]
    pub values: BTreeMap<String, f64>,
}

impl PoseFile {
    pub fn thesis() -> Self {
        Self::parse(crate::embedded::THESIS_POSES, "embedded:poses/thesis.toml")
            .expect("the embedded pose file is valid")
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&read_text(path)?, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let file: PoseFile = parse_toml(text, origin)?;
        if file.pose.is_empty() {
            return Err(ConfigError::invalid(
                origin,
                "pose",
                "expected at least one [[pose]]",
            ));
        }
        for p in &file.pose {
            for (k, v) in &p.values {
                if dof_index(k).is_none() {
                    return Err(ConfigError::invalid(
                        origin,
                        format!("pose '{}'.{k}", p.name),
                        format!("unknown joint; expected one of: {}", DOF_NAMES.join(", ")),
                    ));
                }
                if !(v.is_finite() && v.abs() <= MAX_VALUE) {
                    return Err(ConfigError::invalid(
                        origin,
                        format!("pose '{}'.{k}", p.name),
                        format!("{v}: expected a finite number of at most {MAX_VALUE:e} (mm or °)"),
                    ));
                }
            }
        }
        Ok(file)
    }

    pub fn get(&self, name: &str) -> Option<&PoseEntry> {
        self.pose.iter().find(|p| p.name.eq_ignore_ascii_case(name))
    }
}
