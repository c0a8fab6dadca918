//! Offline calibration from frames that show a forearm (every real camera does): the arm cut
//! off each frame at its hand's wrist, the calibration run, and run again on frames cut at the
//! wrists it found. `handclay hand calibrate` and `eval random --hands K --calibrate N
//! --forearm B` both call it.
//!
//! The first cut lies at the wrist of the pose the offline fit finds with the start hand
//! ([`crate::forearm::fit_cutting_arm`]); a start hand of another size places that wrist off
//! along the arm, and what the cut keeps of the arm is read as hand. Two things keep the arm
//! out of the shape:
//! - the cut lies [`CUT_INTO_PALM_MM`] into the palm, so that a wrist placed a few millimetres
//!   up the arm keeps none of it (what it takes of the palm is only unknown);
//! - where the palm ends is then where it is cut: its length is held at the start hand's
//!   proportion and named unconstrained (`CalibrationOptions::held`).
//!
//! Measured on Pose-A…H of the shipped hand and of one 12 % smaller, an arm bent 12°
//! (scale / palm width / palm thickness): one cut at the hull's guess of the wrist, the palm
//! free,
//! gave 1.095 / 85.9 / 23.8 and 1.596 / 47.6 / 56.8 (truth 0.88 / 70.4 / 21.1); the cut at
//! the wrist, recut, palm held, 1.001 / 80.4 / 25.0 and 0.901 / 71.3 / 23.6; 4 mm into the
//! palm 1.001 / 80.1 / 23.9 and 0.883 / 69.9 / 21.3 (2 and 6 mm were worse on one hand each).
//! Not tuned to: a 10 % larger hand, its arm bent 20°, 1.048 (its calibration without the arm
//! 1.109; the truth 1.10) — fits of it 3.2–3.9 mm off with the file, 6.1–6.4 with the shipped
//! hand, 1.2–1.9 with the file calibrated without the arm. Each recut moves the scale only part
//! of the way (the cuts still move 1–6 mm after three), and where the palm's end is unknown the
//! scale leans on the prior: the arm as a part of the model would do better (issue 20).

use super::calibrate::{calibrate, Calibration, CalibrationError, CalibrationOptions};
use crate::fitter::Fitter;
use crate::forearm::{carve_voxels, fit_cutting_arm, voxels_of, ArmFitError, Pass};
use crate::silhouette::Silhouettes;
use crate::voxels::CarvedField;
use crate::{FitError, Observation};
use handclay_carve::forearm::{cut, may_show_arm, Cut, WristPlane};
use handclay_carve::{CarveError, Carver, Octree, VoxelModel};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::shape::PALM_LENGTH;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;

/// How far into the palm (from its proximal end, mm) a calibration cuts a seen arm.
pub const CUT_INTO_PALM_MM: f64 = 4.0;

/// The same for the online calibration's keyframes (`recut_into_palm`): their poses are
/// tracked with a model near the hand, and every millimetre of palm left unknown lets the
/// batches trade length for width. In the rig with an arm bent 10° (`[capture]
/// forearm_bend_deg = 10`, 14 s of the default motion), the shipped hand settled at scale
/// 0.995 / 0.985–0.989 / 0.946 / 0.947 cut 2 / 4 / 8 / 12 mm in (palm width 80.0 / 80.2–80.6 /
/// 82.3 / 82.9 mm, truth 80), a 12 % smaller hand at 0.868 / 0.839 / 0.818 cut 4 / 8 / 12
/// (truth 0.88); at 2 (bootstrapped at 8), 0.866–0.874 over 20–24 s.
pub const KEYFRAME_CUT_INTO_PALM_MM: f64 = 2.0;

/// …and for a shape bootstrapped from a search's frame: its pose was found with a model of
/// another size, whose wrist lies some millimetres up the arm (a 12 % smaller hand cut 2 mm
/// in was never bootstrapped in 14 s; at 4, 8 and 12 mm it was). The keyframes' batches
/// then correct what the deep cut leaves open.
pub const BOOTSTRAP_CUT_INTO_PALM_MM: f64 = 8.0;

/// The calibration runs again on frames cut at the wrists the one before found, at most this
/// many times, until no frame's cut moves by more than `RECUT_SETTLED_MM`.
pub const RECUT_ROUNDS: usize = 3;
pub const RECUT_SETTLED_MM: f64 = 1.0;

