//! The mapping from the hand to the robot, and the commands it gives pose by pose.
//!
//! A joint's command is `offset + scale × Σ sources` (a source is a DOF in degrees or mm, or
//! the distance in mm between two keypoints), clamped to the robot's `[min, max]`, and moved at
//! most `max_rate` per second towards it. While the pose is lost, or a finger the joint
//! `needs` is unseen by every camera, the joint holds its last command: a robot must not
//! follow a guess.

use handclay_config::pose::DOF_NAMES;
use handclay_geometry::hand::skeleton::KEYPOINT_NAMES;
use handclay_ipc_types::{HandPoseMsg, CHAINS};
use serde::Deserialize;
use std::path::Path;

/// Joints a robot may have (the command message's capacity).
pub const MAX_JOINTS: usize = 16;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MappingFile {
    robot: String,
    rate_hz: Option<f64>,
    joint: Vec<JointFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    name: String,
    source: Option<String>,
    sources: Option<Vec<String>>,
    scale: Option<f64>,
    offset: Option<f64>,
    min: f64,
    max: f64,
    max_rate: Option<f64>,
    needs: Option<Vec<String>>,
    rest: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source {
    Dof(usize),
    Distance(usize, usize),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub sources: Vec<Source>,
    pub scale: f64,
    pub offset: f64,
    pub min: f64,
    pub max: f64,
    /// Largest change per second (infinite: none).
    pub max_rate: f64,
    /// Chain bits (`CHAINS`) that must be observed.
    pub needs: u32,
    /// The command before any pose was trusted.
    pub rest: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Mapping {
    pub robot: String,
    pub rate_hz: f64,
    pub joints: Vec<Joint>,
}

#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    #[error("{origin}: {msg}")]
    Invalid { origin: String, msg: String },
    #[error("{0}: {1}")]
    Read(String, std::io::Error),
}

fn source(s: &str) -> Result<Source, String> {
    if let Some(name) = s.strip_prefix("dof:") {
        let i = DOF_NAMES
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| format!("unknown DOF '{name}' (known: {})", DOF_NAMES.join(", ")))?;
        return Ok(Source::Dof(i));
    }
    if let Some(rest) = s.strip_prefix("distance:") {
        let (a, b) = rest
            .split_once(':')
            .ok_or_else(|| format!("'{s}': expected distance:KEYPOINT:KEYPOINT"))?;
        let k = |n: &str| {
            KEYPOINT_NAMES.iter().position(|k| *k == n).ok_or_else(|| {
                format!(
                    "unknown keypoint '{n}' (known: {})",
                    KEYPOINT_NAMES.join(", ")
                )
            })
        };
        return Ok(Source::Distance(k(a)?, k(b)?));
    }
    Err(format!(
        "source '{s}': expected dof:NAME or distance:KEYPOINT:KEYPOINT"
    ))
}

