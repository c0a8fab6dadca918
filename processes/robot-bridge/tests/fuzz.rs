//! Fuzzing the robot mapping (issue 12): `Mapping::parse` given arbitrary text, TOML soup or
//! mutations of the shipped mappings returns a clear error or a mapping that keeps every
//! promise of its validation — never a panic — and an accepted mapping drives the bridge
//! through any poses (NaN, lost, unseen fingers) and any timestamps (repeated, going back)
//! without panicking, commanding only finite values within each joint's [min, max]. Seeds and
//! case counts: handclay-fuzz's docs; `scripts/fuzz.sh` runs these for long.

use handclay_fuzz::{check, toml_text};
use handclay_ipc_types::{HandPoseMsg, TrackingState};
use handclay_robot_bridge::mapping::{Bridge, Mapping, MAX_JOINTS};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;
use proptest::test_runner::TestCaseError;

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 8000;

const GRIPPER: &str = include_str!("../../../config/robots/gripper.toml");
const FIVE_FINGER: &str = include_str!("../../../config/robots/five-finger.toml");

/// A pose as the bridge may get it: tracking or not, any fingers seen, joint values and
/// keypoints that are ordinary, extreme or not numbers.
#[derive(Clone, Debug)]
struct Pose {
    tracking: bool,
    observed: u32,
    value: f64,
    /// Added to every joint and keypoint coordinate, scaled by its index (so they differ).
    step: f64,
    at_ns: u64,
}

fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -200.0f64..200.0,
        1 => select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e308, -1e308]),
    ]
}

fn poses() -> impl Strategy<Value = Vec<Pose>> {
    // Timestamps: the same instant twice, earlier than the last, or ordinary steps.
    let at = prop_oneof![
        select(vec![0u64, 1, 20_000_000, u64::MAX]),
        0u64..200_000_000
    ];
    let pose = (any::<bool>(), 0u32..32, number(), number(), at).prop_map(
        |(tracking, observed, value, step, at_ns)| Pose {
            tracking,
            observed,
            value,
            step,
            at_ns,
        },
    );
    vec(pose, 1..6)
}

fn message(p: &Pose, sequence: u64) -> HandPoseMsg {
    let mut m = HandPoseMsg::zeroed();
    m.sequence = sequence;
    m.tracking_state = if p.tracking {
        TrackingState::Tracking as u32
    } else {
        0
    };
    m.observed = p.observed;
    for (i, d) in m.dof.iter_mut().enumerate() {
        *d = p.value + p.step * i as f64;
    }
    for (i, k) in m.keypoints.iter_mut().enumerate() {
        *k = [p.value, p.step * i as f64, -p.value];
    }
    m
}

/// What an accepted mapping promises (Mapping::parse), and that the bridge it makes commands
/// finite values within [min, max] whatever it is fed.
fn mapping_ok(text: &str, feed: &[Pose]) -> Result<bool, TestCaseError> {
    let Ok(m) = Mapping::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    prop_assert!(m.rate_hz.is_finite() && m.rate_hz > 0.0 && m.rate_hz <= 10_000.0);
    prop_assert!(!m.joints.is_empty() && m.joints.len() <= MAX_JOINTS);
    for j in &m.joints {
        prop_assert!(
            j.min.is_finite() && j.max.is_finite() && j.min < j.max,
            "{j:?}"
        );
        prop_assert!(j.scale.is_finite() && j.offset.is_finite() && !j.sources.is_empty());
        prop_assert!(j.max_rate > 0.0, "{j:?}");
        prop_assert!(
            j.rest.is_finite() && j.min <= j.rest && j.rest <= j.max,
            "{j:?}"
        );
    }
    let mut bridge = Bridge::new(m.clone());
    for (i, p) in feed.iter().enumerate() {
        let _ = bridge.due(p.at_ns);
        let c = bridge.step(&message(p, i as u64), p.at_ns);
        prop_assert_eq!(c.values.len(), m.joints.len());
        for (v, j) in c.values.iter().zip(&m.joints) {
            prop_assert!(v.is_finite() && j.min <= *v && *v <= j.max, "{v} for {j:?}");
        }
    }
    Ok(true)
}

#[test]
fn mapping_arbitrary_text() {
    check(
        "mapping_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| mapping_ok(&t, &[]),
    );
}

#[test]
fn mapping_soup() {
    let inputs = (toml_text::soup(FIVE_FINGER, &[], 48), poses());
    check("mapping_soup", CASES, inputs, |(t, feed)| {
        mapping_ok(&t, &feed)
    });
}

#[test]
fn mapping_mutated() {
    let extra = [
        "\"dof:index_pip\"",
        "\"distance:thumb_tip:index_tip\"",
        "\"distance:wrist\"",
        "\"dof:\"",
        "[\"thumb\", \"toe\"]",
        "[\"dof:index_pip\", \"dof:ring_pip\"]",
    ];
    let text = prop_oneof![
        toml_text::mutated(GRIPPER, &extra, 4),
        toml_text::mutated(FIVE_FINGER, &extra, 4),
    ];
    check("mapping_mutated", CASES, (text, poses()), |(t, feed)| {
        mapping_ok(&t, &feed)
    })
    .expect_accepted("mapping_mutated");
}
