//! What real cameras see and the project's own benchmark did not draw: a palm turned up, a
//! hand crossing the border of a view, a forearm in every view. Each case goes through the
//! path the offline fit, the evaluation and the rig's search share (handclay_fit::forearm);
//! each bound has beside it what the code before this change gave.

use handclay_carve::forearm::{coarse_plane, cut, hand_length, WRIST_MARGIN_MM};
use handclay_carve::{CarveConfig, Carver, VoxelModel};
use handclay_config::rig::RigFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::forearm::{fit_cutting_arm, CutFit, Pass, FIELD_BAND};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Observation};
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::forearm::Forearm;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{image_shares, SimRig};
use handclay_geometry::Point;

struct Scene {
    model: HandModel,
    cams: Vec<Camera>,
    sim: SimRig,
    carver: Carver,
    masks: Vec<Mask>,
}

impl Scene {
    fn new(rig: &str, level: u8) -> Self {
        let model = HandModel::default_adult();
        let cams = rig_cameras(&RigFile::load_or_named(rig).unwrap()).unwrap();
        let carver = Carver::new(
            &cams,
            CarveConfig {
                level,
                ..CarveConfig::default()
            },
        )
        .unwrap();
        Scene {
            sim: SimRig::new(&model, cams.clone(), 2),
            model,
            cams,
            carver,
            masks: Vec::new(),
        }
    }

    fn render(&mut self, truth: &HandPose, arm: Option<&Forearm>) {
        self.sim.render(&self.model, truth, &mut self.masks);
        if let Some(a) = arm {
            a.render_into(&self.model, truth, &self.cams, &mut self.masks);
        }
    }

    fn whole(&mut self) -> VoxelModel {
        let octree = self.carver.carve(&self.masks).unwrap();
        let mut v = VoxelModel::new(octree).unwrap();
        v.build_field(FIELD_BAND);
        v
    }

    /// The shared path, from scratch.
    fn fit(&mut self, fitter: &Fitter) -> CutFit {
        let whole = self.whole();
        let masks = self.masks.clone();
        fit_cutting_arm(
            &self.model,
            &self.cams,
            &masks,
            &whole,
            None,
            |obs, pass| match pass {
                Pass::First => fitter.fit_from_scratch(obs),
                Pass::From(p) => fitter.fit(obs, p),
            },
        )
        .unwrap()
    }

    /// What the offline fit did before: every silhouette reaching a border was taken for an
    /// arm and cut at the hull's guess of the wrist.
    fn fit_always_cut(&mut self, fitter: &Fitter) -> FitResult {
        let whole = self.whole();
        let plane = coarse_plane(
            &whole.octree,
            &self.cams,
            &self.masks,
            hand_length(&self.model) + WRIST_MARGIN_MM,
        )
        .expect("a silhouette leaves its image");
        let c = cut(&whole.octree, &self.cams, &plane, &self.masks);
        let octree = c.clipped.expect("the hull's cut clips the hull");
        let mut v = VoxelModel::new(octree).unwrap();
        v.build_field(FIELD_BAND);
        let field = CarvedField::new(&v);
        let sil = Silhouettes::with_unknown(&self.cams, &self.masks, &c.known);
        fitter
            .fit_from_scratch(&Observation {
                field: &field,
                silhouettes: Some(&sil),
            })
            .unwrap()
    }

    /// Per camera, the share of the hand's skin points inside its image.
    fn shares(&self, pose: &HandPose) -> Vec<f64> {
        image_shares(&self.cams, &self.model.pose(pose, 2).surface)
    }
}

fn mean_error(model: &HandModel, a: &HandPose, b: &HandPose) -> f64 {
    let ka = model.skeleton.pose(&a.dof).keypoints;
    let kb = model.skeleton.pose(&b.dof).keypoints;
    ka.iter().zip(&kb).map(|(p, q)| (p - q).norm()).sum::<f64>() / ka.len() as f64
}

fn pose(model: &HandModel, kind: PoseKind, seed: u64, wrist: [f64; 3], at: [f64; 3]) -> HandPose {
    let sampler = PoseSampler::new(model, Workspace::default());
    let mut p = sampler.fingers(kind, &mut Rng::new(seed));
    sampler.set_wrist(&mut p, wrist, at);
    p
}

#[test]
fn a_palm_turned_up_is_found_from_scratch() {
    // The search's orientations spanned ±45° about home (plus principal axes kept back of
    // the hand up): palms rolled 100–130° were 59–76 mm off and lost (`eval random --seed 21
    // --count 4 --wrist-deg 135,70,30 --workspace-mm 30`: 4 of 16 poses, all |roll| > 100°).
    let mut s = Scene::new("thesis4", 8);
    let model = s.model.clone();
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    for (seed, wrist) in [
        (6, [170.0, -10.0, 5.0]),
        (7, [160.0, 0.0, 0.0]),
        (2, [-120.0, -15.0, 20.0]),
        (1, [165.0, 10.0, -10.0]),
    ] {
        let truth = pose(&s.model, PoseKind::Small, seed, wrist, [0.0; 3]);
        assert!(s.shares(&truth).iter().all(|&x| x == 1.0), "in every view");
        s.render(&truth, None);
        let r = s.fit(&fitter);
        let e = mean_error(&s.model, &r.fit.pose, &truth);
        eprintln!("palm rolled {:.0}°: {e:.2} mm, {:?}", wrist[0], r.fit.lost);
        if seed == 1 {
            // Not found (62 mm): the search's top hypotheses for this small palm-up pose all
            // complete to a palm-down hand. It must at least not be trusted.
            assert!(e < 1.0 || r.fit.lost.is_some(), "{e:.2} mm trusted");
            continue;
        }
        assert!(
            e < 1.0,
            "roll {}: {e:.2} mm (before: ~60 mm, lost)",
            wrist[0]
        );
        assert!(r.fit.lost.is_none(), "{:?}", r.fit.lost);
    }
}

