//! Scripted hand motions for the clay demo (`config/sequences/clay-*.toml`).
//!
//! ```toml
//! name = "fingers"
//! tools = "fingers"            # or "palm"
//! wheel_deg_per_step = 0.0     # potter's wheel, degrees per step (thesis: 2)
//! [base]                       # joint values every key starts from (DOF names, as pose files)
//! index_mp_flex = 60.0
//! [[key]]
//! name = "above"
//! steps = 0                    # steps taken to reach this key from the previous one
//! wrist_tz = 10.0
//! ```
//! Keys are poses like pose-file entries (missing joints: the flat hand's, wrist: the hand's
//! home; a DIP left out follows 2/3 PIP); between keys the joint values are blended linearly.

use crate::config::ToolsConfig;
use crate::tools::{check_pose, hand_tools, Primitive, ToolKind};
use crate::ClayError;
use handclay_config::hand::HandSpec;
use handclay_config::pose::{dof_index, PoseEntry};
use handclay_config::{parse_toml, read_text, ConfigError};
use handclay_geometry::hand::{HandModel, HandPose};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

pub const FINGERS: &str = include_str!("../../../config/sequences/clay-fingers.toml");
pub const PALM: &str = include_str!("../../../config/sequences/clay-palm.toml");
pub const WHEEL: &str = include_str!("../../../config/sequences/clay-wheel.toml");

