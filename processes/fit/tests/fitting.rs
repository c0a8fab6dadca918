//! Fitting through the real chain — simulated rig → silhouettes and carving → fit — on poses
//! drawn at random (a fixed seed, so the same poses every run), the wrist anywhere in the
//! workspace. Every accuracy bound states beside it the error of doing nothing (the start the
//! fit was given, or the flat hand at home) and what `handclay eval random` measures.

use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Method, Observation};
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::{finger_dof, HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

const SEED: u64 = 2026_1214;

struct Bench<'m> {
    model: &'m HandModel,
    cams: Vec<Camera>,
    sim: SimRig,
    carver: Carver,
    masks: Vec<Mask>,
    sampler: PoseSampler<'m>,
}

impl<'m> Bench<'m> {
    fn new(model: &'m HandModel, rig: &RigFile, level: u8) -> Self {
        let cams = rig_cameras(rig).unwrap();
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
            sampler: PoseSampler::new(model, Workspace::default()),
        }
    }

    fn named(model: &'m HandModel, rig: &str, level: u8) -> Self {
        Self::new(model, &RigFile::load_or_named(rig).unwrap(), level)
    }

    /// A pose of `kind` wholly in every view (item `i` of the seed's stream).
    fn draw(&mut self, kind: PoseKind, i: u64) -> HandPose {
        let mut rng = Rng::fork(SEED, (kind as u64) << 32 | i);
        loop {
            let p = self.sampler.draw(kind, &mut rng).unwrap().pose;
            self.sim.render(self.model, &p, &mut self.masks);
            if fully_in_view(&self.masks, 2) {
                return p;
            }
        }
    }

    fn voxels(&mut self) -> VoxelModel {
        let octree = self.carver.carve(&self.masks).unwrap();
        let mut v = VoxelModel::new(octree).unwrap();
        v.build_field(16);
        v
    }

    /// Renders `truth` (and optionally corrupts the silhouettes), then runs `f` on it.
    fn observe<T>(&mut self, truth: &HandPose, f: impl FnOnce(&Observation) -> T) -> T {
        self.sim.render(self.model, truth, &mut self.masks);
        self.observe_masks(f)
    }

    fn observe_masks<T>(&mut self, f: impl FnOnce(&Observation) -> T) -> T {
        let v = self.voxels();
        let field = CarvedField::new(&v);
        let sil = Silhouettes::new(&self.cams, &self.masks);
        f(&Observation {
            field: &field,
            silhouettes: Some(&sil),
        })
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// No start at all: two poses of every kind, anywhere in the workspace, 4 cameras, level 8.
/// Doing nothing (the flat hand at home) is 40–100 mm off; `eval random` measures a median of
/// ~0.4 mm and p90 under 2 mm on thesis4 (README). Bound: median 1 mm, every trusted fit under
/// 3 mm, at most one of the eight flagged.
#[test]
fn random_poses_are_found_with_no_start() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let flat = model.flat_pose();
    let (mut errs, mut flagged) = (Vec::new(), 0);
    for kind in PoseKind::DEFAULT {
        for i in 0..2 {
            let truth = b.draw(kind, i);
            let r = b.observe(&truth, |obs| fitter.fit_from_scratch(obs).unwrap());
            let e = mean_error(&model, &r.pose, &truth);
            let nothing = mean_error(&model, &flat, &truth);
            println!(
                "{kind:?} {i}: {e:.2} mm (doing nothing: {nothing:.1} mm), {:?}",
                r.lost
            );
            if r.lost.is_some() {
                flagged += 1;
            } else {
                assert!(e < 3.0, "{kind:?} {i}: trusted but {e:.2} mm off");
            }
            errs.push(e);
        }
    }
    let m = median(errs);
    assert!(m < 1.0, "median {m:.2} mm");
    assert!(flagged <= 1, "{flagged} of 8 flagged");
}

