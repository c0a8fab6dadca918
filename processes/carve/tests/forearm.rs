//! The forearm cut: a simulated forearm added to random poses' silhouettes is cut back off to
//! (nearly) the hand alone, a hand without a forearm loses nothing, and the plane found from
//! the hull alone lies across the arm.

mod scene;

use handclay_carve::arm::{ArmTube, INTO_HAND_MM};
use handclay_carve::forearm::{
    coarse_plane, cut_with, hand_length, touches_border, volume_beyond, ArmPixels, WristPlane,
};
use handclay_carve::{CarveConfig, Carver};
use handclay_geometry::camera::Camera;
use handclay_geometry::forearm::Forearm;
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

struct Case {
    pose: HandPose,
    hand: Vec<Mask>,
    with_arm: Vec<Mask>,
}

fn cases(cams: &[Camera], model: &HandModel, seed: u64, n: usize, bend: f64) -> Vec<Case> {
    let sampler = PoseSampler::new(model, Workspace::default());
    let mut sim = SimRig::new(model, cams.to_vec(), 2);
    let mut out = Vec::new();
    let mut rng = Rng::new(seed);
    while out.len() < n {
        let kind = [PoseKind::Small, PoseKind::Grasp, PoseKind::Mixed][out.len() % 3];
        let pose = sampler.draw(kind, &mut rng).expect("drawn").pose;
        let mut hand = Vec::new();
        sim.render(model, &pose, &mut hand);
        if !fully_in_view(&hand, 2) {
            continue;
        }
        let mut with_arm = hand.clone();
        Forearm::adult(model, rng.range(-bend, bend)).render_into(
            model,
            &pose,
            cams,
            &mut with_arm,
        );
        out.push(Case {
            pose,
            hand,
            with_arm,
        });
    }
    out
}

fn carve(cams: &[Camera], masks: &[Mask]) -> handclay_carve::Octree {
    let mut carver = Carver::new(
        cams,
        CarveConfig {
            level: 8,
            ..CarveConfig::default()
        },
    )
    .unwrap();
    carver.carve(masks).unwrap()
}

/// The share of `a`'s pixels also set in `b`.
fn share_in(a: &Mask, b: &Mask) -> f64 {
    let (mut n, mut both) = (0usize, 0usize);
    for (x, y) in a.data.iter().zip(&b.data) {
        n += (*x != 0) as usize;
        both += (*x != 0 && *y != 0) as usize;
    }
    both as f64 / n.max(1) as f64
}

#[test]
fn the_true_wrist_cuts_the_arm_back_to_the_hand() {
    let model = HandModel::default_adult();
    let (mut worst_known, mut worst_volume): (f64, f64) = (1.0, 0.0);
    for rig in ["thesis4", "poly6"] {
        let cams = scene::cameras(rig);
        for c in cases(&cams, &model, 0x5eedf0e, 6, 20.0) {
            assert!(
                c.with_arm.iter().any(touches_border),
                "{rig}: the arm leaves no image"
            );
            let octree = carve(&cams, &c.with_arm);
            let plane = WristPlane::of_pose(&model, &c.pose, 4.0).unwrap();
            let cut = cut_with(&octree, &cams, &plane, &c.with_arm, ArmPixels::Hull);
            assert!(cut.stats.unknown_px > 0);
            // What is left surely hand is hand: of it, seen here (seed 0x5eedf0e) 0.987–1.000
            // per view is the hand alone's (the 4 mm margin and a bent arm's wedge beside the
            // wrist are the rest); of the whole silhouettes 0.41–0.84.
            for (v, (k, h)) in cut.known.iter().zip(&c.hand).enumerate() {
                let (before, after) = (share_in(&c.with_arm[v], h), share_in(k, h));
                assert!(
                    after > 0.97 && after > before + 0.1,
                    "{rig} view {v}: {after:.3} of the known pixels are hand (before {before:.3})"
                );
                worst_known = worst_known.min(after);
            }
            // The hull to fit in ends at the plane and is about the hand's own hull: seen here
            // 1.05–1.16× its volume (the margin and the arm behind the palm in some views), the
            // whole views' hull 1.19–2.27×.
            let clipped = cut.clipped.expect("the hull's cut clips the hull");
            // Finest cells across the plane stay (their centres up to half a diagonal past it).
            let past = WristPlane {
                point: plane.point + plane.normal * clipped.cell() * 0.87,
                ..plane
            };
            assert_eq!(volume_beyond(&clipped, &past), 0.0);
            let alone = carve(&cams, &c.hand).volumes().1;
            let (whole, kept) = (octree.volumes().1 / alone, clipped.volumes().1 / alone);
            assert!(
                (0.98..1.3).contains(&kept) && whole > kept,
                "{rig}: clipped hull {kept:.2}× the hand's (whole {whole:.2}×)"
            );
            worst_volume = worst_volume.max(kept);
        }
    }
    eprintln!(
        "forearm cut at the true wrist: worst share of the known pixels that are hand \
         {worst_known:.3}; clipped hull up to {worst_volume:.2}× the hand alone's"
    );
}

