//! Fitting through the real chain (simulated rig → carving → distance field → fit), with the
//! bounds we reach written down, plus tracking and degenerate input.

use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Observation};
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::sim::SimRig;

/// Mean per-keypoint error bound on each thesis pose, 4 cameras, level 8, from the open hand.
/// What `handclay eval poses` reaches is 0.5–3.0 mm (Pose-B worst: one finger settles wrong); see the README.
const POSE_BOUND_MM: f64 = 3.5;
/// Pose-A and Pose-E, as written, turn the index and middle fingers into each other (index
/// adducted 8°, middle abducted 15° from touching fingers): the silhouettes of two fingers passing
/// through each other cannot say which is which, so these are held to a looser bound.
const CROSSED_BOUND_MM: f64 = 8.0;

struct Bench<'m> {
    model: &'m HandModel,
    cams: Vec<Camera>,
    sim: SimRig,
    carver: Carver,
    masks: Vec<Mask>,
}

impl<'m> Bench<'m> {
    fn new(model: &'m HandModel, rig: &str, level: u8) -> Self {
        let cams = rig_cameras(&RigFile::load_or_named(rig).unwrap()).unwrap();
        let sim = SimRig::new(model, cams.clone(), 2);
        let carver = Carver::new(
            &cams,
            CarveConfig {
                level,
                ..CarveConfig::default()
            },
        )
        .unwrap();
        Bench {
            model,
            cams,
            sim,
            carver,
            masks: Vec::new(),
        }
    }

    fn voxels(&mut self, truth: &HandPose) -> VoxelModel {
        self.sim.render(self.model, truth, &mut self.masks);
        self.voxels_of_masks()
    }

    fn voxels_of_masks(&mut self) -> VoxelModel {
        let octree = self.carver.carve(&self.masks).unwrap();
        let mut v = VoxelModel::new(octree).unwrap();
        v.build_field(16);
        v
    }

    fn fit(&self, fitter: &Fitter, v: &VoxelModel, start: &HandPose) -> FitResult {
        let field = CarvedField::new(v);
        let sil = Silhouettes::new(&self.cams, &self.masks);
        fitter
            .fit(
                &Observation {
                    field: &field,
                    silhouettes: Some(&sil),
                },
                start,
            )
            .unwrap()
    }
}

fn mean_error(model: &HandModel, a: &HandPose, b: &HandPose) -> f64 {
    let ka = model.skeleton.pose(&a.dof).keypoints;
    let kb = model.skeleton.pose(&b.dof).keypoints;
    ka.iter()
        .zip(kb.iter())
        .map(|(p, q)| (p - q).norm())
        .sum::<f64>()
        / ka.len() as f64
}

