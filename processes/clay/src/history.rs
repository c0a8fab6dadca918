//! Undo and redo of strokes. A stroke is everything between `begin` and `end` (one press of a
//! finger, one turn of the wheel); it is stored as the control points it changed, before and
//! after, so a fingertip stroke costs a few hundred bytes, not a copy of the lattice.

use handclay_geometry::mesh::Point;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    pub index: Vec<u32>,
    pub before: Vec<[f64; 3]>,
    pub after: Vec<[f64; 3]>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct History {
    pub undo: Vec<Stroke>,
    pub redo: Vec<Stroke>,
    /// Control points at the start of the open stroke.
    #[serde(skip)]
    open: Option<Vec<Point>>,
    /// Oldest strokes are dropped beyond this many.
    pub limit: usize,
}

impl History {
    pub fn new(limit: usize) -> Self {
        History {
            limit,
            ..Default::default()
        }
    }

    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    pub fn begin(&mut self, control: &[Point]) {
        self.open = Some(control.to_vec());
    }

    /// Closes the open stroke; returns whether it changed anything (and so was recorded).
    pub fn end(&mut self, control: &[Point]) -> bool {
        let Some(start) = self.open.take() else {
            return false;
        };
        let mut s = Stroke::default();
        for (i, (a, b)) in start.iter().zip(control).enumerate() {
            if a != b {
                s.index.push(i as u32);
                s.before.push([a.x, a.y, a.z]);
                s.after.push([b.x, b.y, b.z]);
            }
        }
        if s.index.is_empty() {
            return false;
        }
        self.undo.push(s);
        if self.undo.len() > self.limit {
            self.undo.remove(0);
        }
        self.redo.clear();
        true
    }

    /// Reverts the last stroke; returns the control points it changed.
    pub fn undo(&mut self, control: &mut [Point]) -> Option<Vec<u32>> {
        let s = self.undo.pop()?;
        apply(control, &s.index, &s.before);
        let idx = s.index.clone();
        self.redo.push(s);
        Some(idx)
    }

    pub fn redo(&mut self, control: &mut [Point]) -> Option<Vec<u32>> {
        let s = self.redo.pop()?;
        apply(control, &s.index, &s.after);
        let idx = s.index.clone();
        self.undo.push(s);
        Some(idx)
    }
}

fn apply(control: &mut [Point], index: &[u32], values: &[[f64; 3]]) {
    for (&i, v) in index.iter().zip(values) {
        control[i as usize] = Point::from(*v);
    }
}
