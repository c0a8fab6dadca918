//! The clay's configuration file (`config/clay/default.toml`, embedded).

use handclay_config::{parse_toml, read_text, ConfigError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const DEFAULT_TOML: &str = include_str!("../../../config/clay/default.toml");

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ClayConfig {
    pub lattice: LatticeConfig,
    pub tools: ToolsConfig,
    pub solver: SolverConfig,
    pub volume: VolumeConfig,
    /// The volumetric clay's grid (`[sdf]`; defaults when absent).
    #[serde(default)]
    pub sdf: crate::volume::SdfConfig,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Relative singular-value cut-off of the pseudo-inverse.
    pub truncate: f64,
    pub passes: usize,
    /// Scale back a step that would make the surface cross itself or fold
    /// (`solid_guard`); false: every push is taken as the lattice fits it, as before.
    #[serde(default = "keep_solid")]
    pub keep_solid: bool,
}

fn keep_solid() -> bool {
    true
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LatticeShape {
    Cube,
    Obj,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LatticeConfig {
    pub shape: LatticeShape,
    #[serde(default = "default_per_face")]
    pub per_face: usize,
    #[serde(default = "default_half_size")]
    pub half_size: f64,
    /// With shape = "obj"; relative paths are resolved against the config file's folder.
    #[serde(default)]
    pub obj: Option<PathBuf>,
    pub levels: usize,
    /// Where the lattice's origin goes in the world (the cube is centred on it).
    pub centre: [f64; 3],
}

fn default_per_face() -> usize {
    8
}
fn default_half_size() -> f64 {
    40.0
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ToolsConfig {
    pub spatula_half_thickness: f64,
    pub radius_scale: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VolumeConfig {
    pub constant: bool,
    pub tolerance: f64,
}

impl Default for ClayConfig {
    fn default() -> Self {
        Self::parse(DEFAULT_TOML, "embedded:clay/default.toml")
            .expect("the embedded clay config is valid")
    }
}

impl ClayConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let mut c = Self::parse(&read_text(path)?, &path.display().to_string())?;
        if let (Some(obj), Some(dir)) = (&c.lattice.obj, path.parent()) {
            if obj.is_relative() {
                c.lattice.obj = Some(dir.join(obj));
            }
        }
        Ok(c)
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let c: ClayConfig = parse_toml(text, origin)?;
        c.validate(origin)?;
        Ok(c)
    }

    /// Every bound the config file is held to (a session file's config too).
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let l = &self.lattice;
        let bad = |key: &str, msg: &str| Err(ConfigError::invalid(origin, key, msg));
        if l.shape == LatticeShape::Cube && !(1..=64).contains(&l.per_face) {
            return bad("lattice.per_face", "expected 1 to 64");
        }
        if l.shape == LatticeShape::Cube && !(l.half_size.is_finite() && l.half_size > 0.0) {
            return bad("lattice.half_size", "expected a positive number of mm");
        }
        if l.shape == LatticeShape::Obj && l.obj.is_none() {
            return bad("lattice.obj", "shape = \"obj\" needs a path to a quad OBJ");
        }
        if l.levels > 4 {
            return bad("lattice.levels", "expected 0 to 4");
        }
        if !l.centre.iter().all(|c| c.is_finite()) {
            return bad("lattice.centre", "expected finite coordinates");
        }
        let t = &self.tools;
        if !(t.spatula_half_thickness.is_finite() && t.spatula_half_thickness > 0.0) {
            return bad(
                "tools.spatula_half_thickness",
                "expected a positive number of mm",
            );
        }
        if !(t.radius_scale.is_finite() && t.radius_scale > 0.0) {
            return bad("tools.radius_scale", "expected a positive factor");
        }
        let s = &self.solver;
        if !(s.truncate.is_finite() && s.truncate > 0.0 && s.truncate < 1.0) {
            return bad("solver.truncate", "expected a fraction in (0, 1)");
        }
        if !(1..=16).contains(&s.passes) {
            return bad("solver.passes", "expected 1 to 16");
        }
        let v = &self.volume;
        if !(v.tolerance.is_finite() && v.tolerance > 0.0 && v.tolerance < 0.1) {
            return bad("volume.tolerance", "expected a relative error in (0, 0.1)");
        }
        if let Err(msg) = self.sdf.validate() {
            let (key, msg) = msg.split_once(": ").unwrap_or(("sdf", msg.as_str()));
            return bad(key, msg);
        }
        Ok(())
    }

    /// A cube clay of `per_face` × `per_face` quads per face and `levels` levels, otherwise the
    /// defaults (used by benchmarks and tests).
    pub fn cube(per_face: usize, levels: usize) -> Self {
        let mut c = Self::default();
        c.lattice.shape = LatticeShape::Cube;
        c.lattice.per_face = per_face;
        c.lattice.levels = levels;
        c
    }
}
