//! Fuzzing the file formats (issue 12): rig, hand and pose files given arbitrary text, TOML
//! soup, or mutations of the shipped files return a clear error or a value that keeps every
//! promise of the format's validation — never a panic. Seeds and case counts: handclay-fuzz's
//! docs; `scripts/fuzz.sh` runs these for long.

use handclay_config::hand::HandSpec;
use handclay_config::pose::{dof_index, PoseFile};
use handclay_config::rig::RigFile;
use handclay_fuzz::{check, toml_text};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 8000;

const RIG: &str = include_str!("../rigs/thesis4.toml");
const HAND: &str = include_str!("../hands/adult.toml");
const POSES: &str = include_str!("../poses/thesis.toml");
/// The other way to give a camera (no shipped rig uses it).
const RIG_PROJECTION: &str = "name = \"p\"\n\n[[camera]]\nname = \"a\"\nwidth = 64\nheight = 48\n\
    projection = [[700.0, 0.0, 32.0, 0.0], [0.0, 700.0, 24.0, 0.0], [0.0, 0.0, 1.0, 400.0]]\n";

fn rig_inputs() -> impl Strategy<Value = String> {
    prop_oneof![
        toml_text::mutated(RIG, &[], 4),
        toml_text::mutated(RIG_PROJECTION, &[], 3),
    ]
}

/// What an accepted rig file promises (RigFile::validate), and that it writes back as itself.
fn rig_ok(text: &str) -> Result<bool, TestCaseError> {
    let Ok(rig) = RigFile::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    prop_assert!(!rig.camera.is_empty());
    for c in &rig.camera {
        prop_assert!((1..=8192).contains(&c.width) && (1..=8192).contains(&c.height));
        match (&c.projection, &c.intrinsics, &c.look_at) {
            (Some(p), None, None) => prop_assert!(p.iter().flatten().all(|v| v.is_finite())),
            (None, Some(k), Some(l)) => {
                let finite = [k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite());
                prop_assert!(finite && k.fx > 0.0 && k.fy > 0.0, "intrinsics {k:?}");
                let pts = l.eye.iter().chain(&l.target).chain(&l.up);
                prop_assert!(pts.copied().all(f64::is_finite), "look_at {l:?}");
            }
            other => prop_assert!(false, "accepted a camera given as {other:?}"),
        }
    }
    let again = RigFile::parse(&rig.to_toml(), "again.toml").ok();
    prop_assert_eq!(again.as_ref(), Some(&rig), "does not round-trip");
    Ok(true)
}

#[test]
fn rig_arbitrary_text() {
    check(
        "rig_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| rig_ok(&t),
    );
}

#[test]
fn rig_soup() {
    check("rig_soup", CASES, toml_text::soup(RIG, &[], 48), |t| {
        rig_ok(&t)
    });
}

#[test]
fn rig_mutated() {
    check("rig_mutated", CASES, rig_inputs(), |t| rig_ok(&t)).expect_accepted("rig_mutated");
}

/// What an accepted hand file promises (HandSpec::validate).
fn hand_ok(text: &str) -> Result<bool, TestCaseError> {
    let Ok(h) = HandSpec::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let range = |r: [f64; 2]| r[0].is_finite() && r[1].is_finite() && r[0] <= 0.0 && r[1] >= 0.0;
    let section =
        |s: &handclay_config::hand::Section| s.base.iter().chain(&s.tip).all(|&v| positive(v));
    prop_assert!(h.home_wrist.iter().all(|v| v.is_finite()));
    prop_assert!(positive(h.palm.length) && positive(h.palm.width) && positive(h.palm.thickness));
    let names: Vec<&str> = h.finger.iter().map(|f| f.name.as_str()).collect();
    prop_assert_eq!(names, ["index", "middle", "ring", "little"]);
    for f in &h.finger {
        prop_assert!([f.metacarpal, f.proximal, f.middle, f.distal]
            .into_iter()
            .all(positive));
        prop_assert!(f.abduction_sign == 1.0 || f.abduction_sign == -1.0);
        prop_assert!(f.mp_setback >= 0.0 && f.mp_setback < f.metacarpal);
        prop_assert!(section(&f.section), "{:?}", f.section);
        let r = &f.range;
        prop_assert!([r.cm, r.mp_abd, r.mp_flex, r.pip, r.dip]
            .into_iter()
            .all(range));
    }
    let t = &h.thumb;
    prop_assert!([t.metacarpal, t.proximal, t.distal]
        .into_iter()
        .all(positive));
    prop_assert!(t.yaw.is_finite() && t.roll.is_finite() && t.cm.iter().all(|v| v.is_finite()));
    prop_assert!(section(&t.section), "{:?}", t.section);
    let r = &t.range;
    prop_assert!([r.cm_abd, r.cm_flex, r.mp_abd, r.mp_flex, r.ip]
        .into_iter()
        .all(range));
    Ok(true)
}

#[test]
fn hand_arbitrary_text() {
    check(
        "hand_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| hand_ok(&t),
    );
}

#[test]
fn hand_soup() {
    check("hand_soup", CASES, toml_text::soup(HAND, &[], 48), |t| {
        hand_ok(&t)
    });
}

#[test]
fn hand_mutated() {
    check(
        "hand_mutated",
        CASES,
        toml_text::mutated(HAND, &[], 4),
        |t| hand_ok(&t),
    )
    .expect_accepted("hand_mutated");
}

/// What an accepted pose file promises: known joints, finite values.
fn poses_ok(text: &str) -> Result<bool, TestCaseError> {
    let Ok(f) = PoseFile::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    prop_assert!(!f.pose.is_empty());
    for p in &f.pose {
        for (k, v) in &p.values {
            prop_assert!(dof_index(k).is_some() && v.is_finite(), "{k} = {v}");
        }
        prop_assert!(f.get(&p.name).is_some());
    }
    Ok(true)
}

#[test]
fn poses_arbitrary_text() {
    check(
        "poses_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| poses_ok(&t),
    );
}

#[test]
fn poses_soup() {
    check("poses_soup", CASES, toml_text::soup(POSES, &[], 48), |t| {
        poses_ok(&t)
    });
}

#[test]
fn poses_mutated() {
    check(
        "poses_mutated",
        CASES,
        toml_text::mutated(POSES, &[], 4),
        |t| poses_ok(&t),
    )
    .expect_accepted("poses_mutated");
}
