//! The clay: surface + direct FFD + potter's wheel + constant-volume option + undo history.

use crate::config::ClayConfig;
use crate::contact::{reaches, swept_contact, Moved, Push};
use crate::ffd::{DirectFfd, System};
use crate::history::History;
use crate::solid_guard::{Damage, SolidGuard, HALVINGS};
use crate::surface::ClaySurface;
use crate::tools::Primitive;
use crate::ClayError;
use handclay_geometry::mesh::{Point, QuadMesh};
use nalgebra::{Rotation3, Vector3};

/// Strokes kept for undo.
pub const HISTORY_LIMIT: usize = 256;
/// Secant iterations allowed for the constant-volume correction.
const VOLUME_ITERATIONS: usize = 8;

#[derive(Clone, Debug)]
pub struct Clay {
    pub config: ClayConfig,
    pub surface: ClaySurface,
    pub history: History,
    /// Potter's wheel: degrees per step about the vertical axis through `wheel_axis`
    /// (counter-clockwise seen from above, +z); 0 = off.
    pub wheel_deg_per_step: f64,
    pub wheel_axis: [f64; 2],
    /// The volume the constant-volume option holds (the volume at creation).
    pub target_volume: f64,
    /// Contact + FFD passes per step (≥ 1).
    pub passes: usize,
    /// Recompute only the data rows the changed control points reach (the point of direct
    /// FFD); false recomputes the whole surface after each solve, as a baseline.
    pub local_update: bool,
    pub ffd: DirectFfd,
    /// Keeps each step from folding the surface or passing it through itself
    /// (`config.solver.keep_solid`).
    pub guard: SolidGuard,
}

/// What one step did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StepReport {
    /// Data points the tools moved (first pass).
    pub moved: usize,
    /// Contact + FFD passes run.
    pub passes: usize,
    /// Control points changed by direct FFD.
    pub columns: usize,
    /// Data points recomputed by the local update.
    pub rows_updated: usize,
    pub system: Option<System>,
    /// Largest distance between a moved point and its target after the solve (mm).
    pub residual: f64,
    /// Constant-volume correction: iterations used and the relative volume error left.
    pub volume_iterations: usize,
    pub volume_error: f64,
    /// The share of the step kept (1: all; less: scaled back so as not to fold or cross; 0:
    /// dropped), and the crossing triangles and folded edges the full step would have made.
    pub kept: f64,
    pub refused_crossing: usize,
    pub refused_folded: usize,
}

impl Clay {
    pub fn new(config: ClayConfig) -> Result<Self, ClayError> {
        let (lattice, origin) = ClaySurface::lattice_from_config(&config)?;
        let surface = ClaySurface::new(&lattice, config.lattice.levels, &origin)?;
        Ok(Self::from_surface(config, surface))
    }

    pub fn from_surface(config: ClayConfig, surface: ClaySurface) -> Self {
        let target_volume = surface.volume();
        let guard = SolidGuard::new(surface.faces(), surface.data.len());
        let c = config.lattice.centre;
        Clay {
            config: config.clone(),
            target_volume,
            surface,
            history: History::new(HISTORY_LIMIT),
            wheel_deg_per_step: 0.0,
            wheel_axis: [c[0], c[1]],
            passes: config.solver.passes,
            local_update: true,
            ffd: DirectFfd::with_truncate(config.solver.truncate),
            guard,
        }
    }

    pub fn mesh(&self) -> QuadMesh {
        self.surface.mesh()
    }

    pub fn volume(&self) -> f64 {
        self.surface.volume()
    }

