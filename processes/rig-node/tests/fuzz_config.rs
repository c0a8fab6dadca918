//! Fuzzing the rig's config file (issue 12): `RigConfig::parse` given arbitrary text, TOML soup
//! or mutations of the embedded default returns a clear error or a config that keeps every
//! promise of its validation and writes back as itself (the supervisor hands its children the
//! config through `to_toml`) — never a panic, a hang or a huge read. Paths resolve against a
//! scratch folder holding a rig file, a clay config and a PNG folder, and the mutator also
//! puts in paths that name devices and folders. Seeds and case counts: handclay-fuzz's docs;
//! `scripts/fuzz.sh` runs these for long.

use handclay_fuzz::{check, toml_text};
use handclay_geometry::image::Mask;
use handclay_rig_node::config::{RigConfig, DEFAULT_TOML, LEVELS};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::path::{Path, PathBuf};

/// Cases per property in CI (the whole fuzz suite takes about 10 s of CPU).
const CASES: u32 = 8000;

/// Values the mutator puts in, besides the generic ones: names the config knows, files in the
/// scratch folder, and paths that must be refused, not read (a device, the root folder).
const EXTRA: &[&str] = &[
    "\"rig.toml\"",
    "\"clay.toml\"",
    "\"frames\"",
    "\"missing/x.toml\"",
    "\"/dev/zero\"",
    "\"/dev/null\"",
    "\"/\"",
    "\".\"",
    "\"\"",
    "\"poly20\"",
    "\"ortho3\"",
    "\"png\"",
    "\"sim\"",
    "\"always\"",
    "\"never\"",
    "\"on-failure\"",
    "\"lm-voxels\"",
    "\"thesis\"",
    "\"out.ply\"",
    "\"out.STL\"",
    "\"nowhere/out.obj\"",
    "\"rec/{run}.mcap\"",
    "[\"clay\", \"fit\", \"carve\", \"capture\", \"fit\"]",
    "[\"capture\", \"carve\", \"fit\", \"clay\"]",
];

/// The scratch folder: a rig file, a clay config, and a PNG folder matching the default rig.
struct Base(PathBuf);

impl Base {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("handclay-fuzz-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("rig.toml"), handclay_config::embedded::RIG_THESIS4).unwrap();
        std::fs::write(dir.join("clay.toml"), handclay_clay::config::DEFAULT_TOML).unwrap();
        let mask = Mask::new(640, 480);
        for cam in ["front", "side", "top", "front45"] {
            std::fs::create_dir_all(dir.join("frames").join(cam)).unwrap();
            mask.write_png(&dir.join("frames").join(cam).join("0000.png"))
                .unwrap();
        }
        Base(dir)
    }
}

impl Drop for Base {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What an accepted config promises (RigConfig::validate), and that it writes back as itself.
fn config_ok(text: &str, base: &Path) -> Result<bool, TestCaseError> {
    let Ok(c) = RigConfig::parse(text, "fuzz.toml", Some(base)) else {
        return Ok(false);
    };
    prop_assert!(LEVELS.contains(&c.rig.level));
    let cams = c.cameras();
    prop_assert!(cams.is_ok(), "accepted, but its cameras fail: {cams:?}");
    let cams = cams.unwrap();
    prop_assert!(!cams.is_empty() && cams.len() <= handclay_ipc_types::MAX_CAMERAS);
    prop_assert!(cams
        .iter()
        .all(|k| (k.width, k.height) == (cams[0].width, cams[0].height)));
    prop_assert!(cams.iter().all(|k| k.p.iter().all(|v| v.is_finite())));
    let cap = &c.capture;
    prop_assert!(cap.rate_hz.is_finite() && (0.0..=10_000.0).contains(&cap.rate_hz));
    for v in [cap.motion_step_deg, cap.motion_step_mm, cap.playback_fps] {
        prop_assert!(v.is_finite() && v > 0.0, "{v}");
    }
    prop_assert!(cap.dropout_period == 0 || cap.dropout_frames < cap.dropout_period);
    prop_assert!(handclay_fit::Method::parse(&c.fit.method).is_some());
    let again = RigConfig::parse(&c.to_toml(), "again.toml", Some(base)).ok();
    prop_assert_eq!(again.as_ref(), Some(&c), "does not round-trip");
    Ok(true)
}

#[test]
fn rig_config_arbitrary_text() {
    let base = Base::new("arbitrary");
    check(
        "rig_config_arbitrary_text",
        CASES,
        toml_text::arbitrary(512),
        |t| config_ok(&t, &base.0),
    );
}

#[test]
fn rig_config_soup() {
    let base = Base::new("soup");
    check(
        "rig_config_soup",
        CASES,
        toml_text::soup(DEFAULT_TOML, EXTRA, 32),
        |t| config_ok(&t, &base.0),
    );
}

#[test]
fn rig_config_mutated() {
    let base = Base::new("mutated");
    let inputs = toml_text::mutated(DEFAULT_TOML, EXTRA, 4);
    check("rig_config_mutated", CASES, inputs, |t| {
        config_ok(&t, &base.0)
    })
    .expect_accepted("rig_config_mutated");
}
