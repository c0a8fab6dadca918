//! `handclay eval …`: the thesis's experiments, run straight through the stage libraries.

pub mod arm_pixels;
pub mod hands;
pub mod online_hands;
pub mod partial;
pub mod pictures;
pub mod pipeline;
pub mod poses;
pub mod random;
pub mod segment;
pub mod summary;
pub mod sweep;
pub mod track;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use handclay_fit::{FitOptions, Method};

#[derive(Subcommand)]
pub enum EvalCmd {
    /// Each pose of a pose file rendered, carved and fitted from the open hand (thesis §3.4.3, §5).
    Poses(poses::PosesArgs),
    /// The thesis's chapter 5: levels, camera counts, fourth-camera position, coarse-to-fine.
    Sweep(sweep::SweepArgs),
    /// Poses drawn at random by kind, anywhere in the workspace, fitted with no known start.
    Random(random::RandomArgs),
    /// A scripted manipulative motion (grasp, pinch, press) tracked frame to frame (§3.5.4).
    Track(track::TrackArgs),
    /// Silhouettes cut out of simulated camera images (random poses, rigs of several sizes),
    /// the adaptive background model beside the classic one.
    Segment(segment::EvalSegmentArgs),
}

pub fn run(cmd: EvalCmd) -> Result<()> {
    match cmd {
        EvalCmd::Poses(a) => poses::run(a),
        EvalCmd::Track(a) => track::run(a),
        EvalCmd::Sweep(a) => sweep::run(a),
        EvalCmd::Random(a) => random::run(a),
        EvalCmd::Segment(a) => segment::run(a),
    }
}

#[derive(Args, Clone, Debug)]
pub struct FitArgs {
    /// Fitting method: lm (ours: Levenberg–Marquardt on silhouette consistency in every view),
    /// lm-voxels (the previous fit: LM on the voxel model, coarse + fine), lm-voxels-fine,
    /// thesis (forces and torques, Δα 4°→2°→1°, coarse-to-fine), thesis-fine. `coarse-fine`
    /// means lm-voxels.
    #[arg(long, default_value = "lm")]
    pub method: String,
    /// Octree level of the voxel model (6 = 8 mm … 9 = 1 mm cells in a 512 mm cube).
    #[arg(long, default_value_t = 8)]
    pub level: u8,
    /// Keep the wrist fixed at the start pose instead of fitting its 6 DOF.
    #[arg(long)]
    pub fixed_wrist: bool,
    /// Space outside a camera's image is unknown rather than empty (§6.4.1).
    #[arg(long)]
    pub unknown_outside: bool,
    /// No search per finger (by default a fit from the open hand searches each finger's angles
    /// on a grid and keeps the best).
    #[arg(long)]
    pub single_start: bool,
}

impl FitArgs {
    pub fn options(&self) -> Result<FitOptions> {
        let Some(method) = Method::parse(&self.method) else {
            bail!(
                "--method {}: expected lm, lm-voxels, lm-voxels-fine, thesis, thesis-fine or coarse-fine",
                self.method
            );
        };
        if !(4..=10).contains(&self.level) {
            bail!("--level {}: expected 4..=10", self.level);
        }
        Ok(FitOptions {
            method,
            fit_wrist: !self.fixed_wrist,
            multistart: !self.single_start,
            ..FitOptions::default()
        })
    }
}

/// A number of a JSON report (NaN where a fit gave none and the JSON holds null): the text
/// tables print what the JSON says instead of panicking on it.
pub fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}
