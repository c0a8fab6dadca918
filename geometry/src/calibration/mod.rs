//! Camera calibration from images of a target: square fiducial markers (handclay's own 4×4-bit
//! dictionary, [`dictionary`]) printed on the faces of a rigid object whose geometry a target
//! file gives (config's `target`, e.g. the shipped 100 mm cube `box`). Per camera image the
//! markers are detected ([`detect`]), each marker's four corners matched by id to their 3-D
//! positions ([`target`]), and P found by normalised DLT refined on the reprojection error
//! ([`crate::camera::calibrate_dlt_normalised`]); [`render`] draws the target through a
//! simulated camera, which is how all of this is tested.
//!
//! Why markers and pure Rust: ids tell faces and corners apart with no ordering heuristics,
//! survive partial occlusion and several faces in one image. OpenCV's ArUco detector (through
//! the `opencv` crate against Debian's libopencv-dev) would be the alternative, but its bindgen
//! build adds many minutes and gigabytes to every CI build on two cores and a system
//! dependency to the geometry floor; a small detector here is a few hundred lines. Its limits
//! are listed in [`detect`]: no lens distortion, markers of ≥ ~24 px, one-cell quiet zones.

pub mod detect;
pub mod dictionary;
pub mod render;
pub mod target;

use crate::camera::{calibrate_dlt_normalised, reprojection_errors, CameraError, Correspondence};
use detect::Detection;
use nalgebra::Matrix3x4;
use target::Target;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibrationError {
    #[error("no marker of the target was found in the image")]
    NoMarkers,
    #[error(
        "only {markers} marker(s) of the target were found ({corners} corners): at least 2 \
         markers on faces that are not in one plane are needed"
    )]
    TooFewMarkers { markers: usize, corners: usize },
    #[error(
        "the {markers} markers found (ids {ids}) all lie on one plane (face '{face}'): DLT needs \
         non-coplanar points, so the camera must see two faces of the target"
    )]
    Coplanar {
        markers: usize,
        ids: String,
        face: String,
    },
    #[error("DLT failed: {0}")]
    Dlt(#[from] CameraError),
}

/// A camera calibrated from the markers it saw.
#[derive(Clone, Debug)]
pub struct CameraFit {
    /// P scaled so its third row gives depth in mm.
    pub p: Matrix3x4<f64>,
    /// Markers used (ids, ascending) and dropped as outliers.
    pub markers: Vec<u32>,
    pub rejected: Vec<u32>,
    /// Detected markers whose id the target does not have.
    pub unknown: Vec<u32>,
    /// Corners used, and their RMS and largest reprojection error (px).
    pub corners: usize,
    pub rms_px: f64,
    pub max_px: f64,
    /// Names of the faces the used markers lie on.
    pub faces: Vec<String>,
}

/// A marker's corners whose error exceeds this (px), and 5× the median, are dropped and the
/// camera refitted once per outlier (a marker read at a wrong id would spoil the fit).
const OUTLIER_PX: f64 = 2.0;

/// Calibrates one camera from the markers detected in its image.
pub fn fit_camera(
    target: &Target,
    detections: &[Detection],
) -> Result<CameraFit, CalibrationError> {
    if detections.is_empty() {
        return Err(CalibrationError::NoMarkers);
    }
    let unknown: Vec<u32> = detections
        .iter()
        .filter(|d| target.marker(d.id).is_none())
        .map(|d| d.id)
        .collect();
    let mut used: Vec<&Detection> = detections
        .iter()
        .filter(|d| target.marker(d.id).is_some())
        .collect();
    let mut rejected = Vec::new();
    loop {
        let corr = correspondences(target, &used);
        check_spread(target, &used)?;
        let (p, _) = calibrate_dlt_normalised(&corr)?;
        let err = reprojection_errors(&p, &corr);
        // Per marker: its worst corner.
        let worst: Vec<f64> = err
            .chunks_exact(4)
            .map(|c| c.iter().copied().fold(0.0, f64::max))
            .collect();
        let mut sorted = err.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let (wi, wv) = worst
            .iter()
            .copied()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, 0.0));
        if wv > OUTLIER_PX.max(5.0 * median) && used.len() > 2 {
            rejected.push(used[wi].id);
            used.remove(wi);
            continue;
        }
        let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
        let mut faces: Vec<String> = Vec::new();
        for d in &used {
            if let Some(m) = target.marker(d.id) {
                let name = &target.faces[m.face].name;
                if !faces.contains(name) {
                    faces.push(name.clone());
                }
            }
        }
        return Ok(CameraFit {
            p,
            markers: used.iter().map(|d| d.id).collect(),
            rejected,
            unknown,
            corners: corr.len(),
            rms_px: rms,
            max_px: err.iter().copied().fold(0.0, f64::max),
            faces,
        });
    }
}

/// The detected corners paired with the target's 3-D corners.
pub fn correspondences(target: &Target, detections: &[&Detection]) -> Vec<Correspondence> {
    let mut out = Vec::new();
    for d in detections {
        if let Some(m) = target.marker(d.id) {
            for k in 0..4 {
                out.push(Correspondence {
                    world: m.corners[k],
                    pixel: d.corners[k],
                });
            }
        }
    }
    out
}

/// Refuses marker sets that cannot determine P, naming why: too few, or all on one plane.
fn check_spread(target: &Target, used: &[&Detection]) -> Result<(), CalibrationError> {
    let markers: Vec<&target::TargetMarker> =
        used.iter().filter_map(|d| target.marker(d.id)).collect();
    if markers.len() < 2 {
        return Err(CalibrationError::TooFewMarkers {
            markers: markers.len(),
            corners: 4 * markers.len(),
        });
    }
    let f0 = &target.faces[markers[0].face];
    let scale = markers
        .iter()
        .flat_map(|m| m.corners.iter())
        .map(|c| c.norm())
        .fold(1.0, f64::max);
    let planar = markers.iter().all(|m| {
        m.corners
            .iter()
            .all(|c| (c - f0.origin).dot(&f0.normal).abs() < 1e-6 * scale)
    });
    if planar {
        let ids: Vec<String> = markers.iter().map(|m| m.id.to_string()).collect();
        return Err(CalibrationError::Coplanar {
            markers: markers.len(),
            ids: ids.join(", "),
            face: f0.name.clone(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests;
