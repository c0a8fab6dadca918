//! The adaptive background model on scenes lit as real ones are (geometry's `Scene::real`:
//! one lamp with the dark side at 25 %, highlights, anti-aliased edges, a deeper cast shadow,
//! exposure within ±20 %, noise σ 5, a room's wall with skin-like hues), each bound beside
//! what the classic per-pixel test gives on the same images.

use handclay_capture::segment::adaptive::{AdaptiveBackground, AdaptiveSettings, ViewReport};
use handclay_capture::segment::{clean, iou, BackgroundModel, BackgroundThresholds, Cleanup};
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::camera_image::{
    backdrop, camera_views, compose, shadow_map, Backdrop, HandLayer, Scene, Shadow, SKIN,
};
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

fn adaptive(empty: &[Rgb], img: &Rgb) -> (Mask, ViewReport) {
    let mut m = AdaptiveBackground::from_frames(empty, 5.0).unwrap();
    m.segment(img, &AdaptiveSettings::default(), &Cleanup::default())
        .unwrap()
}

fn classic(empty: &[Rgb], img: &Rgb) -> Mask {
    let m = BackgroundModel::from_frames(empty, 5.0).unwrap();
    let raw = m.foreground(img, &BackgroundThresholds::default()).unwrap();
    clean(&raw, &Cleanup::default()).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn random_hands_under_real_light_are_cut_out_far_better_than_by_the_classic_test() {
    let model = HandModel::default_adult();
    let sampler = PoseSampler::new(&model, Workspace::default());
    let rig = handclay_geometry::rigs::shipped()
        .into_iter()
        .find(|r| r.name == "poly8")
        .unwrap();
    let mut sim = SimRig::new(&model, rig_cameras(&rig).unwrap(), 2);
    let scene = Scene::real();
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let mut masks = Vec::new();
    for p in 0..2u64 {
        let mut rng = Rng::new(4242 + p);
        let kind = PoseKind::DEFAULT[p as usize];
        let pose = (0..200)
            .find_map(|_| {
                let d = sampler.draw(kind, &mut rng)?;
                sim.render(&model, &d.pose, &mut masks);
                fully_in_view(&masks, 2).then_some(d.pose)
            })
            .unwrap();
        let posed = sim.render(&model, &pose, &mut masks).clone();
        for (c, cam) in sim.cameras.iter().enumerate() {
            let (live, empty, truth) = camera_views(
                cam,
                &posed.surface,
                sim.triangles(),
                &scene,
                1000 + p * 10 + c as u64,
                3,
            );
            ours.push(iou(&adaptive(&empty, &live).0, &truth).unwrap());
            theirs.push(iou(&classic(&empty, &live), &truth).unwrap());
        }
    }
    let (min, med) = (
        ours.iter().cloned().fold(1.0, f64::min),
        median(ours.clone()),
    );
    let classic_med = median(theirs.clone());
    eprintln!("16 views: adaptive IoU min {min:.4} median {med:.4}; classic median {classic_med:.4}, min {:.4}", theirs.iter().cloned().fold(1.0, f64::min));
    // Measured: adaptive min 0.95–0.97, median ≈ 0.988; classic median ≈ 0.6.
    assert!(
        med >= 0.98,
        "adaptive median IoU {med:.4} (classic {classic_med:.4})"
    );
    assert!(min >= 0.94, "adaptive worst view IoU {min:.4}");
    assert!(
        med > classic_med + 0.2,
        "adaptive {med:.4} against classic {classic_med:.4}"
    );
}

const W: u32 = 320;
const H: u32 = 240;

/// A shaded skin disc (the "hand": lit from the left, its right side at 25 %) at (cx, cy).
fn disc_hand(cx: f64, cy: f64, r: f64) -> HandLayer {
    let n = (W * H) as usize;
    let mut colour = vec![[0.0f32; 3]; n];
    let mut coverage = vec![0.0f32; n];
    let mut mask = Mask::new(W, H);
    for y in 0..H {
        for x in 0..W {
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                let k = (y * W + x) as usize;
                let shade = (0.25 + 0.75 * (0.5 - dx / (2.0 * r))).clamp(0.25, 1.0) as f32;
                colour[k] = SKIN.map(|v| v * shade);
                coverage[k] = 1.0;
                mask.data[k] = 255;
            }
        }
    }
    HandLayer {
        colour,
        coverage,
        mask,
    }
}

fn empties(wall: &[[f32; 3]], seed: u64) -> Vec<Rgb> {
    (0..3)
        .map(|k| {
            compose(
                W,
                H,
                wall,
                None,
                None,
                [1.0; 3],
                5.0,
                &mut Rng::new(seed + k),
            )
        })
        .collect()
}