#[test]
fn a_hand_half_outside_one_view_of_poly12_is_fitted_not_cut() {
    let mut s = Scene::new("poly12", 9);
    let model = s.model.clone();
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let home = pose(&s.model, PoseKind::Mixed, 5, [10.0, -5.0, 15.0], [0.0; 3]);
    // Slid across one camera's image until it sees half the hand, in a direction that
    // leaves every other view at least two thirds of it.
    let mut truth = None;
    'find: for c in 0..s.cams.len() {
        let r = s.cams[c].decompose().unwrap().r;
        let right = Point::new(r[(0, 0)], r[(0, 1)], r[(0, 2)]);
        let down = Point::new(r[(1, 0)], r[(1, 1)], r[(1, 2)]);
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            let dir = right * a.cos() + down * a.sin();
            let at = |d: f64| {
                let mut p = home;
                for i in 0..3 {
                    p.dof[28 + i] += dir[i] * d;
                }
                p
            };
            let (mut lo, mut hi) = (0.0, 300.0);
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if s.shares(&at(mid))[c] > 0.5 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let sh = s.shares(&at(lo));
            if (0.45..=0.55).contains(&sh[c])
                && sh
                    .iter()
                    .enumerate()
                    .all(|(i, &x)| i == c || x >= 2.0 / 3.0)
            {
                truth = Some(at(lo));
                break 'find;
            }
        }
    }
    let truth = truth.expect("a slide half out of one view only");
    let shares = s.shares(&truth);
    eprintln!("shares per view: {shares:.2?}");
    s.render(&truth, None);
    let before = s.fit_always_cut(&fitter);
    let e_before = mean_error(&s.model, &before.pose, &truth);
    let r = s.fit(&fitter);
    let e = mean_error(&s.model, &r.fit.pose, &truth);
    eprintln!(
        "half out of view 0: {e:.2} mm {:?}; cut as an arm (before): {e_before:.2} mm {:?}",
        r.fit.lost, before.lost
    );
    assert!(r.arm.is_none(), "a hand alone is no arm");
    assert!(
        e < 1.0,
        "{e:.2} mm (cut as an arm, as before: {e_before:.2} mm)"
    );
    assert!(r.fit.lost.is_none(), "{:?}", r.fit.lost);
}

#[test]
fn a_hand_outside_all_but_one_view_is_lost_as_out_of_view() {
    let mut s = Scene::new("thesis4", 8);
    let model = s.model.clone();
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let home = pose(&s.model, PoseKind::Small, 3, [0.0; 3], [0.0; 3]);
    // Somewhere on a grid of places about home that one camera sees and no other.
    let mut found = None;
    'search: for i in -8..=8 {
        for j in -8..=8 {
            for k in -8..=8 {
                let mut p = home;
                for (a, d) in [i, j, k].iter().enumerate() {
                    p.dof[28 + a] += *d as f64 * 40.0;
                }
                let sh = s.shares(&p);
                let seeing = sh.iter().filter(|&&x| x > 0.0).count();
                if seeing == 1 && sh.iter().any(|&x| x >= 0.8) {
                    found = Some(p);
                    break 'search;
                }
            }
        }
    }
    let truth = found.expect("a place only one camera sees");
    s.render(&truth, None);
    let r = s.fit(&fitter);
    eprintln!("one view: {:?}", r.fit.lost);
    assert!(
        matches!(r.fit.lost, Some(Lost::OutOfView { .. })),
        "{:?}",
        r.fit.lost
    );
}

#[test]
fn a_forearm_bent_25_degrees_towards_the_palm_is_cut_and_the_hand_fitted() {
    // Negative bend: the arm's far end goes to the palm's side. Fitted as it is (no cut: the
    // hand model cannot explain an arm), the hand is dragged into it and lost.
    let mut s = Scene::new("thesis4", 8);
    let model = s.model.clone();
    let fitter = Fitter::new(&model, FitOptions::default()).unwrap();
    let truth = pose(&s.model, PoseKind::Small, 4, [0.0, 5.0, 0.0], [0.0; 3]);
    let arm = Forearm::adult(&s.model, -25.0);
    s.render(&truth, Some(&arm));
    let whole = s.whole();
    let field = CarvedField::new(&whole);
    let sil = Silhouettes::new(&s.cams, &s.masks);
    let uncut = fitter
        .fit_from_scratch(&Observation {
            field: &field,
            silhouettes: Some(&sil),
        })
        .unwrap();
    let e_uncut = mean_error(&s.model, &uncut.pose, &truth);
    let r = s.fit(&fitter);
    let e = mean_error(&s.model, &r.fit.pose, &truth);
    eprintln!(
        "arm bent −25°: {e:.2} mm {:?} (arm seen: {}); not cut: {e_uncut:.2} mm {:?}",
        r.fit.lost,
        r.arm.is_some(),
        uncut.lost
    );
    assert!(r.arm.is_some(), "the arm is seen");
    assert!(e < 3.0, "{e:.2} mm (not cut: {e_uncut:.2})");
    assert!(uncut.lost.is_some(), "an arm fitted as hand is judged lost");
    // Not yet trusted: the cut at the fitted wrist, square to the hand's axis, leaves a wedge
    // of the bent arm on the hand's side as "surely hand", which the hand cannot explain
    // (7.7 % of a view unexplained). A forearm in the model would remove the wedge.
}
