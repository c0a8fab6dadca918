//! Virtual clay (SEED-NOTES §8, thesis chapter 6): a closed Catmull–Clark surface deformed by
//! direct FFD (Hsu, Hughes, Kaufman 1992) under tools taken from a hand pose.
//!
//! World frame: mm, z up. The potter's wheel therefore turns about a vertical axis parallel to
//! world z (the thesis's "y" is its vertical). Pure computation: no IPC, no threads.
//!
//! One step ([`Clay::step`]): optional wheel rotation, swept-volume push-only contact, direct FFD
//! of the moved data points (minimum-norm, only the moved rows), and a local surface update of
//! the rows those control points reach.

pub mod benchmark;
pub mod clay;
pub mod config;
pub mod contact;
pub mod export;
pub mod ffd;
pub mod guard;
pub mod history;
pub mod import;
pub mod journal;
pub mod sequence;
pub mod session;
pub mod solid_guard;
pub mod surface;
pub mod tools;
pub mod volume;
pub mod workpiece;

pub use clay::{Clay, StepReport};
pub use config::ClayConfig;
pub use tools::{Primitive, ToolKind};
pub use workpiece::{ClayKind, Workpiece};

use handclay_config::ConfigError;
use handclay_geometry::mesh::MeshError;

#[derive(Debug, thiserror::Error)]
pub enum ClayError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("clay lattice {origin}: {err}")]
    Lattice { origin: String, err: MeshError },
    #[error("hand pose{at}: {joint} = {value} is not a finite number")]
    BadPose {
        at: String,
        joint: &'static str,
        value: f64,
    },
    #[error("tool {index}: {msg}")]
    BadTool { index: usize, msg: String },
    #[error("direct FFD: the {n}×{n} system could not be factorised (singular)")]
    Singular { n: usize },
    #[error("volumetric clay: {0}")]
    Volume(String),
    #[error("{path}: {msg}")]
    Io { path: String, msg: String },
    #[error("session {path}: {msg}")]
    Session { path: String, msg: String },
}

impl ClayError {
    pub(crate) fn io(path: &std::path::Path, err: impl std::fmt::Display) -> Self {
        ClayError::Io {
            path: path.display().to_string(),
            msg: err.to_string(),
        }
    }
}