impl Mapping {
    pub fn load(path: &Path) -> Result<Self, MappingError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| MappingError::Read(path.display().to_string(), e))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, MappingError> {
        let bad = |msg: String| MappingError::Invalid {
            origin: origin.to_string(),
            msg,
        };
        let f: MappingFile = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let rate_hz = f.rate_hz.unwrap_or(50.0);
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0) {
            return Err(bad(format!(
                "rate_hz = {rate_hz}: expected 0 < rate_hz ≤ 10000"
            )));
        }
        if f.joint.is_empty() || f.joint.len() > MAX_JOINTS {
            return Err(bad(format!(
                "{} joints: expected 1 to {MAX_JOINTS}",
                f.joint.len()
            )));
        }
        let mut joints = Vec::new();
        for j in f.joint {
            let at = |m: String| bad(format!("joint '{}': {m}", j.name));
            let names: Vec<String> = match (&j.source, &j.sources) {
                (Some(s), None) => vec![s.clone()],
                (None, Some(v)) if !v.is_empty() => v.clone(),
                _ => {
                    return Err(at(
                        "give exactly one of source = \"…\" or sources = [\"…\", …]".into(),
                    ))
                }
            };
            let sources = names
                .iter()
                .map(|s| source(s))
                .collect::<Result<Vec<_>, _>>()
                .map_err(at)?;
            let scale = j.scale.unwrap_or(1.0);
            let offset = j.offset.unwrap_or(0.0);
            let max_rate = j.max_rate.unwrap_or(f64::INFINITY);
            if !(j.min.is_finite() && j.max.is_finite() && j.min < j.max) {
                return Err(at(format!(
                    "min = {}, max = {}: expected finite min < max",
                    j.min, j.max
                )));
            }
            if !(scale.is_finite() && offset.is_finite()) {
                return Err(at("scale and offset must be finite".into()));
            }
            if max_rate.is_nan() || max_rate <= 0.0 {
                return Err(at(format!("max_rate = {max_rate}: expected > 0")));
            }
            let mut needs = 0;
            for n in j.needs.unwrap_or_default() {
                let c = CHAINS.iter().position(|c| *c == n).ok_or_else(|| {
                    at(format!(
                        "needs '{n}': expected one of {}",
                        CHAINS.join(", ")
                    ))
                })?;
                needs |= 1 << c;
            }
            let rest = j.rest.unwrap_or(0.0).clamp(j.min, j.max);
            if !rest.is_finite() {
                return Err(at("rest must be finite".into()));
            }
            joints.push(Joint {
                name: j.name,
                sources,
                scale,
                offset,
                min: j.min,
                max: j.max,
                max_rate,
                needs,
                rest,
            });
        }
        Ok(Mapping {
            robot: f.robot,
            rate_hz,
            joints,
        })
    }
}

/// Why a command holds a joint (or all of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Following the hand.
    Live,
    /// The pose is not trusted.
    Lost,
    /// A finger the joint needs is unseen.
    Unobserved,
    /// The source is not finite.
    NotFinite,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    pub sequence: u64,
    pub values: Vec<f64>,
    pub holds: Vec<Hold>,
    /// Joints whose target was outside [min, max] (clamped) or moved less than asked (rate).
    pub clamped: u32,
    pub rate_limited: u32,
}

/// The mapping's state between poses.
pub struct Bridge {
    pub mapping: Mapping,
    values: Vec<f64>,
    last_ns: Option<u64>,
}

impl Bridge {
    pub fn new(mapping: Mapping) -> Self {
        let values = mapping.joints.iter().map(|j| j.rest).collect();
        Bridge {
            mapping,
            values,
            last_ns: None,
        }
    }

    /// Whether a command is due at `now_ns` (at most `rate_hz`).
    pub fn due(&self, now_ns: u64) -> bool {
        self.last_ns
            .is_none_or(|l| now_ns.saturating_sub(l) as f64 >= 1e9 / self.mapping.rate_hz)
    }

