//! Fuzzing the clay's files (issue 12): the clay config and the scripted sequences, given
//! arbitrary text, TOML soup or mutations of the shipped files, return a clear error or a
//! value that keeps every promise of their validation — never a panic — and an accepted
//! sequence gives its poses without panicking. Seeds and case counts: handclay-fuzz's docs;
//! `scripts/fuzz.sh` runs these for long.

use handclay_clay::config::{ClayConfig, LatticeShape, DEFAULT_TOML};
use handclay_clay::sequence::{self, Sequence};
use handclay_config::hand::HandSpec;
use handclay_config::pose::dof_index;
use handclay_fuzz::{check, toml_text};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 8000;

/// What an accepted clay config promises (ClayConfig::validate), and that it writes back.
fn config_ok(text: &str) -> Result<bool, TestCaseError> {
    let Ok(c) = ClayConfig::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    let l = &c.lattice;
    if l.shape == LatticeShape::Cube {
        prop_assert!((1..=64).contains(&l.per_face));
        prop_assert!(l.half_size.is_finite() && l.half_size > 0.0);
    } else {
        prop_assert!(l.obj.is_some());
    }
    prop_assert!(l.levels <= 4 && l.centre.iter().all(|v| v.is_finite()));
    let t = &c.tools;
    prop_assert!(t.spatula_half_thickness.is_finite() && t.spatula_half_thickness > 0.0);
    prop_assert!(t.radius_scale.is_finite() && t.radius_scale > 0.0);
    let s = &c.solver;
    prop_assert!(s.truncate > 0.0 && s.truncate < 1.0 && (1..=16).contains(&s.passes));
    let v = &c.volume;
    prop_assert!(v.tolerance > 0.0 && v.tolerance < 0.1);
    // Session files carry the config as TOML: it must write and read back as itself.
    let written = toml::to_string(&c);
    prop_assert!(written.is_ok(), "does not serialise: {written:?}");
    let again = ClayConfig::parse(&written.unwrap(), "again.toml").ok();
    prop_assert_eq!(again.as_ref(), Some(&c), "does not round-trip");
    Ok(true)
}

#[test]
fn clay_config_arbitrary_text() {
    check(
        "clay_config_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| config_ok(&t),
    );
}

#[test]
fn clay_config_soup() {
    check(
        "clay_config_soup",
        CASES,
        toml_text::soup(DEFAULT_TOML, &[], 48),
        |t| config_ok(&t),
    );
}

#[test]
fn clay_config_mutated() {
    let extra = ["\"obj\"", "\"cube\"", "\"lattice.obj\""];
    let inputs = toml_text::mutated(DEFAULT_TOML, &extra, 4);
    check("clay_config_mutated", CASES, inputs, |t| config_ok(&t))
        .expect_accepted("clay_config_mutated");
}

/// What an accepted sequence promises: keys, known joints, finite values, steps within
/// bounds; and its poses come out (or a clear error does) at any resampling.
fn sequence_ok(text: &str, spec: &HandSpec) -> Result<bool, TestCaseError> {
    let Ok(s) = Sequence::parse(text, "fuzz.toml") else {
        return Ok(false);
    };
    prop_assert!(!s.key.is_empty() && s.wheel_deg_per_step.is_finite());
    let values = s.key.iter().flat_map(|k| &k.values).chain(&s.base);
    for (k, v) in values {
        prop_assert!(dof_index(k).is_some() && v.is_finite(), "{k} = {v}");
    }
    prop_assert!(
        s.natural_steps() <= sequence::MAX_STEPS,
        "{} steps",
        s.natural_steps()
    );
    for steps in [None, Some(0), Some(1), Some(7)] {
        if let Ok(poses) = s.poses(spec, steps) {
            let n = steps.unwrap_or(s.natural_steps()).max(1);
            prop_assert_eq!(poses.len(), n + 1);
            prop_assert!(poses.iter().all(|p| p.dof.iter().all(|v| v.is_finite())));
        }
    }
    Ok(true)
}

fn sequence_seeds() -> impl Strategy<Value = String> {
    let extra = ["\"palm\"", "\"fingers\"", "\"hammer\""];
    prop_oneof![
        toml_text::mutated(sequence::FINGERS, &extra, 4),
        toml_text::mutated(sequence::PALM, &extra, 4),
        toml_text::mutated(sequence::WHEEL, &extra, 4),
    ]
}

#[test]
fn sequence_arbitrary_text() {
    let spec = HandSpec::default_adult();
    check(
        "sequence_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| sequence_ok(&t, &spec),
    );
}

#[test]
fn sequence_soup() {
    let spec = HandSpec::default_adult();
    let inputs = toml_text::soup(sequence::FINGERS, &[], 48);
    check("sequence_soup", CASES, inputs, |t| sequence_ok(&t, &spec));
}

#[test]
fn sequence_mutated() {
    let spec = HandSpec::default_adult();
    check("sequence_mutated", CASES, sequence_seeds(), |t| {
        sequence_ok(&t, &spec)
    })
    .expect_accepted("sequence_mutated");
}
