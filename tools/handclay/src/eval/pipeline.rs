//! One evaluation case, straight through the stage libraries (no IPC): render the true pose with
//! the simulated rig, carve, build the distance field, fit, and measure against the truth.

use anyhow::{Context, Result};
use handclay_carve::{CarveConfig, Carver, Octree, VoxelModel};
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitResult, Observation};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose, WRIST_DOF};
use handclay_geometry::image::Mask;
use handclay_geometry::sim::SimRig;
use handclay_geometry::Point;
use std::time::Instant;

/// Cells of band around the outer model in which distances are exact (the fit's one value).
pub use handclay_fit::forearm::FIELD_BAND;

pub struct Pipeline {
    pub sim: SimRig,
    /// The cameras carving and fitting believe in: the simulator's own, or a perturbed copy
    /// (calibration error).
    pub fit_cameras: Vec<Camera>,
    pub carver: Carver,
    pub masks: Vec<Mask>,
    pub octree: Octree,
    pub voxels: VoxelModel,
    /// Boundary noise added to each rendered silhouette: (passes of one pixel, random stream).
    pub noise: Option<(u32, handclay_geometry::rng::Rng)>,
    /// A forearm rendered behind the hand (cut off again by handclay_fit::forearm).
    pub forearm: Option<handclay_geometry::forearm::Forearm>,
}

#[derive(Clone, Debug)]
pub struct Errors {
    /// Σ over keypoints of ‖estimated − true‖ (thesis eq. 5.1).
    pub sum_mm: f64,
    pub mean_mm: f64,
    pub max_mm: f64,
    /// Largest joint-angle error over the 25 finger and thumb DOF.
    pub max_angle_deg: f64,
    pub per_keypoint_mm: Vec<f64>,
}

pub fn errors(model: &HandModel, est: &HandPose, truth: &HandPose) -> Errors {
    let a = model.skeleton.pose(&est.dof).keypoints;
    let b = model.skeleton.pose(&truth.dof).keypoints;
    let per: Vec<f64> = a
        .iter()
        .zip(b.iter())
        .map(|(p, q): (&Point, &Point)| (p - q).norm())
        .collect();
    let sum: f64 = per.iter().sum();
    Errors {
        sum_mm: sum,
        mean_mm: sum / per.len() as f64,
        max_mm: per.iter().cloned().fold(0.0, f64::max),
        max_angle_deg: (0..WRIST_DOF)
            .map(|d| (est.dof[d] - truth.dof[d]).abs())
            .fold(0.0, f64::max),
        per_keypoint_mm: per,
    }
}

pub struct CaseResult {
    pub fit: FitResult,
    pub errors: Errors,
    pub carve_ms: f64,
    pub field_ms: f64,
    pub fit_ms: f64,
    pub render_ms: f64,
}

impl Pipeline {
    pub fn new(
        model: &HandModel,
        cameras: Vec<Camera>,
        level: u8,
        unknown_outside: bool,
    ) -> Result<Self> {
        let cfg = CarveConfig {
            level,
            unknown_outside,
            ..CarveConfig::default()
        };
        let carver = Carver::new(&cameras, cfg).context("setting up the carver")?;
        Ok(Pipeline {
            sim: SimRig::new(model, cameras.clone(), 2),
            fit_cameras: cameras,
            carver,
            masks: Vec::new(),
            octree: Octree::default(),
            voxels: VoxelModel::default(),
            noise: None,
            forearm: None,
        })
    }

    /// Carving and fitting use `cameras` (e.g. a perturbed calibration) while the simulator
    /// keeps rendering with the true ones.
    pub fn set_fit_cameras(&mut self, cameras: Vec<Camera>) -> Result<()> {
        self.carver =
            Carver::new(&cameras, self.carver.config().clone()).context("setting up the carver")?;
        self.fit_cameras = cameras;
        Ok(())
    }

    /// Renders `truth` and carves it; returns (render ms, carve ms, field ms).
    pub fn observe(&mut self, model: &HandModel, truth: &HandPose) -> Result<(f64, f64, f64)> {
        let t0 = Instant::now();
        self.sim.render(model, truth, &mut self.masks);
        if let Some(arm) = &self.forearm {
            arm.render_into(model, truth, &self.sim.cameras, &mut self.masks);
        }
        if let Some((passes, rng)) = &mut self.noise {
            for m in &mut self.masks {
                m.jitter_boundary(rng, *passes, 6);
            }
        }
        let t1 = Instant::now();
        self.carver.set_silhouettes(&self.masks)?;
        self.carver.carve_into(&mut self.octree)?;
        let t2 = Instant::now();
        self.voxels.update(
            std::mem::take(&mut self.octree),
            handclay_carve::DEFAULT_MAX_GRID_CELLS,
        )?;
        self.voxels.build_field(FIELD_BAND);
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        Ok((ms(t0, t1), ms(t1, t2), ms(t2, t3)))
    }

    /// Renders, carves and fits one pose from `start`.
    pub fn case(
        &mut self,
        model: &HandModel,
        fitter: &Fitter,
        truth: &HandPose,
        start: &HandPose,
    ) -> Result<CaseResult> {
        let (render_ms, carve_ms, field_ms) = self.observe(model, truth)?;
        let t = Instant::now();
        let field = CarvedField::new(&self.voxels);
        let sil = Silhouettes::new(&self.fit_cameras, &self.masks);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        let fit = fitter.fit(&obs, start)?;
        let fit_ms = t.elapsed().as_secs_f64() * 1e3;
        let errors = errors(model, &fit.pose, truth);
        Ok(CaseResult {
            fit,
            errors,
            carve_ms,
            field_ms,
            fit_ms,
            render_ms,
        })
    }
}