#[test]
fn a_hand_without_an_arm_loses_next_to_nothing() {
    let model = HandModel::default_adult();
    let cams = scene::cameras("thesis4");
    let mut worst: f64 = 1.0;
    for c in cases(&cams, &model, 7, 4, 0.0) {
        let octree = carve(&cams, &c.hand);
        assert!(coarse_plane(&octree, &cams, &c.hand, hand_length(&model)).is_none());
        let plane = WristPlane::of_pose(&model, &c.pose, 4.0).unwrap();
        let cut = cut_with(&octree, &cams, &plane, &c.hand, ArmPixels::Hull);
        for (k, h) in cut.known.iter().zip(&c.hand) {
            // The hand's own pixels stay known but where its hull reaches past the plane: seen
            // here 0.960 at the worst view (nothing cut: all of them).
            worst = worst.min(share_in(h, k));
        }
    }
    eprintln!("a hand alone cut 4 mm past its wrist: worst share of its pixels known {worst:.4}");
    assert!(worst > 0.95, "{worst}");
}

#[test]
fn the_plane_from_the_hull_alone_lies_across_the_arm() {
    let model = HandModel::default_adult();
    let cams = scene::cameras("thesis4");
    let length = hand_length(&model);
    assert!((170.0..200.0).contains(&length), "{length}");
    let mut worst: f64 = 0.0;
    for c in cases(&cams, &model, 11, 6, 0.0) {
        let octree = carve(&cams, &c.with_arm);
        let plane = coarse_plane(&octree, &cams, &c.with_arm, length).expect("arm seen");
        let truth = WristPlane::of_pose(&model, &c.pose, 0.0).unwrap();
        let angle = plane.normal.angle(&truth.normal).to_degrees();
        worst = worst.max(angle);
        // Along the arm, and behind the true wrist (a curled hand is shorter than an open
        // one, so the first cut keeps some arm; it never cuts into the hand by more than a
        // few mm).
        assert!(angle < 35.0, "normal {angle:.1}° off the arm");
        assert!(
            truth.beyond(&plane.point) > -15.0,
            "{}",
            truth.beyond(&plane.point)
        );
    }
    eprintln!("coarse plane: worst angle to the arm {worst:.1}°");
}

/// Per view of a case: (arm-only pixels left "surely hand", hand-only pixels more than
/// `FAR_PX` from the arm made unknown — fingers taken for arm), each as a share of its kind,
/// for the arm's pixels taken as `how` at the true wrist.
fn arm_pixel_errors(
    cams: &[Camera],
    model: &HandModel,
    c: &Case,
    arm: &Forearm,
    how: ArmPixels,
) -> Vec<(f64, f64)> {
    let octree = carve(cams, &c.with_arm);
    let plane = WristPlane::of_pose(model, &c.pose, 0.0).unwrap();
    let cut = cut_with(&octree, cams, &plane, &c.with_arm, how);
    known_errors(cams, model, c, arm, &cut.known)
}

