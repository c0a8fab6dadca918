//! Whichever clay a sculptor works — the thesis's surface clay or the volumetric one
//! (`[clay] kind`) — behind one face, so that the rig's clay stage, its journal, a replay and
//! the export treat both alike.

use crate::export::{self, Format};
use crate::tools::Primitive;
use crate::volume::{self, VolumeClay};
use crate::{session, Clay, ClayConfig, ClayError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which clay: the Catmull–Clark surface deformed by direct FFD (the thesis), or the signed
/// distance grid (cannot fold, keeps its volume; see `volume`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ClayKind {
    #[default]
    Surface,
    Volume,
}

impl ClayKind {
    pub fn name(self) -> &'static str {
        match self {
            ClayKind::Surface => "surface",
            ClayKind::Volume => "volume",
        }
    }
}

// One per clay process (752 against 456 bytes): boxing either buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Workpiece {
    Surface(Clay),
    Volume(VolumeClay),
}

impl Workpiece {
    pub fn new(kind: ClayKind, config: ClayConfig) -> Result<Self, ClayError> {
        Ok(match kind {
            ClayKind::Surface => Workpiece::Surface(Clay::new(config)?),
            ClayKind::Volume => Workpiece::Volume(VolumeClay::new(config)?),
        })
    }

    pub fn kind(&self) -> ClayKind {
        match self {
            Workpiece::Surface(_) => ClayKind::Surface,
            Workpiece::Volume(_) => ClayKind::Volume,
        }
    }

    pub fn config(&self) -> &ClayConfig {
        match self {
            Workpiece::Surface(c) => &c.config,
            Workpiece::Volume(c) => &c.config,
        }
    }

    pub fn surface_clay(&self) -> Option<&Clay> {
        match self {
            Workpiece::Surface(c) => Some(c),
            Workpiece::Volume(_) => None,
        }
    }

    pub fn volume_clay(&self) -> Option<&VolumeClay> {
        match self {
            Workpiece::Surface(_) => None,
            Workpiece::Volume(c) => Some(c),
        }
    }

    /// The potter's wheel's turn at each following step (degrees).
    pub fn set_wheel_deg_per_step(&mut self, deg: f64) {
        match self {
            Workpiece::Surface(c) => c.wheel_deg_per_step = deg,
            Workpiece::Volume(c) => c.wheel_deg_per_step = deg,
        }
    }

    /// One step of the tools from `prev` to `cur`; what it changed: the surface's data points
    /// moved, or the grid points cut.
    pub fn step(&mut self, prev: &[Primitive], cur: &[Primitive]) -> Result<usize, ClayError> {
        Ok(match self {
            Workpiece::Surface(c) => c.step(prev, cur)?.moved,
            Workpiece::Volume(c) => c.step(prev, cur)?.points_cut,
        })
    }

    /// Enclosed volume (mm³).
    pub fn volume(&self) -> f64 {
        match self {
            Workpiece::Surface(c) => c.volume(),
            Workpiece::Volume(c) => c.volume(),
        }
    }

    /// The clay's surface written as OBJ, PLY or STL.
    pub fn export(&self, format: Format, path: &Path) -> Result<(), ClayError> {
        let bytes = match self {
            Workpiece::Surface(c) => export::to_bytes(&c.mesh(), format),
            Workpiece::Volume(c) => export::triangles_to_bytes(&c.mesh(), format),
        };
        std::fs::write(path, bytes).map_err(|e| ClayError::io(path, e))
    }

    /// The clay's session: the surface clay's JSON or the volumetric clay's binary.
    pub fn to_bytes(&self) -> Vec<u8> {
        match self {
            Workpiece::Surface(c) => session::to_string(c).into_bytes(),
            Workpiece::Volume(c) => volume::session::to_bytes(c),
        }
    }

    /// A session of either kind, told apart by its first line.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, ClayError> {
        if volume::session::is_volume(bytes) {
            return Ok(Workpiece::Volume(volume::session::from_bytes(
                bytes, origin,
            )?));
        }
        let text = std::str::from_utf8(bytes).map_err(|e| ClayError::Session {
            path: origin.to_string(),
            msg: format!("neither a volumetric clay nor a JSON session ({e})"),
        })?;
        Ok(Workpiece::Surface(session::from_str(text, origin)?))
    }

    pub fn save(&self, path: &Path) -> Result<(), ClayError> {
        std::fs::write(path, self.to_bytes()).map_err(|e| ClayError::io(path, e))
    }

    pub fn load(path: &Path) -> Result<Self, ClayError> {
        let bytes = std::fs::read(path).map_err(|e| ClayError::io(path, e))?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }
}
