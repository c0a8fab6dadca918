//! Hand poses: the 31 DOF values, the DIP = 2/3 PIP coupling and the joint ranges.

use handclay_config::hand::HandSpec;
use handclay_config::pose::{dof_index, PoseEntry, DOF_NAMES};

pub const N_DOF: usize = 31;
/// The wrist's six DOF start here: rx, ry, rz (degrees), tx, ty, tz (mm).
pub const WRIST_DOF: usize = 25;

/// Index of the finger f's (0 index … 3 little) DOF k (0 cm, 1 mp_abd, 2 mp_flex, 3 pip, 4 dip).
pub const fn finger_dof(f: usize, k: usize) -> usize {
    5 + 5 * f + k
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandPose {
    /// In `DOF_NAMES` order: angles in degrees from the open flat hand, wrist translation in mm.
    pub dof: [f64; N_DOF],
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PoseError {
    #[error("{joint} = {value}: not a finite number")]
    NotFinite { joint: &'static str, value: f64 },
    #[error("{joint} = {value}° is outside its range [{min}°, {max}°] (hand file)")]
    OutOfRange {
        joint: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
}

/// Joint ranges in `DOF_NAMES` order; the wrist is unbounded.
#[derive(Clone, Debug)]
pub struct Ranges {
    pub min: [f64; N_DOF],
    pub max: [f64; N_DOF],
}

impl Ranges {
    pub fn from_spec(spec: &HandSpec) -> Self {
        let mut min = [f64::NEG_INFINITY; N_DOF];
        let mut max = [f64::INFINITY; N_DOF];
        let t = &spec.thumb.range;
        for (k, r) in [t.cm_abd, t.cm_flex, t.mp_abd, t.mp_flex, t.ip]
            .iter()
            .enumerate()
        {
            min[k] = r[0];
            max[k] = r[1];
        }
        for f in 0..4 {
            let r = &spec.finger[f].range;
            for (k, v) in [r.cm, r.mp_abd, r.mp_flex, r.pip, r.dip].iter().enumerate() {
                min[finger_dof(f, k)] = v[0];
                max[finger_dof(f, k)] = v[1];
            }
        }
        Ranges { min, max }
    }
}

impl HandPose {
    /// The open flat hand at the hand file's home position.
    pub fn flat(spec: &HandSpec) -> Self {
        let mut dof = [0.0; N_DOF];
        dof[WRIST_DOF + 3..].copy_from_slice(&spec.home_wrist);
        HandPose { dof }
    }

    /// A pose from a pose-file entry: missing values are the flat hand's; with `coupled`, a
    /// finger DIP the entry leaves out follows 2/3 of its PIP.
    pub fn from_entry(spec: &HandSpec, entry: &PoseEntry, coupled: bool) -> Self {
        let mut p = Self::flat(spec);
        for (k, v) in &entry.values {
            if let Some(i) = dof_index(k) {
                p.dof[i] = *v;
            }
        }
        if coupled {
            for f in 0..4 {
                let dip = DOF_NAMES[finger_dof(f, 4)];
                if !entry.values.contains_key(dip) {
                    p.dof[finger_dof(f, 4)] = p.dof[finger_dof(f, 3)] * 2.0 / 3.0;
                }
            }
        }
        p
    }

    /// DIP = 2/3 PIP for the four fingers (thesis §4.3: 31 → 27 DOF).
    pub fn couple_dip(&mut self) {
        for f in 0..4 {
            self.dof[finger_dof(f, 4)] = self.dof[finger_dof(f, 3)] * 2.0 / 3.0;
        }
    }

    /// Checks every value is finite and every joint within its range.
    pub fn check(&self, ranges: &Ranges) -> Result<(), PoseError> {
        for (i, &joint) in DOF_NAMES.iter().enumerate() {
            let v = self.dof[i];
            if !v.is_finite() {
                return Err(PoseError::NotFinite { joint, value: v });
            }
            // A small tolerance so 2/3-coupled values at a range end are not refused.
            if v < ranges.min[i] - 1e-9 || v > ranges.max[i] + 1e-9 {
                return Err(PoseError::OutOfRange {
                    joint,
                    value: v,
                    min: ranges.min[i],
                    max: ranges.max[i],
                });
            }
        }
        Ok(())
    }

    /// Clamps every joint into its range; returns whether anything changed.
    pub fn clamp(&mut self, ranges: &Ranges) -> bool {
        let mut changed = false;
        for i in 0..N_DOF {
            let c = self.dof[i].clamp(ranges.min[i], ranges.max[i]);
            if c != self.dof[i] {
                self.dof[i] = c;
                changed = true;
            }
        }
        changed
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        dof_index(name).map(|i| self.dof[i])
    }
}