#[test]
fn thesis_poses_are_recovered_from_the_open_hand() {
    let model = HandModel::default_adult();
    let mut b = Bench::new(&model, "thesis4", 8);
    let fitter = Fitter::new(
        &model,
        FitOptions {
            multistart: true,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let start = model.flat_pose();
    let mut errs = Vec::new();
    for e in &PoseFile::thesis().pose {
        let truth = HandPose::from_entry(&model.spec, e, true);
        let v = b.voxels(&truth);
        let r = b.fit(&fitter, &v, &start);
        let err = mean_error(&model, &r.pose, &truth);
        println!(
            "{}: mean joint error {err:.2} mm, {} iterations, lost {:?}",
            e.name, r.iterations, r.lost
        );
        let crossed = e.name == "Pose-A" || e.name == "Pose-E";
        let bound = if crossed {
            CROSSED_BOUND_MM
        } else {
            POSE_BOUND_MM
        };
        assert!(err < bound, "{}: {err:.2} mm", e.name);
        if !crossed {
            assert!(r.lost.is_none(), "{}: {:?}", e.name, r.lost);
            errs.push(err);
        }
        // The fit is never worse than the start it was given.
        assert!(err < mean_error(&model, &start, &truth) + 0.5, "{}", e.name);
    }
    errs.sort_by(|a, c| a.total_cmp(c));
    assert!(
        errs[errs.len() / 2] < 2.0,
        "median {:.2} mm",
        errs[errs.len() / 2]
    );
}

#[test]
fn thesis_method_runs_and_is_judged() {
    let model = HandModel::default_adult();
    let mut b = Bench::new(&model, "thesis4", 7);
    let opts = FitOptions {
        method: handclay_fit::Method::Thesis,
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, opts).unwrap();
    let truth = HandPose::from_entry(&model.spec, PoseFile::thesis().get("Pose-C").unwrap(), true);
    let v = b.voxels(&truth);
    let r = b.fit(&fitter, &v, &model.flat_pose());
    assert!(r.pose.dof.iter().all(|v| v.is_finite()));
    assert!(r.iterations > 0);
    r.pose.check(&model.ranges).unwrap();
    // It moved, and every value it reports is a number. (How well it does is measured, not
    // asserted: `handclay eval poses --method thesis`, README.)
    assert!((0..25).any(|d| (r.pose.dof[d] - model.flat_pose().dof[d]).abs() > 0.5));
    assert!(r.outside_fraction.is_finite() && r.cost.is_finite());
}

#[test]
fn tracking_follows_a_short_motion() {
    let model = HandModel::default_adult();
    let mut b = Bench::new(&model, "poly12", 8);
    let frames = Motion::manipulation(&model).frames(15.0, 4.0);
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let mut tracker = Tracker::new(fitter);
    tracker.seed(frames[0].0);
    let mut errs = Vec::new();
    for (truth, _) in frames.iter().take(6) {
        let v = b.voxels(truth);
        let field = CarvedField::new(&v);
        let sil = Silhouettes::new(&b.cams, &b.masks);
        let r = tracker
            .step(&Observation {
                field: &field,
                silhouettes: Some(&sil),
            })
            .unwrap();
        errs.push(mean_error(&model, &r.pose, truth));
        assert!(r.lost.is_none(), "frame {}: {:?}", errs.len() - 1, r.lost);
    }
    println!("tracking errors {errs:?}");
    // Bound reached on this opening (grasp) segment with 12 cameras: see `handclay eval track`.
    assert!(errs.iter().all(|&e| e < 6.0), "{errs:?}");
}

#[test]
fn degenerate_input_is_lost_not_garbage() {
    let model = HandModel::default_adult();
    let mut b = Bench::new(&model, "thesis4", 7);
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let start = model.flat_pose();
    // Empty silhouettes: an empty model, reported as lost.
    b.masks = b
        .cams
        .iter()
        .map(|c| Mask::new(c.width, c.height))
        .collect();
    let v = b.voxels_of_masks();
    let r = b.fit(&fitter, &v, &start);
    assert_eq!(r.lost, Some(Lost::EmptyModel));
    // Full silhouettes: a huge blob, nothing like a hand; the fit must not claim success.
    for m in &mut b.masks {
        m.data.iter_mut().for_each(|p| *p = 255);
    }
    let v = b.voxels_of_masks();
    let r = b.fit(&fitter, &v, &start);
    assert!(r.pose.dof.iter().all(|x| x.is_finite()));
    assert!(r.lost.is_some(), "a full-image blob was fitted as a hand");
    // A hand partly outside the root cube (wrist 230 mm along x: fingers leave the cube).
    let mut far = start;
    far.dof[28] = 150.0;
    let v = b.voxels(&far);
    let r = b.fit(&fitter, &v, &start);
    assert!(r.pose.dof.iter().all(|x| x.is_finite()));
    assert!(
        r.lost.is_some(),
        "the start is far from a cut-off hand: {r:?}"
    );
    // A non-finite start is an error, not a panic.
    let mut nan = start;
    nan.dof[3] = f64::NAN;
    let field = CarvedField::new(&v);
    assert!(fitter
        .fit(
            &Observation {
                field: &field,
                silhouettes: None
            },
            &nan
        )
        .is_err());
    // Tracking with no hand in view stays lost and keeps no pose.
    let mut tracker = Tracker::new(Fitter::new(&model, FitOptions::default()).unwrap());
    b.masks = b
        .cams
        .iter()
        .map(|c| Mask::new(c.width, c.height))
        .collect();
    let v = b.voxels_of_masks();
    let field = CarvedField::new(&v);
    let r = tracker
        .step(&Observation {
            field: &field,
            silhouettes: None,
        })
        .unwrap();
    assert!(r.lost.is_some());
    assert!(tracker.last.is_none());
}