    /// The command for `pose` at `now_ns`.
    pub fn step(&mut self, pose: &HandPoseMsg, now_ns: u64) -> Command {
        let dt = self
            .last_ns
            .map(|l| now_ns.saturating_sub(l) as f64 * 1e-9)
            .unwrap_or(0.0);
        let first = self.last_ns.is_none();
        self.last_ns = Some(now_ns);
        let mut c = Command {
            sequence: pose.sequence,
            values: Vec::with_capacity(self.values.len()),
            holds: Vec::with_capacity(self.values.len()),
            clamped: 0,
            rate_limited: 0,
        };
        for (i, j) in self.mapping.joints.iter().enumerate() {
            let hold = if !pose.is_tracking() {
                Hold::Lost
            } else if pose.observed & j.needs != j.needs {
                Hold::Unobserved
            } else {
                Hold::Live
            };
            let raw = j.offset
                + j.scale
                    * j.sources
                        .iter()
                        .map(|s| match *s {
                            Source::Dof(d) => pose.dof[d],
                            Source::Distance(a, b) => {
                                let (p, q) = (pose.keypoints[a], pose.keypoints[b]);
                                ((p[0] - q[0]).powi(2)
                                    + (p[1] - q[1]).powi(2)
                                    + (p[2] - q[2]).powi(2))
                                .sqrt()
                            }
                        })
                        .sum::<f64>();
            let hold = if hold == Hold::Live && !raw.is_finite() {
                Hold::NotFinite
            } else {
                hold
            };
            if hold == Hold::Live {
                let target = raw.clamp(j.min, j.max);
                if target != raw {
                    c.clamped |= 1 << i;
                }
                // The first command goes straight to the hand (there is no "last" to move from).
                // No rate limit is an infinite step even when no time has passed (inf × 0 is
                // NaN, and clamping to NaN panicked: found by fuzzing).
                let step = if first || j.max_rate.is_infinite() {
                    f64::INFINITY
                } else {
                    j.max_rate * dt
                };
                let moved = (target - self.values[i]).clamp(-step, step);
                // Reached: the target itself, as `last + (target - last)` may round one ulp
                // past it and outside [min, max] (found by fuzzing: -90.00000000000001).
                if moved == target - self.values[i] {
                    self.values[i] = target;
                } else {
                    c.rate_limited |= 1 << i;
                    self.values[i] = (self.values[i] + moved).clamp(j.min, j.max);
                }
            }
            c.values.push(self.values[i]);
            c.holds.push(hold);
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gripper() -> Mapping {
        Mapping::parse(
            include_str!("../../../config/robots/gripper.toml"),
            "gripper.toml",
        )
        .unwrap()
    }

    fn pose(open_mm: f64, tracking: bool, observed: u32) -> HandPoseMsg {
        let mut m = HandPoseMsg::zeroed();
        m.tracking_state = tracking as u32;
        m.observed = observed;
        m.keypoints[4] = [0.0, 0.0, 0.0]; // thumb tip
        m.keypoints[9] = [open_mm, 0.0, 0.0]; // index tip
        m
    }

    #[test]
    fn shipped_mappings_parse() {
        let g = gripper();
        assert_eq!(g.joints.len(), 1);
        assert_eq!(g.joints[0].sources, vec![Source::Distance(4, 9)]);
        let h = Mapping::parse(
            include_str!("../../../config/robots/five-finger.toml"),
            "five-finger.toml",
        )
        .unwrap();
        assert_eq!(h.joints.len(), 7);
    }

    #[test]
    fn commands_are_clamped_rate_limited_and_held() {
        let mut b = Bridge::new(gripper());
        let ms = 1_000_000u64;
        // First trusted pose: straight to the target (60 − 15 = 45 mm).
        let c = b.step(&pose(60.0, true, 0b11), 0);
        assert_eq!(c.values, vec![45.0]);
        assert_eq!(c.holds, vec![Hold::Live]);
        // A jump to 200 mm: clamped to 85, and 20 ms at 400 mm/s moves at most 8 mm.
        let c = b.step(&pose(200.0, true, 0b11), 20 * ms);
        assert!((c.values[0] - 53.0).abs() < 1e-9, "{:?}", c.values);
        assert_eq!((c.clamped, c.rate_limited), (1, 1));
        // Lost: the last command is held, whatever the (stale) pose says.
        let c = b.step(&pose(0.0, false, 0b11), 40 * ms);
        assert_eq!((c.values[0], c.holds[0]), (53.0, Hold::Lost));
        // The index unseen: held too.
        let c = b.step(&pose(0.0, true, 0b01), 60 * ms);
        assert_eq!((c.values[0], c.holds[0]), (53.0, Hold::Unobserved));
        // NaN in the pose: held, never sent.
        let c = b.step(&pose(f64::NAN, true, 0b11), 80 * ms);
        assert_eq!((c.values[0], c.holds[0]), (53.0, Hold::NotFinite));
        // Seen again, closing: rate-limited down towards 0.
        let c = b.step(&pose(0.0, true, 0b11), 100 * ms);
        assert!((c.values[0] - 45.0).abs() < 1e-9);
        assert!(b.due(120 * ms) && !b.due(105 * ms));
    }

    #[test]
    fn no_rate_limit_and_no_time_passed_is_no_panic() {
        // mapping_mutated's minimal input: gripper.toml with `max_rate = inf` (as when it is
        // left out), a lost pose at u64::MAX ns, then a tracked one at 0 (dt = 0).
        let text = include_str!("../../../config/robots/gripper.toml")
            .replace("max_rate = 400.0", "max_rate = inf");
        for text in [text.clone(), text.replace("max_rate = inf", "")] {
            let mut b = Bridge::new(Mapping::parse(&text, "gripper.toml").unwrap());
            b.step(&pose(0.0, false, 0), u64::MAX);
            let c = b.step(&pose(60.0, true, 0b11), 0);
            assert_eq!((c.values[0], c.holds[0]), (45.0, Hold::Live));
            let c = b.step(&pose(30.0, true, 0b11), 0);
            assert_eq!(c.values[0], 15.0);
        }
    }

    #[test]
    fn commands_never_round_past_the_range() {
        // mapping_mutated's minimal input, five-finger.toml's wrist roll (min -90, max 90,
        // 360°/s): a lost pose at 1 ns, then wrist_rz = 27 × -43.938479570951195 (clamped to
        // -90) at 6258027 ns, 27 × 195.99565046818645 (90) at 141769331 ns and
        // 27 × -29.09274588428384 (-90) at u64::MAX ns: the last command was
        // 46.53118008 + (-90 - 46.53118008) = -90.00000000000001.
        let m = Mapping::parse(
            include_str!("../../../config/robots/five-finger.toml"),
            "five-finger.toml",
        )
        .unwrap();
        let roll = m
            .joints
            .iter()
            .position(|j| j.name == "wrist_roll_deg")
            .unwrap();
        let mut b = Bridge::new(m);
        let at = |tracking: bool, step: f64| {
            let mut p = pose(0.0, tracking, 0);
            p.dof[27] = 27.0 * step;
            p
        };
        b.step(&at(false, 0.0), 1);
        b.step(&at(true, -43.938479570951195), 6_258_027);
        b.step(&at(true, 195.99565046818645), 141_769_331);
        let c = b.step(&at(true, -29.09274588428384), u64::MAX);
        assert_eq!((c.values[roll], c.rate_limited & 1 << roll), (-90.0, 0));
    }

    #[test]
    fn bad_mappings_are_refused_clearly() {
        for (text, want) in [
            ("robot='r'\n[[joint]]\nname='a'\nsource='dof:nope'\nmin=0\nmax=1", "unknown DOF 'nope'"),
            ("robot='r'\n[[joint]]\nname='a'\nsource='dof:index_pip'\nmin=1\nmax=0", "min < max"),
            ("robot='r'\n[[joint]]\nname='a'\nmin=0\nmax=1", "exactly one of source"),
            ("robot='r'\n[[joint]]\nname='a'\nsource='distance:wrist'\nmin=0\nmax=1", "distance:KEYPOINT:KEYPOINT"),
            ("robot='r'\n[[joint]]\nname='a'\nsource='dof:index_pip'\nmin=0\nmax=1\nneeds=['toe']", "needs 'toe'"),
            ("robot='r'\nrate_hz=nan\n[[joint]]\nname='a'\nsource='dof:index_pip'\nmin=0\nmax=1", "rate_hz"),
            ("robot='r'\njoint=[]", "0 joints"),
            ("robot='r'\nbogus=1\n[[joint]]\nname='a'\nsource='dof:index_pip'\nmin=0\nmax=1", "bogus"),
        ] {
            let e = Mapping::parse(text, "m.toml").unwrap_err().to_string();
            assert!(e.contains(want) && e.starts_with("m.toml"), "{e}");
        }
    }
}