/// From the true pose the fit stays put on rigs of well-spread cameras: the objective's minimum
/// is the truth, however fat the visual hull. Measured: 0.1–0.3 mm (`eval random --start
/// truth`); the voxel objective of the previous fit drifted 1–3 mm on thesis4 (`--method
/// lm-voxels`). Bound: 0.5 mm each.
#[test]
fn the_objective_is_minimal_at_the_truth() {
    let model = HandModel::default_adult();
    let exact_only = FitOptions {
        coarse_iterations: 0,
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, exact_only).unwrap();
    let random8 = handclay_geometry::rigs::random_hemisphere(8, 25.0, &mut Rng::new(SEED));
    for (label, rig) in [
        ("poly12", RigFile::load_or_named("poly12").unwrap()),
        ("random 8", random8),
    ] {
        let mut b = Bench::new(&model, &rig, 8);
        for (k, kind) in [PoseKind::Mixed, PoseKind::Grasp].iter().enumerate() {
            let truth = b.draw(*kind, 10 + k as u64);
            let r = b.observe(&truth, |obs| fitter.fit(obs, &truth).unwrap());
            let e = mean_error(&model, &r.pose, &truth);
            println!("{label} {kind:?}: moved {e:.3} mm");
            assert!(e <= 0.5, "{label} {kind:?}: moved {e:.3} mm from the truth");
            assert!(r.lost.is_none(), "{label}: the truth judged {:?}", r.lost);
        }
    }
}

/// The thesis's protocol (§3.4.3): from the open hand at home. Pose-C and Pose-H are reached
/// (measured 0.34 and 0.35 mm; the open hand is 6.6 and 21 mm off); Pose-A as written turns
/// the index and middle fingers through each other, which the collision term will not do: its
/// fit disagrees with the silhouettes and says so.
#[test]
fn thesis_poses_from_the_open_hand() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let fitter = Fitter::new(
        &model,
        FitOptions {
            multistart: true,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let flat = model.flat_pose();
    let file = PoseFile::thesis();
    for name in ["Pose-C", "Pose-H"] {
        let truth = HandPose::from_entry(&model.spec, file.get(name).unwrap(), true);
        let r = b.observe(&truth, |obs| fitter.fit(obs, &flat).unwrap());
        let (e, nothing) = (
            mean_error(&model, &r.pose, &truth),
            mean_error(&model, &flat, &truth),
        );
        println!("{name}: {e:.2} mm (open hand {nothing:.2} mm)");
        assert!(e < 1.0 && e < nothing / 4.0, "{name}: {e:.2} mm");
        assert!(r.lost.is_none(), "{name}: {:?}", r.lost);
    }
    let a = HandPose::from_entry(&model.spec, file.get("Pose-A").unwrap(), true);
    let sk = model.skeleton.pose(&a.dof);
    assert!(
        fitter.ctx.volume.max_penetration(&sk) > 0.0,
        "Pose-A crosses two fingers"
    );
    let r = b.observe(&a, |obs| fitter.fit(obs, &flat).unwrap());
    assert!(
        matches!(r.lost, Some(Lost::Mismatch { .. })),
        "{:?}",
        r.lost
    );
}

#[test]
fn thesis_method_runs_and_is_judged() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 7);
    let opts = FitOptions {
        method: Method::Thesis,
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, opts).unwrap();
    let truth = HandPose::from_entry(&model.spec, PoseFile::thesis().get("Pose-C").unwrap(), true);
    let r = b.observe(&truth, |obs| fitter.fit(obs, &model.flat_pose()).unwrap());
    assert!(r.pose.dof.iter().all(|v| v.is_finite()));
    assert!(r.iterations > 0);
    r.pose.check(&model.ranges).unwrap();
    // It moved, and every value it reports is a number. (How well it does is measured, not
    // asserted: `handclay eval poses --method thesis`, README.)
    assert!((0..25).any(|d| (r.pose.dof[d] - model.flat_pose().dof[d]).abs() > 0.5));
    assert!(r.outside_fraction.is_finite() && r.cost.is_finite());
}

/// Frames of a random motion (keyframes of `kinds` from the seed), each in view.
fn random_motion(b: &mut Bench, kinds: &[PoseKind], step: f64) -> Vec<HandPose> {
    let keys: Vec<HandPose> = kinds
        .iter()
        .enumerate()
        .map(|(i, k)| b.draw(*k, 100 + i as u64))
        .collect();
    let m = Motion {
        names: vec![String::new(); keys.len()],
        keys,
    };
    m.frames(step, step / 4.0)
        .into_iter()
        .map(|(p, _)| p)
        .collect()
}