#[test]
fn a_shadow_on_a_textured_wall_stays_background_and_the_dark_side_stays_hand() {
    let wall = backdrop(W, H, Backdrop::Room, 7);
    let empty = empties(&wall, 10);
    let hand = disc_hand(130.0, 110.0, 45.0);
    let shadow = shadow_map(
        &hand.mask,
        &Shadow {
            offset: (0.2, 0.15),
            blur: 4,
            factor: 0.45,
        },
    );
    let img = compose(
        W,
        H,
        &wall,
        Some(&hand),
        Some(&shadow),
        [1.0; 3],
        5.0,
        &mut Rng::new(3),
    );
    let (got, _) = adaptive(&empty, &img);
    let shadowed: Vec<usize> = (0..(W * H) as usize)
        .filter(|&k| shadow[k] < 0.6 && hand.mask.data[k] == 0)
        .collect();
    assert!(
        shadowed.len() > 2000,
        "{} shadowed wall pixels",
        shadowed.len()
    );
    let wrong = shadowed.iter().filter(|&&k| got.data[k] != 0).count();
    let old = classic(&empty, &img);
    let old_wrong = shadowed.iter().filter(|&&k| old.data[k] != 0).count();
    let score = iou(&got, &hand.mask).unwrap();
    let old_score = iou(&old, &hand.mask).unwrap();
    eprintln!(
        "shadow pixels called hand: {wrong} of {} (classic {old_wrong}); IoU {score:.4} (classic {old_score:.4})",
        shadowed.len()
    );
    assert!(
        wrong * 50 <= shadowed.len(),
        "{wrong} shadow pixels called hand"
    );
    assert!(score >= 0.97, "IoU {score:.4} (classic {old_score:.4})");
}

#[test]
fn an_exposure_jump_of_twenty_percent_is_absorbed() {
    let wall = backdrop(W, H, Backdrop::Room, 8);
    let empty = empties(&wall, 20);
    let hand = disc_hand(170.0, 120.0, 40.0);
    for gain in [[1.2f32, 1.16, 1.2], [0.8, 0.84, 0.8]] {
        let img = compose(W, H, &wall, Some(&hand), None, gain, 5.0, &mut Rng::new(5));
        let (got, report) = adaptive(&empty, &img);
        let score = iou(&got, &hand.mask).unwrap();
        let old = iou(&classic(&empty, &img), &hand.mask).unwrap();
        eprintln!(
            "gain {gain:?}: found {:?}, IoU {score:.4} (classic {old:.4})",
            report.gain
        );
        for c in 0..3 {
            assert!(
                (report.gain[c] - gain[c]).abs() < 0.02,
                "gain {:?} for {gain:?}",
                report.gain
            );
        }
        assert!(
            score >= 0.97,
            "IoU {score:.4} at gain {gain:?} (classic {old:.4})"
        );
    }
}

#[test]
fn a_skin_coloured_patch_behind_the_hand_is_reported_not_silently_carved_away() {
    let mut wall = backdrop(W, H, Backdrop::Checker, 9);
    let hand = disc_hand(150.0, 120.0, 40.0);
    let plain = empties(&wall, 30);
    let img = compose(
        W,
        H,
        &wall,
        Some(&hand),
        None,
        [1.0; 3],
        5.0,
        &mut Rng::new(6),
    );
    let (_, clear) = adaptive(&plain, &img);
    // The same wall with a patch of the hand's own colour and brightness under its lit side.
    for y in 80..160 {
        for x in 100..150 {
            wall[(y * W + x) as usize] = SKIN.map(|v| v * 0.95);
        }
    }
    let patched = empties(&wall, 30);
    let img = compose(
        W,
        H,
        &wall,
        Some(&hand),
        None,
        [1.0; 3],
        5.0,
        &mut Rng::new(6),
    );
    let (got, report) = adaptive(&patched, &img);
    eprintln!("plain wall: {clear:?}\nskin patch: {report:?}");
    assert!(clear.confidence >= 0.97, "plain wall: {clear:?}");
    assert!(
        report.blind + report.ambiguous > 500 && report.confidence < clear.confidence - 0.1,
        "the patch is not reported: {report:?}"
    );
    // What it reports is what it could not see: the hand's pixels over the patch.
    let hidden = (0..(W * H) as usize)
        .filter(|&k| hand.mask.data[k] != 0 && got.data[k] == 0)
        .count();
    assert!(hidden > 0, "the patch hid nothing?");
}
