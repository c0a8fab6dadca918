//! The hand's shape in a recording: the online calibration's last `/handclay/hand/shape` on
//! the rig's hand file stored beside it (`handclay hand calibrate --from-recording`).

use crate::native;
use crate::reader::{self, ReadError};
use crate::record::{HAND_METADATA_KEY, RIG_METADATA};
use crate::topics;
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{Shape, N_SHAPE};
use handclay_ipc_types::HandShapeMsg;
use nalgebra::DMatrix;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{0}: bad record at byte offset {1}; pass a whole recording (the last shape may be past it)")]
    Damaged(String, String),
    #[error("{0}: no hand file in its metadata (recorded before the rig kept one, or not by `handclay record`)")]
    NoHand(String),
    #[error("{0}: its hand file does not parse: {1}")]
    BadHand(String, String),
    #[error("{0}: no /handclay/hand/shape message: the rig's online calibration (`[fit] calibrate_hand`) published none (off, or the hand was never followed), or the recording's topics left out `pose`")]
    NoShape(String),
    #[error("{0}: a hand shape message: {1}")]
    Decode(String, String),
}

/// The recording's last shape.
#[derive(Clone, Debug)]
pub struct RecordedShape {
    pub base: HandSpec,
    pub shape: Shape,
    pub covariance: DMatrix<f64>,
    pub constrained: [bool; N_SHAPE],
    pub version: u32,
    pub settled: bool,
    pub settled_at: u64,
}

/// Every hand shape message of a recording, in order.
pub fn shapes(rec: &reader::Recording) -> Result<Vec<HandShapeMsg>, String> {
    rec.topic(topics::HAND_SHAPE)
        .map(|m| native::read::<HandShapeMsg>(&m.data, "hand shape").map_err(|e| e.to_string()))
        .collect()
}

/// The rig's hand file a recording stored (its metadata).
pub fn recorded_hand(rec: &reader::Recording, name: &str) -> Result<HandSpec, ShapeError> {
    let text = rec
        .metadata
        .get(RIG_METADATA)
        .and_then(|m| m.get(HAND_METADATA_KEY))
        .filter(|t| !t.is_empty())
        .ok_or_else(|| ShapeError::NoHand(name.into()))?;
    HandSpec::parse(text, "the recording's hand file")
        .map_err(|e| ShapeError::BadHand(name.into(), e.to_string()))
}

pub fn last_shape(path: &Path) -> Result<RecordedShape, ShapeError> {
    let name = path.display().to_string();
    let rec = reader::read_file(path)?;
    if let Some(d) = &rec.damage {
        return Err(ShapeError::Damaged(name, d.to_string()));
    }
    let base = recorded_hand(&rec, &name)?;
    let all = shapes(&rec).map_err(|e| ShapeError::Decode(name.clone(), e))?;
    let m = all
        .last()
        .ok_or_else(|| ShapeError::NoShape(name.clone()))?;
    let shape = Shape(m.shape);
    let info = DMatrix::from_row_slice(N_SHAPE, N_SHAPE, &m.info);
    if !shape.is_finite() || !info.iter().all(|v| v.is_finite()) {
        return Err(ShapeError::Decode(name, "not finite".into()));
    }
    let covariance = info
        .clone()
        .cholesky()
        .map(|c| c.inverse())
        .ok_or_else(|| {
            ShapeError::Decode(name, "its information is not positive definite".into())
        })?;
    Ok(RecordedShape {
        base,
        shape,
        covariance,
        constrained: std::array::from_fn(|j| m.constrained & (1 << j) != 0),
        version: m.version,
        settled: m.settled != 0,
        settled_at: m.settled_at,
    })
}