/// As [`arm_pixel_errors`], for the pixels `known` (surely hand) however they were found.
fn known_errors(
    cams: &[Camera],
    model: &HandModel,
    c: &Case,
    arm: &Forearm,
    known: &[Mask],
) -> Vec<(f64, f64)> {
    const FAR_PX: u32 = 10;
    let mut arm_only: Vec<Mask> = c
        .hand
        .iter()
        .map(|m| Mask::new(m.width, m.height))
        .collect();
    arm.render_into(model, &c.pose, cams, &mut arm_only);
    (0..cams.len())
        .map(|v| {
            let near_arm = arm_only[v].dilated(FAR_PX);
            let (mut unknown_px, mut arm_known, mut hand_px, mut hand_unknown) = (0, 0, 0, 0);
            for i in 0..c.with_arm[v].data.len() {
                let (h, a) = (c.hand[v].data[i] != 0, arm_only[v].data[i] != 0);
                let known = known[v].data[i] != 0;
                if a && !h {
                    unknown_px += 1;
                    arm_known += known as usize;
                }
                if h && near_arm.data[i] == 0 {
                    hand_px += 1;
                    hand_unknown += !known as usize;
                }
            }
            (
                arm_known as f64 / unknown_px.max(1) as f64,
                hand_unknown as f64 / hand_px.max(1) as f64,
            )
        })
        .collect()
}

/// Median, 90th percentile and worst of `v`.
fn spread(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.9), at(1.0))
}

/// Random poses on thesis4 and poly6, each with its own arm bent and turned ±20°: (the rig's
/// cameras, the case with that arm drawn, the arm).
fn turned_arm_cases(model: &HandModel) -> Vec<(Vec<Camera>, Case, Forearm)> {
    let mut out = Vec::new();
    for rig in ["thesis4", "poly6"] {
        let cams = scene::cameras(rig);
        let mut rng = Rng::new(0xa4e);
        for c in cases(&cams, model, 0x7eb, 6, 0.0) {
            let arm = Forearm::adult_turned(model, rng.range(-20.0, 20.0), rng.range(-20.0, 20.0));
            let mut with_arm = c.hand.clone();
            arm.render_into(model, &c.pose, &cams, &mut with_arm);
            out.push((cams.clone(), Case { with_arm, ..c }, arm));
        }
    }
    out
}

/// The arm's tube (handclay_carve::arm) says which pixels are arm without the hull's phantom
/// volume, which also covers fingers: at the true wrist, over random poses with arms bent and
/// turned ±20° on thesis4 and poly6, the tube leaves little arm "surely hand" and takes far
/// fewer of the hand's pixels away from the arm than the hull beyond the plane does.
#[test]
fn the_arms_tube_takes_the_arm_and_leaves_the_fingers() {
    let model = HandModel::default_adult();
    let (mut tube_arm, mut tube_hand, mut hull_arm, mut hull_hand) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (cams, c, arm) in turned_arm_cases(&model) {
        let tube = arm_pixel_errors(&cams, &model, &c, &arm, ArmPixels::Tube);
        let hull = arm_pixel_errors(&cams, &model, &c, &arm, ArmPixels::Hull);
        for (t, h) in tube.into_iter().zip(hull) {
            tube_arm.push(t.0);
            tube_hand.push(t.1);
            hull_arm.push(h.0);
            hull_hand.push(h.1);
        }
    }
    let pct = |(a, b, c): (f64, f64, f64)| {
        format!("{:.2} / {:.2} / {:.2} %", a * 100.0, b * 100.0, c * 100.0)
    };
    let (ta, th) = (spread(&mut tube_arm), spread(&mut tube_hand));
    let (ha, hh) = (spread(&mut hull_arm), spread(&mut hull_hand));
    eprintln!(
        "at the true wrist, per view (median / p90 / worst): arm left known — tube {}, hull {}; \
         hand away from the arm taken — tube {}, hull {}",
        pct(ta),
        pct(ha),
        pct(th),
        pct(hh)
    );
    assert!(
        ta.1 < 0.02,
        "tube leaves {:.3} of the arm known at p90",
        ta.1
    );
    assert!(
        th.1 < 0.5 * hh.1,
        "tube takes {:.4} of the hand at p90, the hull {:.4}",
        th.1,
        hh.1
    );
}

