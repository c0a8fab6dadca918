//! The hand's shape (issue 19): calibrated offline from frames of other people's hands, the
//! model-mismatch test, and the tracker's online calibration. Hands are the shipped adult's
//! with other dimensions (`shape::apply`), rendered exactly through thesis4.

use handclay_carve::{CarveConfig, Carver, Octree, VoxelModel};
use handclay_config::hand::HandSpec;
use handclay_fit::fitter::Fitter;
use handclay_fit::shape::calibrate::{calibrate, CalibrationError, CalibrationOptions};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Lost, Method, Observation};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::{self, finger_bone, Shape, SCALE};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

fn thesis4() -> Vec<Camera> {
    let rig = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    handclay_geometry::camera::rig_cameras(&rig).unwrap()
}

/// A frame of `hand` seen through the rig: its voxel model and silhouettes.
struct Frame {
    voxels: VoxelModel,
    silhouettes: Silhouettes,
    truth: HandPose,
}

struct Rig {
    cams: Vec<Camera>,
    sim: SimRig,
    carver: Carver,
}

impl Rig {
    fn new(model: &HandModel) -> Self {
        let cams = thesis4();
        Rig {
            sim: SimRig::new(model, cams.clone(), 2),
            carver: Carver::new(&cams, CarveConfig::default()).unwrap(),
            cams,
        }
    }

    fn frame(&mut self, hand: &HandModel, pose: &HandPose) -> Option<Frame> {
        let mut masks = Vec::new();
        self.sim.render(hand, pose, &mut masks);
        if !fully_in_view(&masks, 2) {
            return None;
        }
        self.carver.set_silhouettes(&masks).unwrap();
        let mut octree = Octree::default();
        self.carver.carve_into(&mut octree).unwrap();
        let mut voxels = VoxelModel::default();
        voxels
            .update(octree, handclay_carve::DEFAULT_MAX_GRID_CELLS)
            .unwrap();
        Some(Frame {
            voxels,
            silhouettes: Silhouettes::new(&self.cams, &masks),
            truth: *pose,
        })
    }

    /// `n` random frames of `hand` (kinds in turn) from `seed`.
    fn random_frames(&mut self, hand: &HandModel, n: usize, seed: u64) -> Vec<Frame> {
        let sampler = PoseSampler::new(hand, Workspace::default());
        let kinds = [
            PoseKind::Mixed,
            PoseKind::Grasp,
            PoseKind::Small,
            PoseKind::Extreme,
        ];
        let mut rng = Rng::new(seed);
        let mut out = Vec::new();
        while out.len() < n {
            let Some(d) = sampler.draw(kinds[out.len() % kinds.len()], &mut rng) else {
                continue;
            };
            if let Some(f) = self.frame(hand, &d.pose) {
                out.push(f);
            }
        }
        out
    }
}

fn observations(frames: &[Frame]) -> (Vec<CarvedField<'_>>, Vec<&Silhouettes>) {
    (
        frames.iter().map(|f| CarvedField::new(&f.voxels)).collect(),
        frames.iter().map(|f| &f.silhouettes).collect(),
    )
}

