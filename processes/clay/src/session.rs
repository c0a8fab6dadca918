//! Save and load of a clay session (JSON): config, lattice topology, control points, the
//! constant-volume target, the wheel and the undo/redo history. Floats are written shortest
//! round-trip, so a loaded session is bit-identical to the saved one.

use crate::clay::Clay;
use crate::config::ClayConfig;
use crate::history::History;
use crate::surface::ClaySurface;
use crate::ClayError;
use handclay_geometry::mesh::{Point, QuadMesh};
use handclay_geometry::subdivision::Subdivision;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const FORMAT: &str = "handclay-clay-session";
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SessionFile {
    format: String,
    version: u32,
    config: ClayConfig,
    control_faces: Vec<[u32; 4]>,
    control: Vec<[f64; 3]>,
    target_volume: f64,
    wheel_deg_per_step: f64,
    wheel_axis: [f64; 2],
    history: History,
}

pub fn to_string(clay: &Clay) -> String {
    let s = &clay.surface;
    let file = SessionFile {
        format: FORMAT.into(),
        version: VERSION,
        config: clay.config.clone(),
        control_faces: s.subdivision.control_faces.clone(),
        control: s.control.iter().map(|p| [p.x, p.y, p.z]).collect(),
        target_volume: clay.target_volume,
        wheel_deg_per_step: clay.wheel_deg_per_step,
        wheel_axis: clay.wheel_axis,
        history: clay.history.clone(),
    };
    serde_json::to_string(&file).expect("a session serialises")
}

pub fn save(clay: &Clay, path: &Path) -> Result<(), ClayError> {
    std::fs::write(path, to_string(clay)).map_err(|e| ClayError::io(path, e))
}

pub fn load(path: &Path) -> Result<Clay, ClayError> {
    let text = std::fs::read_to_string(path).map_err(|e| ClayError::io(path, e))?;
    from_str(&text, &path.display().to_string())
}

pub fn from_str(text: &str, origin: &str) -> Result<Clay, ClayError> {
    let err = |msg: String| ClayError::Session {
        path: origin.to_string(),
        msg,
    };
    let f: SessionFile = serde_json::from_str(text).map_err(|e| err(e.to_string()))?;
    if f.format != FORMAT || f.version != VERSION {
        return Err(err(format!(
            "format {:?} version {}: expected {FORMAT:?} version {VERSION}",
            f.format, f.version
        )));
    }
    // The config inside a session is held to the config file's bounds (a huge `levels` would
    // allocate without bound).
    f.config
        .validate(origin)
        .map_err(|e| err(format!("its config: {e}")))?;
    let lattice = QuadMesh {
        positions: f.control.iter().map(|c| Point::from(*c)).collect(),
        faces: f.control_faces,
    };
    lattice
        .validate()
        .map_err(|e| err(format!("control lattice: {e}")))?;
    let sub = Subdivision::from_topology(
        &lattice.faces,
        lattice.positions.len(),
        f.config.lattice.levels,
    )
    .map_err(|e| err(format!("control lattice: {e}")))?;
    let n = lattice.positions.len();
    for s in f.history.undo.iter().chain(&f.history.redo) {
        if s.index.iter().any(|&i| i as usize >= n)
            || s.before.len() != s.index.len()
            || s.after.len() != s.index.len()
        {
            return Err(err(
                "history refers to control points the lattice lacks".into()
            ));
        }
    }
    if !f.target_volume.is_finite() || !f.wheel_deg_per_step.is_finite() {
        return Err(err(
            "target_volume and wheel_deg_per_step must be finite".into()
        ));
    }
    let mut clay = Clay::from_surface(f.config, ClaySurface::from_parts(lattice.positions, sub));
    clay.target_volume = f.target_volume;
    clay.wheel_deg_per_step = f.wheel_deg_per_step;
    clay.wheel_axis = f.wheel_axis;
    clay.history = f.history;
    Ok(clay)
}