    /// One step: the wheel turns, the tools move from `prev` to `cur` and push the clay.
    pub fn step(&mut self, prev: &[Primitive], cur: &[Primitive]) -> Result<StepReport, ClayError> {
        check_tools(prev, cur)?;
        let rotated_prev: Vec<Primitive>;
        let mut prev = prev;
        if self.wheel_deg_per_step != 0.0 {
            let angle = self.wheel_deg_per_step.to_radians();
            self.turn_wheel(angle);
            // In the turned clay's frame the tool came from its previous pose turned along.
            rotated_prev = prev
                .iter()
                .map(|p| p.rotated_about_vertical(self.wheel_axis, angle))
                .collect();
            prev = &rotated_prev;
        }
        let push = self.push();
        // Tools nowhere near the clay (most of the rig's frames) are told by the control
        // lattice's box, without a pass over every data point.
        let near = self
            .surface
            .outer_bounds()
            .is_none_or(|b| reaches(&b, prev, cur));
        let moved = if near {
            swept_contact(&self.surface.data, self.surface.bounds(), prev, cur, push)
        } else {
            Moved::default()
        };
        let keep = (self.config.solver.keep_solid && !moved.rows.is_empty())
            .then(|| (self.surface.data.clone(), self.surface.control.clone()));
        let (mut report, mut edited) = self.solve_moved(&moved)?;
        // The lattice often cannot take the tool's exact shape (a fingertip is smaller than a
        // lattice cell), so the fit leaves some points inside: push those again, tool at rest.
        for _ in 1..self.passes {
            let again = swept_contact(&self.surface.data, self.surface.bounds(), cur, cur, push);
            if again.rows.is_empty() {
                break;
            }
            let (r, cols) = self.solve_moved(&again)?;
            edited.extend(cols);
            report.passes += 1;
            report.columns = report.columns.max(r.columns);
            report.rows_updated += r.rows_updated;
            report.residual = r.residual;
        }
        if report.moved > 0 {
            report.passes += 1;
            self.hold_volume(&mut report, &edited);
        }
        report.kept = 1.0;
        if let Some((data, control)) = keep {
            self.keep_solid(&data, &control, &mut report);
        }
        Ok(report)
    }

    /// Scales the step back from `control0` (whose surface was `data0`) until the faces it
    /// moved fold and cross no more than they did before it (`solid_guard`).
    fn keep_solid(&mut self, data0: &[Point], control0: &[Point], report: &mut StepReport) {
        let moved = self.guard.moved_faces(data0, &self.surface.data);
        let data1 = &self.surface.data;
        let folded = self.guard.folded(data1, &moved);
        // Most steps fold nothing and cross nothing: tested on the full step alone.
        if folded == 0 && self.guard.crossing_at(data1, &moved) == 0 {
            return;
        }
        // Every share tried lies on the line from data0 to the full step (the surface is
        // linear in the control points): the pairs that could cross on it are found once.
        let pairs = self.guard.candidates(data0, data1, &moved);
        let full = Damage {
            crossing: self.guard.crossing(data1, &pairs),
            folded,
        };
        let before = self.guard.damage(data0, &moved, &pairs);
        if full.within(&before) {
            return;
        }
        report.refused_crossing = full.crossing - before.crossing.min(full.crossing);
        report.refused_folded = full.folded - before.folded.min(full.folded);
        let control1 = self.surface.control.clone();
        let changed: Vec<u32> = (0..control1.len() as u32)
            .filter(|&c| control1[c as usize] != control0[c as usize])
            .collect();
        for k in 1..=HALVINGS + 1 {
            let t = if k > HALVINGS {
                0.0
            } else {
                0.5f64.powi(k as i32)
            };
            for &c in &changed {
                let c = c as usize;
                self.surface.control[c] = if t == 0.0 {
                    control0[c]
                } else {
                    control0[c] + (control1[c] - control0[c]) * t
                };
            }
            self.surface.update_local(&changed);
            report.kept = t;
            if t == 0.0
                || self
                    .guard
                    .no_worse(&self.surface.data, &moved, &pairs, &before)
            {
                break;
            }
        }
    }

    fn hold_volume(&mut self, report: &mut StepReport, edited: &[u32]) {
        if self.config.volume.constant {
            let (it, err) = self.correct_volume(edited);
            report.volume_iterations = it;
            report.volume_error = err;
        }
    }

    /// The contact rule: towards the axis on the turning wheel, else to the nearest surface.
    pub fn push(&self) -> Push {
        if self.wheel_deg_per_step != 0.0 {
            Push::Radial {
                axis: self.wheel_axis,
            }
        } else {
            Push::Nearest
        }
    }

    /// Direct FFD of given data-point displacements, then the local update (and the volume
    /// correction if on), one pass. Public so tests and tools can drive the solver directly.
    pub fn apply_moved(&mut self, moved: &Moved) -> Result<StepReport, ClayError> {
        let (mut report, edited) = self.solve_moved(moved)?;
        if report.moved > 0 {
            self.hold_volume(&mut report, &edited);
        }
        Ok(report)
    }

