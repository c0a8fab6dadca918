//! `handclay subdivide` and `handclay hand …`.

use crate::inputs::{HandArgs, PoseArgs};
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::hand::{KEYPOINT_NAMES, MAX_LEVEL};
use handclay_geometry::mesh::QuadMesh;
use handclay_geometry::subdivision::subdivide as cc_subdivide;
use std::path::PathBuf;

#[derive(Args)]
#[command(
    after_help = "Output vertex order: the input's vertex points, then one edge point per edge \
(in order of first appearance walking the faces and their corners), then one face point per face. \
Face f becomes faces 4f..4f+3; child i holds corner i of f. See geometry/src/subdivision.rs."
)]
pub struct SubdivideArgs {
    /// Closed quad mesh (OBJ; `v` and `f` lines, 4 indices per face).
    pub input: PathBuf,
    /// Number of Catmull–Clark levels (0–6).
    pub levels: usize,
    /// Output OBJ.
    pub output: PathBuf,
}

pub fn subdivide(a: SubdivideArgs) -> Result<()> {
    if a.levels > 6 {
        bail!(
            "levels = {}: at most 6 (each level multiplies the faces by 4)",
            a.levels
        );
    }
    let mesh = QuadMesh::read_obj(&a.input)?;
    mesh.validate()
        .with_context(|| format!("{}", a.input.display()))?;
    let out = cc_subdivide(&mesh, a.levels)?;
    out.write_obj(
        &a.output,
        &format!(
            "handclay subdivide: {} levels of Catmull–Clark of {}",
            a.levels,
            a.input.display()
        ),
    )?;
    println!(
        "{}: {} vertices, {} quads -> {}: {} vertices, {} quads",
        a.input.display(),
        mesh.positions.len(),
        mesh.faces.len(),
        a.output.display(),
        out.positions.len(),
        out.faces.len()
    );
    Ok(())
}

#[derive(Subcommand)]
pub enum HandCmd {
    /// Write the posed hand surface (and optionally its control lattice) as OBJ.
    Export(ExportArgs),
    /// Print the model's DOF, ranges, keypoints and mesh sizes.
    Info(InfoArgs),
    /// The user's hand from frames of it: its dimensions fitted with a pose per frame,
    /// printed with their uncertainty and written as a hand file every `--hand` reads.
    Calibrate(crate::hand_calibrate::CalibrateHandArgs),
}

#[derive(Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub hand: HandArgs,
    #[command(flatten)]
    pub pose: PoseArgs,
    /// Subdivision levels of the surface: 0 (the lattice), 1 or 2.
    #[arg(long, default_value_t = 2)]
    pub levels: usize,
    /// Also write the posed control lattice here.
    #[arg(long)]
    pub lattice: Option<PathBuf>,
    /// Output OBJ.
    pub output: PathBuf,
}

#[derive(Args)]
pub struct InfoArgs {
    #[command(flatten)]
    pub hand: HandArgs,
}

pub fn hand(cmd: HandCmd) -> Result<()> {
    match cmd {
        HandCmd::Calibrate(a) => crate::hand_calibrate::run(a),
        HandCmd::Export(a) => {
            if a.levels > MAX_LEVEL {
                bail!(
                    "--levels {}: the hand's skin is precomputed for 0..={MAX_LEVEL} levels",
                    a.levels
                );
            }
            let model = a.hand.model()?;
            let (name, pose) = a.pose.resolve(&model)?;
            let posed = model.pose(&pose, a.levels);
            model.surface_mesh(&posed).write_obj(
                &a.output,
                &format!("handclay hand export: pose {name}, {} levels, mm", a.levels),
            )?;
            if let Some(l) = &a.lattice {
                model.lattice_mesh(&posed).write_obj(
                    l,
                    &format!("handclay hand export: control lattice, pose {name}, mm"),
                )?;
            }
            println!(
                "pose {name}: {} points, {} quads -> {}",
                posed.surface.len(),
                model.faces(a.levels).len(),
                a.output.display()
            );
            Ok(())
        }
        HandCmd::Info(a) => {
            let model = a.hand.model()?;
            println!(
                "hand '{}', DIP coupling {}",
                model.spec.name,
                if model.coupled {
                    "on (27 DOF)"
                } else {
                    "off (31 DOF)"
                }
            );
            for l in 0..=MAX_LEVEL {
                let s = &model.subdivisions[l];
                println!(
                    "level {l}: {} points, {} quads, A has {} non-zeros",
                    s.n_points(),
                    s.faces.len(),
                    s.matrix.nnz()
                );
            }
            println!("DOF (degrees; wrist translation mm):");
            for (i, n) in DOF_NAMES.iter().enumerate() {
                println!(
                    "  {n:16} [{:>6.1}, {:>6.1}]",
                    model.ranges.min[i], model.ranges.max[i]
                );
            }
            println!("keypoints: {}", KEYPOINT_NAMES.join(", "));
            Ok(())
        }
    }
}