/// A random motion at 15° per frame, the wrist moving through the workspace: nothing lost.
/// Measured (`eval track --random`): median 0.4–0.5 mm. Holding the first pose instead is
/// tens of mm off. Bound: median 1 mm, worst 3 mm, no lost frame.
#[test]
fn tracking_a_random_motion_loses_nothing() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let frames = random_motion(
        &mut b,
        &[PoseKind::Mixed, PoseKind::Grasp, PoseKind::Small],
        15.0,
    );
    let mut tracker = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
    tracker.seed(frames[0]);
    let (mut errs, mut held) = (Vec::new(), Vec::new());
    for truth in &frames {
        let r = b.observe(truth, |obs| tracker.step(obs).unwrap());
        assert!(r.lost.is_none(), "frame {}: {:?}", errs.len(), r.lost);
        errs.push(mean_error(&model, &r.pose, truth));
        held.push(mean_error(&model, &frames[0], truth));
    }
    let (m, worst) = (
        median(errs.clone()),
        errs.iter().cloned().fold(0.0, f64::max),
    );
    println!(
        "{} frames: median {m:.2} mm, worst {worst:.2} mm (holding the first: median {:.1} mm)",
        frames.len(),
        median(held.clone())
    );
    assert!(m < 1.0 && worst < 3.0, "median {m:.2}, worst {worst:.2} mm");
    assert!(
        median(held) > 10.0 * m,
        "the motion is too small to test anything"
    );
}

/// A tracker holding a wrong pose (another random pose) finds the hand within three frames and
/// keeps it.
#[test]
fn a_loss_is_recovered_within_three_frames() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let frames = random_motion(&mut b, &[PoseKind::Small, PoseKind::Extreme], 15.0);
    let wrong = b.draw(PoseKind::Grasp, 999);
    let mut tracker = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
    tracker.seed(wrong);
    let mut found = None;
    for (i, truth) in frames.iter().take(12).enumerate() {
        let r = b.observe(truth, |obs| tracker.step(obs).unwrap());
        let e = mean_error(&model, &r.pose, truth);
        if r.lost.is_none() && found.is_none() {
            assert!(e < 3.0, "frame {i}: trusted but {e:.2} mm off");
            found = Some(i);
        }
        if found.is_some() {
            assert!(
                r.lost.is_none() && e < 3.0,
                "frame {i}: {:?}, {e:.2} mm",
                r.lost
            );
        }
    }
    let f = found.expect("never recovered");
    assert!(f < 3, "recovered only at frame {f}");
}