    /// Direct FFD and surface update; returns the control points it changed.
    fn solve_moved(&mut self, moved: &Moved) -> Result<(StepReport, Vec<u32>), ClayError> {
        let mut report = StepReport {
            moved: moved.rows.len(),
            ..Default::default()
        };
        if moved.rows.is_empty() {
            return Ok((report, Vec::new()));
        }
        let targets: Vec<Point> = moved
            .rows
            .iter()
            .zip(&moved.delta)
            .map(|(&r, d)| self.surface.data[r as usize] + d)
            .collect();
        let (dp, system) =
            self.ffd
                .solve(&self.surface.subdivision.matrix, &moved.rows, &moved.delta)?;
        for (&c, d) in dp.columns.iter().zip(&dp.delta) {
            self.surface.control[c as usize] += d;
        }
        report.rows_updated = if self.local_update {
            self.surface.update_local(&dp.columns)
        } else {
            self.surface.update_all();
            self.surface.data.len()
        };
        report.columns = dp.columns.len();
        report.system = Some(system);
        report.residual = moved
            .rows
            .iter()
            .zip(&targets)
            .map(|(&r, t)| (self.surface.data[r as usize] - t).norm())
            .fold(0.0, f64::max);
        Ok((report, dp.columns))
    }

    fn turn_wheel(&mut self, angle: f64) {
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
        let o = Point::new(self.wheel_axis[0], self.wheel_axis[1], 0.0);
        for p in &mut self.surface.control {
            *p = rot * (*p - o) + o;
        }
        // Every point moved: a full update (still data == A · control exactly).
        self.surface.update_all();
    }

    /// Turns the wheel once with no tool (for tests and previews).
    pub fn turn(&mut self, degrees: f64) {
        self.turn_wheel(degrees.to_radians());
    }

    /// Restores the target volume by offsetting the control points not just edited along
    /// their normals (secant iteration on the offset). The edited ones keep the tool's shape.
    fn correct_volume(&mut self, edited: &[u32]) -> (usize, f64) {
        let v0 = self.target_volume;
        let tol = self.config.volume.tolerance * v0.abs();
        let mut err0 = self.surface.volume() - v0;
        if err0.abs() <= tol {
            return (0, err0 / v0);
        }
        let mut free = vec![true; self.surface.control.len()];
        for &c in edited {
            free[c as usize] = false;
        }
        let normals = self.surface.control_normals();
        let base = self.surface.control.clone();
        let (mut x0, mut x1) = (0.0, -err0 / self.surface.area().max(1e-12));
        let mut err = err0;
        let mut it = 0;
        while it < VOLUME_ITERATIONS {
            it += 1;
            for (i, p) in self.surface.control.iter_mut().enumerate() {
                if free[i] {
                    *p = base[i] + normals[i] * x1;
                }
            }
            self.surface.update_all();
            err = self.surface.volume() - v0;
            if err.abs() <= tol || err == err0 {
                break;
            }
            let x2 = x1 - err * (x1 - x0) / (err - err0);
            (x0, err0, x1) = (x1, err, x2);
        }
        (it, err / v0)
    }

    pub fn begin_stroke(&mut self) {
        self.history.begin(&self.surface.control);
    }

    /// Ends the stroke; returns whether it changed the clay (and so can be undone).
    pub fn end_stroke(&mut self) -> bool {
        self.history.end(&self.surface.control)
    }

    pub fn undo(&mut self) -> bool {
        match self.history.undo(&mut self.surface.control) {
            Some(idx) => {
                self.surface.update_local(&idx);
                true
            }
            None => false,
        }
    }

    pub fn redo(&mut self) -> bool {
        match self.history.redo(&mut self.surface.control) {
            Some(idx) => {
                self.surface.update_local(&idx);
                true
            }
            None => false,
        }
    }
}

/// Both tool sets of a step: the same length, every primitive finite and of positive size.
pub(crate) fn check_tools(prev: &[Primitive], cur: &[Primitive]) -> Result<(), ClayError> {
    if prev.len() != cur.len() {
        return Err(ClayError::BadTool {
            index: prev.len().min(cur.len()),
            msg: format!(
                "previous and current tool sets differ ({} vs {} primitives)",
                prev.len(),
                cur.len()
            ),
        });
    }
    for (i, p) in prev.iter().chain(cur).enumerate() {
        if !p.is_finite() {
            return Err(ClayError::BadTool {
                index: i % cur.len().max(1),
                msg: "not finite or not positive in size".into(),
            });
        }
    }
    Ok(())
}