/// The hull's guess of the wrist lies up to 50–60 mm along the arm for a curled hand. With the
/// plane 40 mm along the arm from the true wrist, the tube starts where the silhouettes widen
/// into the hand (`ArmTube::hand_start`), so little arm is left "surely hand"; started at the
/// plane (the code before), the arm between plane and wrist is left. Measured (thesis4 and
/// poly6, arms bent and turned ±20°, per view): arm left known median 3.25 % against 9.01 %
/// from the plane, p90 32.8 % against 43.9 % (where the tube itself sits off the arm — it
/// rests on fewer samples from a plane further back — the walk meets "wider" early); hand away
/// from the arm taken p90 0.00 % (worst 34.5 %).
#[test]
fn the_arms_tube_starts_where_the_hand_begins_not_at_a_plane_along_the_arm() {
    let model = HandModel::default_adult();
    let (mut found_arm, mut found_hand, mut plane_arm) = (Vec::new(), Vec::new(), Vec::new());
    for (cams, c, arm) in turned_arm_cases(&model) {
        let octree = carve(&cams, &c.with_arm);
        let wrist = WristPlane::of_pose(&model, &c.pose, 0.0).unwrap();
        let plane = WristPlane {
            point: wrist.point + wrist.normal * 40.0,
            normal: wrist.normal,
        };
        let Some(tube) = ArmTube::fit(&octree, &plane, &cams, &c.with_arm) else {
            continue;
        };
        let at_plane = ArmTube {
            start: -INTO_HAND_MM,
            ..tube
        };
        let known_of = |t: &ArmTube| -> Vec<Mask> {
            t.pixels(&cams)
                .iter()
                .zip(&c.with_arm)
                .map(|(a, m)| {
                    let mut k = m.clone();
                    for (p, &q) in k.data.iter_mut().zip(&a.data) {
                        if q != 0 {
                            *p = 0;
                        }
                    }
                    k
                })
                .collect()
        };
        for (f, p) in known_errors(&cams, &model, &c, &arm, &known_of(&tube))
            .into_iter()
            .zip(known_errors(&cams, &model, &c, &arm, &known_of(&at_plane)))
        {
            found_arm.push(f.0);
            found_hand.push(f.1);
            plane_arm.push(p.0);
        }
    }
    assert!(
        found_arm.len() >= 30,
        "{} views with a tube",
        found_arm.len()
    );
    let (fa, fh, pa) = (
        spread(&mut found_arm),
        spread(&mut found_hand),
        spread(&mut plane_arm),
    );
    eprintln!(
        "plane 40 mm along the arm, per view (median / p90 / worst): arm left known — started \
         where the hand begins {:.2} / {:.2} / {:.2} %, at the plane {:.2} / {:.2} / {:.2} %; hand \
         away from the arm taken {:.2} / {:.2} / {:.2} %",
        fa.0 * 100.0,
        fa.1 * 100.0,
        fa.2 * 100.0,
        pa.0 * 100.0,
        pa.1 * 100.0,
        pa.2 * 100.0,
        fh.0 * 100.0,
        fh.1 * 100.0,
        fh.2 * 100.0,
    );
    assert!(
        fa.0 < 0.5 * pa.0,
        "arm left, median: {:.3} against {:.3}",
        fa.0,
        pa.0
    );
    assert!(
        fa.1 < 0.85 * pa.1,
        "arm left at p90: {:.3} against {:.3}",
        fa.1,
        pa.1
    );
    assert!(fh.1 < 0.05, "hand taken at p90: {:.3}", fh.1);
}
