//! Arguments shared by several commands: the hand file, poses and rigs.

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_config::hand::HandSpec;
use handclay_config::pose::PoseFile;
use handclay_config::rig::RigFile;
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::hand::{HandModel, HandPose};
use std::path::PathBuf;

#[derive(Args, Clone, Debug)]
pub struct HandArgs {
    /// Hand dimensions file (TOML); default: the shipped adult hand.
    #[arg(long)]
    pub hand: Option<PathBuf>,
    /// Turn off the DIP = 2/3 PIP coupling (31 instead of 27 DOF).
    #[arg(long)]
    pub uncoupled: bool,
}

impl HandArgs {
    pub fn model(&self) -> Result<HandModel> {
        let spec = match &self.hand {
            Some(p) => HandSpec::load(p)?,
            None => HandSpec::default_adult(),
        };
        let mut m = HandModel::new(spec);
        m.coupled = !self.uncoupled;
        Ok(m)
    }
}

#[derive(Args, Clone, Debug)]
pub struct PoseArgs {
    /// Pose name from the pose file (case-insensitive), or `flat` for the open flat hand.
    #[arg(long, default_value = "flat")]
    pub pose: String,
    /// Pose file (TOML); default: the thesis's Pose-A…H.
    #[arg(long)]
    pub poses: Option<PathBuf>,
}

impl PoseArgs {
    pub fn file(&self) -> Result<PoseFile> {
        Ok(match &self.poses {
            Some(p) => PoseFile::load(p)?,
            None => PoseFile::thesis(),
        })
    }

    pub fn resolve(&self, model: &HandModel) -> Result<(String, HandPose)> {
        if self.pose.eq_ignore_ascii_case("flat") {
            return Ok(("flat".into(), model.flat_pose()));
        }
        let file = self.file()?;
        let Some(entry) = file.get(&self.pose) else {
            let names: Vec<&str> = file.pose.iter().map(|p| p.name.as_str()).collect();
            bail!(
                "no pose '{}' in the pose file (it has: flat, {})",
                self.pose,
                names.join(", ")
            );
        };
        let pose = HandPose::from_entry(&model.spec, entry, model.coupled);
        pose.check(&model.ranges)
            .with_context(|| format!("pose '{}'", entry.name))?;
        Ok((entry.name.clone(), pose))
    }
}

/// A rig by shipped name or path, with its cameras.
pub fn load_rig(arg: &str) -> Result<(RigFile, Vec<Camera>)> {
    let rig = RigFile::load_or_named(arg)?;
    let cams = rig_cameras(&rig)
        .map_err(|(i, e)| anyhow::anyhow!("{arg}: camera[{i}] '{}': {e}", rig.camera[i].name))?;
    Ok((rig, cams))
}
