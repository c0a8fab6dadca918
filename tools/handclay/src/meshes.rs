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
    /// Another person's hand drawn from the anthropometric spread `eval random --hands` draws
    /// (scale 0.85–1.15, each bone ±8 % on top, palm width and sections ±12 %, the thumb's CM
    /// ±3 mm), written as a hand file: someone for the simulator to render (`rig --sim-hand`,
    /// `sim --hand`, `eval random --true-hand`) that the model was not built from.
    Draw(DrawArgs),
}

#[derive(Args)]
pub struct DrawArgs {
    /// The base hand the spread is drawn around (`--hand`, default the shipped one).
    #[command(flatten)]
    pub hand: HandArgs,
    /// The draw's seed: hand `--index` of seed S is the hand `eval random --hands K --seed S`
    /// numbers so.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 0)]
    pub index: usize,
    /// The hand file to write (an existing file is refused unless --force).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub force: bool,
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
        HandCmd::Draw(a) => draw(a),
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

/// `handclay hand draw`: one hand of the benchmark's spread, as a file.
fn draw(a: DrawArgs) -> Result<()> {
    if a.out.exists() && !a.force {
        bail!(
            "--out {}: the file exists (pass --force to replace it)",
            a.out.display()
        );
    }
    let base = a.hand.model()?.spec;
    let shape = crate::eval::hands::drawn_hand(a.seed, a.index);
    let spec = handclay_geometry::hand::shape::apply(&base, &shape);
    crate::hand_calibrate::write_hand(
        &a.out,
        &spec,
        &format!(
            "Drawn by `handclay hand draw --seed {} --index {}` around '{}' (the anthropometric \
             spread of `eval random --hands`): scale {:.3}.",
            a.seed,
            a.index,
            base.name,
            shape.scale()
        ),
    )?;
    println!(
        "hand {} of seed {}: scale {:.3}, palm {:.1} × {:.1} × {:.1} mm, index finger {:.1}/{:.1}/{:.1} mm -> {}",
        a.index,
        a.seed,
        shape.scale(),
        spec.palm.length,
        spec.palm.width,
        spec.palm.thickness,
        spec.finger[0].proximal,
        spec.finger[0].middle,
        spec.finger[0].distal,
        a.out.display()
    );
    Ok(())
}