/// Mean keypoint error between a pose of one hand and the true pose of another (mm).
fn error(est: &HandSpec, pose: &HandPose, truth: &HandSpec, true_pose: &HandPose) -> f64 {
    let a = shape::keypoints(est, &pose.dof);
    let b = shape::keypoints(truth, &true_pose.dof);
    a.iter().zip(&b).map(|(p, q)| (p - q).norm()).sum::<f64>() / a.len() as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Fits each frame from scratch with `model`; returns the median error against `truth`'s
/// hand and how many fits were trusted.
fn fit_all(model: &HandModel, frames: &[Frame], truth: &HandSpec) -> (f64, usize) {
    let fitter = Fitter::new(model, FitOptions::default()).unwrap();
    let mut errors = Vec::new();
    let mut trusted = 0;
    for f in frames {
        let field = CarvedField::new(&f.voxels);
        let r = fitter
            .fit_from_scratch(&Observation {
                field: &field,
                silhouettes: Some(&f.silhouettes),
            })
            .unwrap();
        errors.push(error(&model.spec, &r.pose, truth, &f.truth));
        trusted += r.lost.is_none() as usize;
    }
    (median(errors), trusted)
}

/// A 12 % smaller and a 10 % larger hand: from eight random frames the scale comes back
/// within 1 %, and other poses fitted from scratch with the calibrated hand are under 1 mm
/// (median) and trusted. Doing nothing — the shipped hand — they are 6–9 mm off and none is
/// trusted (measured by the test and printed).
#[test]
fn a_smaller_and_a_larger_hand_are_calibrated_from_eight_frames() {
    let shipped = HandModel::default_adult();
    for (scale, seed) in [(0.88, 19_01), (1.10, 19_02)] {
        let mut s = Shape::default();
        s.0[SCALE] = f64::ln(scale);
        let truth_spec = shape::apply(&shipped.spec, &s);
        let truth = shipped.with_spec(truth_spec.clone());
        let mut rig = Rig::new(&truth);
        let frames = rig.random_frames(&truth, 8, seed);
        let (fields, sils) = observations(&frames);
        let obs: Vec<Observation> = fields
            .iter()
            .zip(&sils)
            .map(|(f, s)| Observation {
                field: f,
                silhouettes: Some(s),
            })
            .collect();
        let cal = calibrate(&shipped, &obs, &CalibrationOptions::default()).unwrap();
        let got = shape::dimensions(&shipped.spec, &cal.spec)[SCALE];
        let others = rig.random_frames(&truth, 4, seed + 100);
        let calibrated = shipped.with_spec(cal.spec.clone());
        let (after, trusted_after) = fit_all(&calibrated, &others, &truth_spec);
        let (before, trusted_before) = fit_all(&shipped, &others, &truth_spec);
        eprintln!(
            "hand ×{scale}: calibrated scale {got:.4}; other poses from scratch: calibrated {after:.2} mm ({trusted_after}/4 trusted), the shipped hand {before:.2} mm ({trusted_before}/4 trusted)"
        );
        assert!((got / scale - 1.0).abs() < 0.01, "scale {got} for {scale}");
        assert!(after < 1.0, "calibrated median {after} mm");
        assert!(trusted_after >= 3, "{trusted_after} of 4 trusted");
        // Doing nothing is far worse, and never trusted.
        assert!(
            before > 4.0 && trusted_before == 0,
            "{before} mm, {trusted_before} trusted"
        );
    }
}

/// Frames of the open hand only (its fingers straight, the wrist anywhere): a finger's
/// length shows, the split between its phalanges does not — those parameters are named as
/// not constrained and keep the starting hand's proportion, never an invented value.
#[test]
fn straight_fingers_leave_the_phalanx_split_unconstrained() {
    let shipped = HandModel::default_adult();
    let mut s = Shape::default();
    s.0[SCALE] = f64::ln(0.95);
    // The true hand's middle phalanges are 8 % longer: the frames cannot tell.
    for f in 0..4 {
        s.0[finger_bone(f, 2)] = f64::ln(1.08);
    }
    let truth = shipped.with_spec(shape::apply(&shipped.spec, &s));
    let mut rig = Rig::new(&truth);
    let sampler = PoseSampler::new(&truth, Workspace::default());
    let mut rng = Rng::new(19_03);
    let mut frames = Vec::new();
    while frames.len() < 5 {
        let d = sampler.draw(PoseKind::Flat, &mut rng).unwrap();
        if let Some(f) = rig.frame(&truth, &d.pose) {
            frames.push(f);
        }
    }
    let (fields, sils) = observations(&frames);
    let obs: Vec<Observation> = fields
        .iter()
        .zip(&sils)
        .map(|(f, s)| Observation {
            field: f,
            silhouettes: Some(s),
        })
        .collect();
    let cal = calibrate(&shipped, &obs, &CalibrationOptions::default()).unwrap();
    let open: Vec<&str> = (0..31)
        .filter(|&j| !cal.constrained[j])
        .map(|j| shape::SHAPE_NAMES[j])
        .collect();
    eprintln!("not constrained by flat hands: {open:?}");
    for f in 0..4 {
        for k in [2, 3] {
            let j = finger_bone(f, k);
            assert!(!cal.constrained[j], "{} constrained", shape::SHAPE_NAMES[j]);
            // Kept: the start's proportion (its own factor 0).
            assert_eq!(cal.shape.0[j], 0.0, "{}", shape::SHAPE_NAMES[j]);
        }
    }
    // What flat hands do show: the scale and the palm's width.
    assert!(cal.constrained[SCALE] && cal.constrained[shape::PALM_WIDTH]);
    let got = shape::dimensions(&shipped.spec, &cal.spec)[SCALE];
    let want = shape::dimensions(&shipped.spec, &truth.spec)[SCALE];
    assert!((got / want - 1.0).abs() < 0.02, "scale {got} for {want}");
}

/// The model-mismatch test: a hand whose fingers are 12 % longer and palm 5 % narrower is
/// fitted from scratch within the silhouettes' agreement, 3–8 mm off — before the test
/// nearly all of those fits were trusted; now none is. The shipped hand's own fits pass it.
#[test]
fn the_shape_test_flags_a_wrong_hand_and_passes_the_right_one() {
    let shipped = HandModel::default_adult();
    let mut s = Shape::default();
    s.0[shape::PALM_WIDTH] = f64::ln(0.95);
    for f in 0..4 {
        for k in 1..4 {
            s.0[finger_bone(f, k)] = f64::ln(1.12);
        }
    }
    let long = shipped.with_spec(shape::apply(&shipped.spec, &s));
    let mut rig = Rig::new(&long);
    let frames = rig.random_frames(&long, 6, 19_04);
    let fitter = Fitter::new(&shipped, FitOptions::default()).unwrap();
    let (mut flagged_by_test, mut trusted_wrong) = (0, 0);
    for f in &frames {
        let field = CarvedField::new(&f.voxels);
        let r = fitter
            .fit_from_scratch(&Observation {
                field: &field,
                silhouettes: Some(&f.silhouettes),
            })
            .unwrap();
        let e = error(&shipped.spec, &r.pose, &long.spec, &f.truth);
        flagged_by_test += matches!(r.lost, Some(Lost::ModelMismatch { .. })) as usize;
        trusted_wrong += (r.lost.is_none() && e > 3.0) as usize;
        eprintln!(
            "long fingers: {e:.2} mm, shift {:?} mm, {:?}",
            r.shape.as_ref().map(|s| s.shift_mm),
            r.lost
        );
    }
    assert_eq!(trusted_wrong, 0, "fits over 3 mm off trusted");
    assert!(flagged_by_test >= 1, "the test flagged none");
    // The shipped hand itself: its fits pass the test.
    let mut rig = Rig::new(&shipped);
    let own = rig.random_frames(&shipped, 6, 19_05);
    let (e, trusted) = fit_all(&shipped, &own, &shipped.spec);
    assert!(
        e < 1.0 && trusted >= 5,
        "the shipped hand: {e} mm, {trusted}/6 trusted"
    );
}

/// Online: the tracker follows a 12 % smaller hand from its first frame (no start: it
/// searches, bootstraps the shape from that frame and refines it from keyframes), and after
/// the shape has been learnt it tracks under 1 mm, trusted. Doing nothing (the shipped hand,
/// no calibration) no frame of it is trusted.
#[test]
fn the_tracker_calibrates_a_smaller_hand_online() {
    let shipped = HandModel::default_adult();
    let mut s = Shape::default();
    s.0[SCALE] = f64::ln(0.88);
    let small_spec = shape::apply(&shipped.spec, &s);
    let small = shipped.with_spec(small_spec.clone());
    let mut rig = Rig::new(&small);
    let motion = Motion::manipulation(&small);
    let frames = motion.frames(3.0, 4.0);
    let mut tracker =
        Tracker::new(Fitter::new(&shipped, FitOptions::tracking(Method::Lm)).unwrap());
    assert!(tracker.calibrate_online());
    let mut plain = Tracker::new(Fitter::new(&shipped, FitOptions::tracking(Method::Lm)).unwrap());
    let (mut late_errors, mut late_trusted, mut late, mut plain_trusted) = (Vec::new(), 0, 0, 0);
    for (i, (truth, _)) in frames.iter().take(120).enumerate() {
        let Some(f) = rig.frame(&small, truth) else {
            continue;
        };
        let field = CarvedField::new(&f.voxels);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&f.silhouettes),
        };
        let r = tracker.step(&obs).unwrap();
        plain_trusted += plain.step(&obs).unwrap().lost.is_none() as usize;
        if i >= 60 {
            late += 1;
            late_trusted += r.lost.is_none() as usize;
            late_errors.push(error(
                &tracker.fitter.ctx.model.spec,
                &r.pose,
                &small_spec,
                truth,
            ));
        }
    }
    let cal = tracker.calibration.as_ref().unwrap();
    let got = shape::dimensions(&shipped.spec, &cal.spec())[SCALE];
    let e = median(late_errors);
    eprintln!(
        "online: scale {got:.4} (model version {}, {} keyframes, {} batches); frames 60–119: {e:.2} mm, {late_trusted}/{late} trusted; the shipped hand uncalibrated: {plain_trusted} trusted",
        cal.version, cal.keyframes(), cal.batches
    );
    assert!((got / 0.88 - 1.0).abs() < 0.01, "scale {got}");
    assert!(e < 1.0, "median {e} mm after the shape was learnt");
    assert!(
        late_trusted * 10 >= late * 9,
        "{late_trusted} of {late} trusted"
    );
    assert_eq!(
        plain_trusted, 0,
        "the uncalibrated shipped hand trusted on a smaller hand"
    );
}

/// No frames, or frames without silhouettes, are refused with a clear error.
#[test]
fn calibration_without_frames_or_silhouettes_is_an_error() {
    let shipped = HandModel::default_adult();
    let opts = CalibrationOptions::default();
    assert!(matches!(
        calibrate(&shipped, &[], &opts),
        Err(CalibrationError::NoFrames)
    ));
    let empty = VoxelModel::default();
    let field = CarvedField::new(&empty);
    let obs = [Observation {
        field: &field,
        silhouettes: None,
    }];
    let e = calibrate(&shipped, &obs, &opts).unwrap_err();
    assert!(matches!(e, CalibrationError::NoSilhouettes(0)), "{e}");
}