#[derive(Debug, thiserror::Error)]
pub enum ArmedCalibrationError {
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error(transparent)]
    Arm(#[from] ArmFitError),
    #[error("carving the cut views: {0}")]
    Carve(#[from] CarveError),
}

/// One frame: its silhouettes (one per camera) and their voxel model, its field built.
pub struct FrameViews {
    pub masks: Vec<Mask>,
    pub whole: VoxelModel,
}

impl FrameViews {
    /// Carves `masks` with `carver` (set up for the frame's cameras).
    pub fn carve(carver: &mut Carver, masks: Vec<Mask>) -> Result<Self, CarveError> {
        let whole = carve_voxels(carver, &masks)?;
        Ok(FrameViews { masks, whole })
    }
}

/// A calibration and what was cut.
pub struct ArmedCalibration {
    pub calibration: Calibration,
    /// Frames whose forearm was cut off, and the calibrations run again on recut frames.
    pub armed_frames: usize,
    pub recuts: usize,
}

/// Calibrates from `views` starting from `model`, a seen forearm cut off each frame (see the
/// module's doc). Frames that show no arm are used as they are, and with none the result is
/// `calibrate`'s on the whole views.
pub fn calibrate_cutting_arms(
    model: &HandModel,
    cams: &[Camera],
    views: &[FrameViews],
    opts: &CalibrationOptions,
) -> Result<ArmedCalibration, ArmedCalibrationError> {
    let searcher = Fitter::new(model, opts.fit.clone())?;
    let mut planes = Vec::with_capacity(views.len());
    for v in views {
        if !may_show_arm(cams, &v.masks) {
            planes.push(None);
            continue;
        }
        let c = fit_cutting_arm(
            model,
            cams,
            &v.masks,
            &v.whole,
            None,
            |obs, pass| match pass {
                Pass::First => searcher.fit_from_scratch(obs),
                Pass::From(p) => searcher.fit(obs, p),
            },
        )?;
        planes.push(
            c.arm
                .and_then(|_| WristPlane::of_pose(model, &c.fit.pose, -CUT_INTO_PALM_MM)),
        );
    }
    let armed_frames = planes.iter().filter(|p| p.is_some()).count();
    let mut opts = opts.clone();
    if armed_frames > 0 {
        opts.held[PALM_LENGTH] = true;
    }
    let mut calibration = calibrate_cut(model, cams, views, &planes, &opts)?;
    let mut recuts = 0;
    while recuts < RECUT_ROUNDS && armed_frames > 0 {
        let hand = model.with_spec(calibration.spec.clone());
        let next: Vec<Option<WristPlane>> = planes
            .iter()
            .zip(&calibration.frames)
            .map(|(p, f)| p.and_then(|_| WristPlane::of_pose(&hand, &f.pose, -CUT_INTO_PALM_MM)))
            .collect();
        let moved = planes
            .iter()
            .zip(&next)
            .filter_map(|(a, b)| Some((a.as_ref()?.point - b.as_ref()?.point).norm()))
            .fold(0.0, f64::max);
        if moved < RECUT_SETTLED_MM {
            break;
        }
        planes = next;
        let again = CalibrationOptions {
            start_shape: calibration.shape,
            ..opts.clone()
        };
        calibration = calibrate_cut(model, cams, views, &planes, &again)?;
        recuts += 1;
    }
    Ok(ArmedCalibration {
        calibration,
        armed_frames,
        recuts,
    })
}

/// A frame's whole views (`masks`, carved as `octree`) cut `mm` into the palm of `pose` on
/// `model`; None when the pose places no plane. The online calibration learns from armed
/// frames cut so (`shape::online`): the rig's carve cuts at the hand's proximal end, from a
/// pose extrapolated from earlier frames, and what a wrist placed a little up the arm keeps of
/// it would be read as hand. (Growing the cut's unknown region in the image by 4 mm instead
/// made the shipped hand 2.5 % shorter and 2 % wider: it also eats the outline where the hand
/// is seen over the arm.)
pub fn cut_into_palm(
    model: &HandModel,
    octree: &Octree,
    cams: &[Camera],
    masks: &[Mask],
    pose: &HandPose,
    mm: f64,
) -> Option<Cut> {
    let plane = WristPlane::of_pose(model, pose, -mm)?;
    Some(cut(octree, cams, &plane, masks))
}

/// `sil`, a keyframe whose forearm was cut off, cut again [`KEYFRAME_CUT_INTO_PALM_MM`] into
/// the palm ([`cut_into_palm`]): its whole views (the unknown pixels included) carved with
/// `carver`, set up for `cams` (the frame's cameras, in its views' order).
pub fn recut_into_palm(
    model: &HandModel,
    carver: &mut Carver,
    cams: &[Camera],
    sil: &Silhouettes,
    pose: &HandPose,
) -> Result<Option<Silhouettes>, CarveError> {
    let masks: Vec<Mask> = sil.views.iter().map(|v| v.whole_mask()).collect();
    carver.set_silhouettes(&masks)?;
    let mut octree = Octree::default();
    carver.carve_into(&mut octree)?;
    Ok(cut_into_palm(
        model,
        &octree,
        cams,
        &masks,
        pose,
        KEYFRAME_CUT_INTO_PALM_MM,
    )
    .map(|c| Silhouettes::with_unknown(cams, &masks, &c.known)))
}

/// One calibration on the frames, each cut at its plane (None: as it is).
fn calibrate_cut(
    model: &HandModel,
    cams: &[Camera],
    views: &[FrameViews],
    planes: &[Option<WristPlane>],
    opts: &CalibrationOptions,
) -> Result<Calibration, ArmedCalibrationError> {
    let mut voxels = Vec::with_capacity(views.len());
    let mut sils = Vec::with_capacity(views.len());
    for (v, plane) in views.iter().zip(planes) {
        match plane {
            Some(plane) => {
                let c = cut(&v.whole.octree, cams, plane, &v.masks);
                voxels.push(voxels_of(
                    c.clipped.unwrap_or_else(|| v.whole.octree.clone()),
                )?);
                sils.push(Silhouettes::with_unknown(cams, &v.masks, &c.known));
            }
            None => {
                voxels.push(v.whole.clone());
                sils.push(Silhouettes::new(cams, &v.masks));
            }
        }
    }
    let fields: Vec<CarvedField> = voxels.iter().map(CarvedField::new).collect();
    let obs: Vec<Observation> = fields
        .iter()
        .zip(&sils)
        .map(|(f, s)| Observation {
            field: f,
            silhouettes: Some(s),
        })
        .collect();
    Ok(calibrate(model, &obs, opts)?)
}
