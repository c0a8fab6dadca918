//! Shared by the criterion benchmark, `handclay bench clay` and the tests: a fingertip press
//! scenario, the thesis-style baselines it is compared against, and the locality measurement
//! of §6.3.3 (a sphere pushed into cubes with finer and finer lattices).

use crate::clay::Clay;
use crate::config::ClayConfig;
use crate::contact::swept_contact;
use crate::tools::{hand_tools, Primitive, ToolKind};
use crate::ClayError;
use handclay_geometry::hand::{finger_dof, HandModel, WRIST_DOF};
use handclay_geometry::mesh::Point;
use handclay_geometry::sparse::Csr;
use nalgebra::DMatrix;

/// One deformation step to time: the clay already pressed by the fingertips, and the tools'
/// previous and current poses for the next 3 mm of the press.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub clay: Clay,
    pub prev: Vec<Primitive>,
    pub cur: Vec<Primitive>,
}

/// Fingers flexed (tips down) over the top face, wrist lowered to `tz` (mm).
pub fn press_tools(model: &HandModel, cfg: &ClayConfig, tz: f64) -> Vec<Primitive> {
    let mut pose = model.flat_pose();
    for f in 0..4 {
        pose.dof[finger_dof(f, 2)] = 60.0;
        pose.dof[finger_dof(f, 3)] = 40.0;
    }
    pose.couple_dip();
    pose.dof[WRIST_DOF + 5] = tz;
    hand_tools(model, &pose, ToolKind::Fingers, &cfg.tools).expect("a finite pose")
}

impl Scenario {
    pub fn press(model: &HandModel, per_face: usize, levels: usize) -> Result<Self, ClayError> {
        let cfg = ClayConfig::cube(per_face, levels);
        let mut clay = Clay::new(cfg.clone())?;
        let above = press_tools(model, &cfg, 2.0);
        let mid = press_tools(model, &cfg, -10.0);
        clay.step(&above, &mid)?;
        Ok(Scenario {
            clay,
            prev: mid,
            cur: press_tools(model, &cfg, -13.0),
        })
    }

    /// The step itself (the clay is consumed: clone the scenario per run).
    pub fn run(&mut self) -> Result<(), ClayError> {
        self.clay.step(&self.prev, &self.cur).map(|_| ())
    }

    /// Baseline 1: the same solve, but the whole surface recomputed (d = A p) after it.
    pub fn run_full_update(&mut self) -> Result<(), ClayError> {
        self.clay.local_update = false;
        let r = self.clay.step(&self.prev, &self.cur).map(|_| ());
        self.clay.local_update = true;
        r
    }

    /// The same scenario with `passes` contact + FFD passes per step.
    pub fn with_passes(&self, passes: usize) -> Self {
        let mut s = self.clone();
        s.clay.passes = passes;
        s
    }
}

/// Baseline 2, the thesis's formulation: p_new = A⁺ d_new with the full dense pseudo-inverse
/// (A is tall, so A⁺ = (AᵀA)⁻¹Aᵀ), then d = A p_new for the whole surface. It is a global fit,
/// not Hsu's minimum-norm edit, so its shape differs; it is here for what it costs. One pass,
/// as in the thesis: compare it with a one-pass step.
pub struct DensePseudoInverse {
    pinv: DMatrix<f64>,
}

/// Largest dense pseudo-inverse built (entries). 8 × 8 per face at 2 levels is 2.4 M (19 MB,
/// about a second to build); 16 × 16 at 1 level would be 9.4 M and ~15 GFlop to build, at 2
/// levels 38 M (300 MB): those rows of the table have no thesis baseline.
pub const DENSE_LIMIT: usize = 3_000_000;

impl DensePseudoInverse {
    pub fn new(a: &Csr) -> Option<Self> {
        if a.rows * a.cols > DENSE_LIMIT {
            return None;
        }
        let mut dense = DMatrix::<f64>::zeros(a.rows, a.cols);
        for r in 0..a.rows {
            for (c, w) in a.row(r) {
                dense[(r, c as usize)] = w;
            }
        }
        let ata = dense.transpose() * &dense;
        let pinv = ata.cholesky()?.solve(&dense.transpose());
        Some(DensePseudoInverse { pinv })
    }

    pub fn step(&self, sc: &mut Scenario) {
        let s = &sc.clay.surface;
        let moved = swept_contact(&s.data, s.bounds(), &sc.prev, &sc.cur, sc.clay.push());
        let n = s.data.len();
        let mut d = DMatrix::<f64>::zeros(n, 3);
        for (r, p) in s.data.iter().enumerate() {
            for j in 0..3 {
                d[(r, j)] = p[j];
            }
        }
        for (&r, dd) in moved.rows.iter().zip(&moved.delta) {
            for j in 0..3 {
                d[(r as usize, j)] += dd[j];
            }
        }
        let p = &self.pinv * d;
        let s = &mut sc.clay.surface;
        for (i, c) in s.control.iter_mut().enumerate() {
            *c = Point::new(p[(i, 0)], p[(i, 1)], p[(i, 2)]);
        }
        s.update_all();
    }
}

/// Median of a sample (sorts it).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Result of pushing a sphere into the middle of a cube's top face.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Locality {
    pub per_face: usize,
    pub levels: usize,
    pub quads: usize,
    /// Surface area (mm²) around data points that moved by more than `threshold` mm.
    pub moved_area: f64,
    pub total_area: f64,
    pub threshold: f64,
    pub moved_points: usize,
}

/// §6.3.3's test: a sphere of radius `radius` pushed `depth` mm into the top face's centre,
/// in one step from 2 mm above.
pub fn locality(
    per_face: usize,
    levels: usize,
    radius: f64,
    depth: f64,
) -> Result<Locality, ClayError> {
    let cfg = ClayConfig::cube(per_face, levels);
    let mut clay = Clay::new(cfg.clone())?;
    // The subdivided surface lies inside its lattice (a plain cube's is a rounded blob).
    let top = clay.surface.bounds().1.z;
    let (cx, cy) = (cfg.lattice.centre[0], cfg.lattice.centre[1]);
    let prev = [Primitive::Sphere {
        c: Point::new(cx, cy, top + radius + 2.0),
        r: radius,
    }];
    let cur = [Primitive::Sphere {
        c: Point::new(cx, cy, top + radius - depth),
        r: radius,
    }];
    let before = clay.surface.data.clone();
    clay.step(&prev, &cur)?;
    let threshold = 0.1;
    let s = &clay.surface;
    // A quarter of each quad's area goes to each of its corners.
    let mut vertex_area = vec![0.0; s.data.len()];
    for f in s.faces() {
        let p = f.map(|i| before[i as usize]);
        let a = 0.5
            * ((p[1] - p[0]).cross(&(p[2] - p[0])).norm()
                + (p[2] - p[0]).cross(&(p[3] - p[0])).norm());
        for &i in f {
            vertex_area[i as usize] += 0.25 * a;
        }
    }
    let mut moved_area = 0.0;
    let mut moved_points = 0;
    for (i, (a, b)) in before.iter().zip(&s.data).enumerate() {
        if (a - b).norm() > threshold {
            moved_area += vertex_area[i];
            moved_points += 1;
        }
    }
    Ok(Locality {
        per_face,
        levels,
        quads: s.faces().len(),
        moved_area,
        total_area: vertex_area.iter().sum(),
        threshold,
        moved_points,
    })
}
