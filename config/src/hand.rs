//! The hand dimensions file: link lengths, skin cross-sections and joint ranges of one hand.
//!
//! Frame of the hand (right hand): origin at the wrist centre, x distal (towards the fingertips),
//! y radial (towards the thumb), z dorsal (out of the back of the hand). Lengths in mm, angles in
//! degrees relative to the open flat hand.

use crate::{parse_toml, read_text, ConfigError};
use serde::Deserialize;
use std::path::Path;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    pub name: String,
    /// Where the wrist centre sits in the world when a pose gives no wrist translation (mm).
    pub home_wrist: [f64; 3],
    pub palm: Palm,
    pub thumb: Thumb,
    /// Index, middle, ring, little, in that order.
    pub finger: Vec<Finger>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Palm {
    /// Wrist to the MP line along x.
    pub length: f64,
    /// Across the four MP joints (y).
    pub width: f64,
    pub thickness: f64,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Skin width (across the finger) and thickness (palm to back) at the base and at the tip.
    pub base: [f64; 2],
    pub tip: [f64; 2],
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Finger {
    pub name: String,
    /// MP joint set back from the palm's distal edge (mm, along x): the little finger's is larger.
    pub mp_setback: f64,
    pub metacarpal: f64,
    pub proximal: f64,
    pub middle: f64,
    pub distal: f64,
    /// +1: positive abduction turns the finger towards the thumb; −1: away from it.
    pub abduction_sign: f64,
    pub section: Section,
    pub range: FingerRange,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FingerRange {
    pub cm: [f64; 2],
    pub mp_abd: [f64; 2],
    pub mp_flex: [f64; 2],
    pub pip: [f64; 2],
    pub dip: [f64; 2],
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Thumb {
    /// CM joint position in the hand frame.
    pub cm: [f64; 3],
    /// Direction of the metacarpal at rest: turned from x towards y in the palm plane.
    pub yaw: f64,
    /// Pronation of the thumb about its own axis at rest (turns its flexion axis out of the palm plane).
    pub roll: f64,
    pub metacarpal: f64,
    pub proximal: f64,
    pub distal: f64,
    pub section: Section,
    pub range: ThumbRange,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ThumbRange {
    pub cm_abd: [f64; 2],
    pub cm_flex: [f64; 2],
    pub mp_abd: [f64; 2],
    pub mp_flex: [f64; 2],
    pub ip: [f64; 2],
}

/// A TOML basic string (quotes and backslashes escaped, control characters as \u escapes).
fn toml_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

impl HandSpec {
    pub fn default_adult() -> Self {
        Self::parse(crate::embedded::HAND, "embedded:hands/adult.toml")
            .expect("the embedded hand file is valid")
    }

    /// The file's text, laid out as the shipped hand file (lengths to 0.01 mm), headed by
    /// `comment` (each line becomes a `#` line). `parse` reads it back to the same hand
    /// within the printed precision.
    pub fn to_toml(&self, comment: &str) -> String {
        use std::fmt::Write;
        let n = |v: f64| {
            let r = (v * 100.0).round() / 100.0;
            // -0.0 is written 0.0.
            format!("{:.2}", if r == 0.0 { 0.0 } else { r })
        };
        let pair = |v: [f64; 2]| format!("[{}, {}]", n(v[0]), n(v[1]));
        let section = |s: &Section| format!("{{ base = {}, tip = {} }}", pair(s.base), pair(s.tip));
        let mut o = String::new();
        for line in comment.lines() {
            let _ = writeln!(o, "# {line}");
        }
        let _ = writeln!(o, "name = {}", toml_string(&self.name));
        let h = self.home_wrist;
        let _ = writeln!(o, "home_wrist = [{}, {}, {}]", n(h[0]), n(h[1]), n(h[2]));
        let p = &self.palm;
        let _ = writeln!(
            o,
            "\n[palm]\nlength = {}\nwidth = {}\nthickness = {}",
            n(p.length),
            n(p.width),
            n(p.thickness)
        );
        let t = &self.thumb;
        let _ = writeln!(
            o,
            "\n[thumb]\ncm = [{}, {}, {}]",
            n(t.cm[0]),
            n(t.cm[1]),
            n(t.cm[2])
        );
        let _ = writeln!(o, "yaw = {}\nroll = {}", n(t.yaw), n(t.roll));
        let _ = writeln!(
            o,
            "metacarpal = {}\nproximal = {}\ndistal = {}",
            n(t.metacarpal),
            n(t.proximal),
            n(t.distal)
        );
        let _ = writeln!(o, "section = {}", section(&t.section));
        let r = &t.range;
        let _ = writeln!(
            o,
            "range = {{ cm_abd = {}, cm_flex = {}, mp_abd = {}, mp_flex = {}, ip = {} }}",
            pair(r.cm_abd),
            pair(r.cm_flex),
            pair(r.mp_abd),
            pair(r.mp_flex),
            pair(r.ip)
        );
        for f in &self.finger {
            let _ = writeln!(o, "\n[[finger]]\nname = {}", toml_string(&f.name));
            let _ = writeln!(o, "mp_setback = {}", n(f.mp_setback));
            let _ = writeln!(
                o,
                "metacarpal = {}\nproximal = {}\nmiddle = {}\ndistal = {}",
                n(f.metacarpal),
                n(f.proximal),
                n(f.middle),
                n(f.distal)
            );
            let _ = writeln!(o, "abduction_sign = {}", n(f.abduction_sign));
            let _ = writeln!(o, "section = {}", section(&f.section));
            let r = &f.range;
            let _ = writeln!(
                o,
                "range = {{ cm = {}, mp_abd = {}, mp_flex = {}, pip = {}, dip = {} }}",
                pair(r.cm),
                pair(r.mp_abd),
                pair(r.mp_flex),
                pair(r.pip),
                pair(r.dip)
            );
        }
        o
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&read_text(path)?, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let spec: HandSpec = parse_toml(text, origin)?;
        spec.validate(origin)?;
        Ok(spec)
    }

    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        const NAMES: [&str; 4] = ["index", "middle", "ring", "little"];
        if self.finger.len() != 4 {
            return Err(ConfigError::invalid(
                origin,
                "finger",
                format!(
                    "expected 4 [[finger]] tables (index, middle, ring, little), found {}",
                    self.finger.len()
                ),
            ));
        }
        for (f, want) in self.finger.iter().zip(NAMES) {
            if f.name != want {
                return Err(ConfigError::invalid(
                    origin,
                    "finger.name",
                    format!("expected fingers in the order index, middle, ring, little; found '{}' where '{want}' belongs", f.name),
                ));
            }
        }
        let positive = |key: String, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::invalid(
                    origin,
                    key,
                    format!("expected a positive length in mm, found {v}"),
                ))
            }
        };
        let range = |key: String, r: [f64; 2]| {
            if r[0].is_finite() && r[1].is_finite() && r[0] <= 0.0 && 0.0 <= r[1] {
                Ok(())
            } else {
                Err(ConfigError::invalid(
                    origin,
                    key,
                    format!("expected [min, max] degrees with min <= 0 <= max (0 is the flat hand), found {r:?}"),
                ))
            }
        };
        positive("palm.length".into(), self.palm.length)?;
        positive("palm.width".into(), self.palm.width)?;
        positive("palm.thickness".into(), self.palm.thickness)?;
        for f in &self.finger {
            let n = &f.name;
            for (k, v) in [
                ("metacarpal", f.metacarpal),
                ("proximal", f.proximal),
                ("middle", f.middle),
                ("distal", f.distal),
            ] {
                positive(format!("finger.{n}.{k}"), v)?;
            }
            for (k, v) in [("base", f.section.base), ("tip", f.section.tip)] {
                // Each value on its own: f64::min would pass a NaN beside a number.
                positive(format!("finger.{n}.section.{k}[0]"), v[0])?;
                positive(format!("finger.{n}.section.{k}[1]"), v[1])?;
            }
            if f.abduction_sign.abs() != 1.0 {
                return Err(ConfigError::invalid(
                    origin,
                    format!("finger.{n}.abduction_sign"),
                    "expected 1 or -1",
                ));
            }
            if !(f.mp_setback.is_finite() && f.mp_setback >= 0.0 && f.mp_setback < f.metacarpal) {
                return Err(ConfigError::invalid(
                    origin,
                    format!("finger.{n}.mp_setback"),
                    "expected 0 <= mp_setback < metacarpal",
                ));
            }
            let r = &f.range;
            for (k, v) in [
                ("cm", r.cm),
                ("mp_abd", r.mp_abd),
                ("mp_flex", r.mp_flex),
                ("pip", r.pip),
                ("dip", r.dip),
            ] {
                range(format!("finger.{n}.range.{k}"), v)?;
            }
        }
        let t = &self.thumb;
        for (k, v) in [
            ("metacarpal", t.metacarpal),
            ("proximal", t.proximal),
            ("distal", t.distal),
        ] {
            positive(format!("thumb.{k}"), v)?;
        }
        for (k, v) in [("base", t.section.base), ("tip", t.section.tip)] {
            positive(format!("thumb.section.{k}[0]"), v[0])?;
            positive(format!("thumb.section.{k}[1]"), v[1])?;
        }
        for (k, v) in [("yaw", t.yaw), ("roll", t.roll)] {
            if !v.is_finite() {
                return Err(ConfigError::invalid(
                    origin,
                    format!("thumb.{k}"),
                    format!("expected a finite angle in degrees, found {v}"),
                ));
            }
        }
        if !t.cm.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::invalid(
                origin,
                "thumb.cm",
                "expected 3 finite numbers (mm)",
            ));
        }
        let r = &t.range;
        for (k, v) in [
            ("cm_abd", r.cm_abd),
            ("cm_flex", r.cm_flex),
            ("mp_abd", r.mp_abd),
            ("mp_flex", r.mp_flex),
            ("ip", r.ip),
        ] {
            range(format!("thumb.range.{k}"), v)?;
        }
        if !self.home_wrist.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::invalid(
                origin,
                "home_wrist",
                "expected 3 finite numbers (mm)",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_hand_file_reads_back_as_the_same_hand() {
        let mut h = HandSpec::default_adult();
        h.name = "someone \"quoted\"".into();
        h.finger[2].middle = 27.123_456;
        let text = h.to_toml("calibrated by a test\nsecond line");
        assert!(text.starts_with("# calibrated by a test\n# second line\n"));
        let back = HandSpec::parse(&text, "written").unwrap();
        assert_eq!(back.name, h.name);
        assert!((back.finger[2].middle - 27.12).abs() < 1e-9);
        let mut rounded = back.clone();
        rounded.finger[2].middle = h.finger[2].middle;
        rounded.name = h.name.clone();
        assert_eq!(
            rounded, h,
            "every other value exactly as the shipped file has it"
        );
    }
}