/// Steps a sequence may take as written (the keys' `steps` added up): a clay step takes
/// milliseconds, and [`Sequence::poses`] holds a pose per step.
pub const MAX_STEPS: usize = 100_000;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sequence {
    pub name: String,
    #[serde(default)]
    pub note: Option<String>,
    pub tools: ToolKind,
    #[serde(default)]
    pub wheel_deg_per_step: f64,
    #[serde(default)]
    pub base: BTreeMap<String, f64>,
    pub key: Vec<Key>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct Key {
    pub name: String,
    #[serde(default)]
    pub steps: usize,
    #[serde(flatten)]
    pub values: BTreeMap<String, f64>,
}

impl Sequence {
    /// The shipped sequence for a demo mode: fingers, palm or wheel.
    pub fn shipped(mode: &str) -> Option<Self> {
        let (text, name) = match mode {
            "fingers" => (FINGERS, "clay-fingers"),
            "palm" => (PALM, "clay-palm"),
            "wheel" => (WHEEL, "clay-wheel"),
            _ => return None,
        };
        Some(
            Self::parse(text, &format!("embedded:sequences/{name}.toml"))
                .expect("shipped sequences are valid"),
        )
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&read_text(path)?, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let s: Sequence = parse_toml(text, origin)?;
        if s.key.is_empty() {
            return Err(ConfigError::invalid(
                origin,
                "key",
                "expected at least one [[key]]",
            ));
        }
        if !s.wheel_deg_per_step.is_finite() {
            return Err(ConfigError::invalid(
                origin,
                "wheel_deg_per_step",
                "expected a number",
            ));
        }
        let check = |what: String, values: &BTreeMap<String, f64>| {
            for (k, v) in values {
                if dof_index(k).is_none() {
                    return Err(ConfigError::invalid(
                        origin,
                        format!("{what}.{k}"),
                        "unknown joint (see `handclay hand joints`) or key",
                    ));
                }
                let max = handclay_config::pose::MAX_VALUE;
                if !(v.is_finite() && v.abs() <= max) {
                    return Err(ConfigError::invalid(
                        origin,
                        format!("{what}.{k}"),
                        format!("{v}: expected a finite number of at most {max:e} (mm or °)"),
                    ));
                }
            }
            Ok(())
        };
        check("base".into(), &s.base)?;
        for k in &s.key {
            check(format!("key '{}'", k.name), &k.values)?;
        }
        // Bounded, and added up without overflow (found by fuzzing: a key's `steps` near
        // i64::MAX made `poses` ask for 5.6e18 bytes, a pose per step, and abort).
        let total = s
            .key
            .iter()
            .skip(1)
            .try_fold(0usize, |t, k| t.checked_add(k.steps));
        if total.is_none_or(|t| t > MAX_STEPS) {
            return Err(ConfigError::invalid(
                origin,
                "key.steps",
                format!("the keys take more than {MAX_STEPS} steps in all"),
            ));
        }
        if s.key.iter().skip(1).all(|k| k.steps == 0) && s.key.len() > 1 {
            return Err(ConfigError::invalid(
                origin,
                "key.steps",
                "no key takes any steps",
            ));
        }
        Ok(s)
    }

    /// Steps the sequence takes as written.
    pub fn natural_steps(&self) -> usize {
        self.key.iter().skip(1).map(|k| k.steps).sum()
    }

    /// The key poses.
    pub fn key_poses(&self, spec: &HandSpec) -> Result<Vec<HandPose>, ClayError> {
        self.key
            .iter()
            .map(|k| {
                let mut values = self.base.clone();
                values.extend(k.values.iter().map(|(a, b)| (a.clone(), *b)));
                let entry = PoseEntry {
                    name: k.name.clone(),
                    note: None,
                    values,
                };
                let p = HandPose::from_entry(spec, &entry, true);
                check_pose(&p, &format!(" (key '{}')", k.name))?;
                Ok(p)
            })
            .collect()
    }

    /// Poses for `steps` steps (plus the starting pose), resampling the key timeline evenly;
    /// `None` takes the sequence's own step count.
    /// `poses` for `model`'s hand, and the sequence's tools at each.
    pub fn tool_poses(
        &self,
        model: &HandModel,
        steps: Option<usize>,
        cfg: &ToolsConfig,
    ) -> Result<(Vec<HandPose>, Vec<Vec<Primitive>>), ClayError> {
        let poses = self.poses(&model.spec, steps)?;
        let tools = poses
            .iter()
            .map(|p| hand_tools(model, p, self.tools, cfg))
            .collect::<Result<_, _>>()?;
        Ok((poses, tools))
    }

    pub fn poses(&self, spec: &HandSpec, steps: Option<usize>) -> Result<Vec<HandPose>, ClayError> {
        let keys = self.key_poses(spec)?;
        let total = self.natural_steps();
        let n = steps.unwrap_or(total).max(1);
        let mut times = vec![0.0];
        for k in self.key.iter().skip(1) {
            times.push(times.last().unwrap() + k.steps as f64);
        }
        let mut out = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let t = if total == 0 {
                0.0
            } else {
                i as f64 * total as f64 / n as f64
            };
            // Last key whose time is ≤ t.
            let j = times.iter().rposition(|&x| x <= t).unwrap_or(0);
            if j + 1 >= keys.len() || times[j + 1] == times[j] {
                out.push(keys[j.min(keys.len() - 1)]);
                continue;
            }
            let s = (t - times[j]) / (times[j + 1] - times[j]);
            let mut p = keys[j];
            for (d, (a, b)) in p
                .dof
                .iter_mut()
                .zip(keys[j].dof.iter().zip(&keys[j + 1].dof))
            {
                *d = a + (b - a) * s;
            }
            out.push(p);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by `scripts/fuzz.sh` (seed 0x6bda9080755a747c): keys at x = 1.8e308 and -2.7e301
    /// are finite, but the poses between them were not.
    #[test]
    fn values_beyond_any_hand_are_refused() {
        let palm = include_str!("../../../config/sequences/clay-palm.toml");
        let huge = palm.replacen("wrist_tx = -42.5", "wrist_tx = 1.7976931348623157e308", 1);
        assert_ne!(huge, palm);
        let e = Sequence::parse(&huge, "s.toml").unwrap_err().to_string();
        assert!(e.contains("wrist_tx") && e.contains("at most"), "{e}");
        let s = Sequence::parse(palm, "s.toml").unwrap();
        let spec = HandSpec::default_adult();
        assert!(s
            .poses(&spec, None)
            .unwrap()
            .iter()
            .all(|p| p.dof.iter().all(|v| v.is_finite())));
    }

    #[test]
    fn steps_are_bounded() {
        let with = |press: &str, lift: &str| {
            FINGERS
                .replacen("steps = 8", &format!("steps = {press}"), 1)
                .replacen("steps = 6", &format!("steps = {lift}"), 1)
        };
        assert!(Sequence::parse(&with("8", "6"), "s.toml").is_ok());
        // The rest of the keys take 40 steps.
        assert!(Sequence::parse(&with(&(MAX_STEPS - 46).to_string(), "6"), "s.toml").is_ok());
        for (press, lift) in [
            ("99961", "6"),
            ("9223372036854775807", "6"),
            ("9223372036854775807", "9223372036854775807"),
        ] {
            let e = Sequence::parse(&with(press, lift), "s.toml").unwrap_err();
            assert!(e.to_string().contains("key.steps"), "{press}: {e}");
        }
    }
}