/// The judge on wrong poses given as they are (no fitting): the truth is trusted, and a finger
/// bent 40° more, the wrist moved 10 mm or turned 10°, two fingers' angles swapped are all
/// flagged.
#[test]
fn confidence_flags_deliberately_wrong_fits() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let judge_only = Fitter::new(
        &model,
        FitOptions {
            coarse_iterations: 0,
            fine_iterations: 0,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let truth = b.draw(PoseKind::Mixed, 7);
    let mut wrong: Vec<(&str, HandPose)> = Vec::new();
    let mut p = truth;
    p.dof[finger_dof(1, 2)] = (p.dof[finger_dof(1, 2)] + 40.0).min(90.0);
    if (p.dof[finger_dof(1, 2)] - truth.dof[finger_dof(1, 2)]).abs() < 30.0 {
        p.dof[finger_dof(1, 2)] = truth.dof[finger_dof(1, 2)] - 40.0;
    }
    wrong.push(("middle finger bent 40° more", p));
    let mut p = truth;
    p.dof[29] += 10.0;
    wrong.push(("wrist moved 10 mm", p));
    let mut p = truth;
    p.dof[27] += 10.0;
    wrong.push(("wrist turned 10°", p));
    let mut p = truth;
    for k in 1..4 {
        p.dof.swap(finger_dof(0, k), finger_dof(3, k));
    }
    wrong.push(("index and little swapped", p));
    let r = b.observe(&truth, |obs| judge_only.fit(obs, &truth).unwrap());
    assert!(r.lost.is_none(), "the truth flagged: {:?}", r.lost);
    assert!(r.observed.iter().all(|&o| o), "{:?}", r.observed);
    for (what, p) in wrong {
        let e = mean_error(&model, &p, &truth);
        let r: FitResult = b.observe(&truth, |obs| judge_only.fit(obs, &p).unwrap());
        println!("{what}: {e:.1} mm off, {:?}", r.lost);
        assert!(
            matches!(r.lost, Some(Lost::Mismatch { .. })),
            "{what} ({e:.1} mm) trusted"
        );
    }
}

/// Seen from above alone, a finger curled under the palm lies inside the palm's silhouette: no
/// silhouette can say where it is, and it is marked unobserved; the straight fingers are seen.
/// The front camera (facing the fingertips) sees the curled finger's knuckles.
#[test]
fn fingers_no_camera_sees_are_marked_unobserved() {
    let model = HandModel::default_adult();
    let judge_only = Fitter::new(
        &model,
        FitOptions {
            coarse_iterations: 0,
            fine_iterations: 0,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let all = RigFile::load_or_named("thesis4").unwrap();
    let mut truth = model.flat_pose();
    truth.dof[finger_dof(1, 2)] = 90.0;
    truth.dof[finger_dof(1, 3)] = 110.0;
    truth.couple_dip();
    for (cam, expect) in [("top", [true, false, true, true]), ("front", [true; 4])] {
        let rig = RigFile {
            name: cam.into(),
            description: None,
            camera: all
                .camera
                .iter()
                .filter(|c| c.name == cam)
                .cloned()
                .collect(),
        };
        let mut b = Bench::new(&model, &rig, 8);
        let r = b.observe(&truth, |obs| judge_only.fit(obs, &truth).unwrap());
        println!("{cam}: observed {:?}", r.observed);
        assert_eq!(&r.observed[1..], &expect, "{cam}");
    }
}

/// Segmentation noise (the outline eroded or dilated by a pixel in random patches) costs little
/// from the truth. Measured: floor 0.1–0.3 mm, with noise 0.3–0.6 mm. Bound: 1 mm more.
#[test]
fn silhouette_noise_costs_little() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 8);
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let mut rng = Rng::new(SEED);
    let (mut clean, mut noisy) = (Vec::new(), Vec::new());
    for (i, kind) in PoseKind::DEFAULT.iter().enumerate() {
        let truth = b.draw(*kind, 20 + i as u64);
        let r = b.observe(&truth, |obs| fitter.fit(obs, &truth).unwrap());
        clean.push(mean_error(&model, &r.pose, &truth));
        b.sim.render(&model, &truth, &mut b.masks);
        for m in &mut b.masks {
            m.jitter_boundary(&mut rng, 1, 6);
        }
        let r = b.observe_masks(|obs| fitter.fit(obs, &truth).unwrap());
        noisy.push(mean_error(&model, &r.pose, &truth));
    }
    let (c, n) = (median(clean), median(noisy));
    println!("from the truth: clean {c:.2} mm, 1 px noise {n:.2} mm");
    assert!(n <= c + 1.0, "noise costs {:.2} mm", n - c);
}

#[test]
fn degenerate_input_is_lost_not_garbage() {
    let model = HandModel::default_adult();
    let mut b = Bench::named(&model, "thesis4", 7);
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let start = model.flat_pose();
    // Empty silhouettes: nothing to fit, reported as lost.
    b.masks = b
        .cams
        .iter()
        .map(|c| Mask::new(c.width, c.height))
        .collect();
    let r = b.observe_masks(|obs| fitter.fit(obs, &start).unwrap());
    assert_eq!(r.lost, Some(Lost::EmptyModel));
    let r = b.observe_masks(|obs| fitter.fit_from_scratch(obs).unwrap());
    assert_eq!(r.lost, Some(Lost::EmptyModel));
    // Full silhouettes: a huge blob, nothing like a hand; the fit must not claim success.
    for m in &mut b.masks {
        m.data.iter_mut().for_each(|p| *p = 255);
    }
    let r = b.observe_masks(|obs| fitter.fit_from_scratch(obs).unwrap());
    assert!(r.pose.dof.iter().all(|x| x.is_finite()));
    assert!(r.lost.is_some(), "a full-image blob was fitted as a hand");
    // A hand cut by the image edges (wrist 150 mm along x: the fingers leave the views).
    let mut far = start;
    far.dof[28] = 150.0;
    let r = b.observe(&far, |obs| fitter.fit(obs, &start).unwrap());
    assert!(r.pose.dof.iter().all(|x| x.is_finite()));
    assert!(
        r.lost.is_some(),
        "the start is far from a cut-off hand: {r:?}"
    );
    // A non-finite start is an error, not a panic.
    let mut nan = start;
    nan.dof[3] = f64::NAN;
    assert!(b.observe(&start, |obs| fitter.fit(obs, &nan).is_err()));
    // Tracking with no hand in view stays lost and keeps no pose.
    let mut tracker = Tracker::new(Fitter::new(&model, FitOptions::default()).unwrap());
    b.masks = b
        .cams
        .iter()
        .map(|c| Mask::new(c.width, c.height))
        .collect();
    let r = b.observe_masks(|obs| tracker.step(obs).unwrap());
    assert!(r.lost.is_some());
    assert!(tracker.last.is_none());
}
