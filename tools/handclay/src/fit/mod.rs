//! `handclay fit`: one frame (or a folder of numbered frames) from files to a pose — silhouettes
//! read (or segmented from camera images), carved, fitted and judged, straight through the
//! stage libraries as `eval` runs them.

pub(crate) mod frames;
mod picture;
mod start;

use crate::eval::pipeline::FIELD_BAND;
use crate::inputs::{load_rig, HandArgs};
use crate::segment::SegmentFlags;
use anyhow::{bail, Context, Result};
use clap::Args;
use frames::{sequence_frames, Frame, SilhouetteSource};
use handclay_carve::{CarveConfig, Carver, Octree, VoxelModel};
use handclay_config::pose::DOF_NAMES;
use handclay_fit::fitter::Fitter;
use handclay_fit::forearm::{fit_cutting_arm, Pass};
use handclay_fit::init::initial_pose;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Observation};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose, KEYPOINT_NAMES};
use handclay_geometry::image::Mask;
use handclay_ipc_types::CHAINS;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
#[command(after_help = "\
Input: --silhouettes DIR holds <camera>.png per camera of the rig (as `handclay sim` writes them; \
each of its camera's size); --images DIR holds colour camera images <camera>.png, segmented first \
exactly as `handclay segment` does (same flags and defaults; --background DIR of empty frames, or \
--chroma-key).

Start: default, the fitter's search with nothing known; `--start flat`, the thesis's initial pose \
(§3.5.3: the open flat hand placed on the voxel model by its principal axes); `--start FILE`, a pose \
file: a truth.json of `handclay sim`, the output of `handclay fit --json` (JSON Lines: the last \
frame, or the frame --start-pose names), or a pose TOML (its only pose, or --start-pose NAME). \
Joints a file leaves out are the open hand's. A start that the judge does not trust after the \
local fit is searched from, as the tracker does (stage: local, finger_search, search).

--sequence: DIR holds one sub-folder per frame (DIR/0000/<camera>.png, DIR/0001/…; names that \
are numbers sort by value, others by name; plain files in DIR are ignored), each frame tracked \
from the previous result (the tracker, with a single frame's full LM budget rather than the rig's \
few steps per frame). With --images, DIR/<frame>/<camera>.png and one --background for all.

JSON (--json): {\"frame\" (with --sequence), \"dof\": {name: value}, \"keypoints\": {name: [x, y, z]} \
(names and units as sim's truth.json: degrees, mm), \"state\": \"trusted\" | \"lost\", \
\"lost_reason\": null | \"empty_model\" | \"mismatch\" | \"out_of_view\" | \"whole_view\" | …, \
\"lost_detail\", \"observed\": {chain: bool}, \"stage\", \"start\", \"fit_ms\", \"carve_ms\", \
\"segment_ms\", \"unexplained\", \"spurious\", \"rig\", \"level\"}; with --sequence one such \
line per frame (JSON Lines).

--png OUT.png: per camera the silhouette with the fitted hand's projection over it (grey both, \
blue silhouette only, orange hand only) and its skeleton (green trusted, red lost), and a shaded \
view of the fitted hand; with --sequence OUT-<frame>.png per frame.")]
pub struct FitArgs {
    /// Rig: a shipped rig name (see `handclay rigs list`) or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Folder with <camera name>.png silhouettes per camera of the rig.
    #[arg(long, required_unless_present = "images", conflicts_with = "images")]
    pub silhouettes: Option<PathBuf>,
    /// Folder of colour camera images (<camera>.png), segmented as `handclay segment` does.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// With --images: folder of empty frames, <camera>.png and <camera>-<k>.png.
    #[arg(long, requires = "images")]
    pub background: Option<PathBuf>,
    #[command(flatten)]
    pub segment: SegmentFlags,
    /// Finest octree level of the voxel model (6 = 8 mm … 9 = 1 mm cells in a 512 mm cube).
    #[arg(long, default_value_t = 8)]
    pub level: u8,
    /// Starting pose: `flat` (the thesis's initial pose) or a pose file (see below).
    #[arg(long, value_name = "flat|FILE")]
    pub start: Option<String>,
    /// With a --start file of several poses or frames: the one to start from.
    #[arg(long, requires = "start", value_name = "NAME")]
    pub start_pose: Option<String>,
    /// DIR holds numbered frame folders, tracked one after the other.
    #[arg(long)]
    pub sequence: bool,
    #[command(flatten)]
    pub hand: HandArgs,
    /// Print the result as JSON (JSON Lines with --sequence).
    #[arg(long)]
    pub json: bool,
    /// Write a picture of the fit here.
    #[arg(long, value_name = "OUT.png")]
    pub png: Option<PathBuf>,
}

/// Where the first frame's fit starts.
enum Start {
    Search,
    Flat,
    Pose(Box<HandPose>),
}

impl Start {
    fn name(&self) -> &'static str {
        match self {
            Start::Search => "search",
            Start::Flat => "flat",
            Start::Pose(_) => "file",
        }
    }
}

/// The rig's carver and the voxel model it fills, kept across frames.
struct Carving {
    carver: Carver,
    voxels: VoxelModel,
}

impl Carving {
    fn new(cams: &[Camera], level: u8) -> Result<Self> {
        let cfg = CarveConfig {
            level,
            ..CarveConfig::default()
        };
        Ok(Carving {
            carver: Carver::new(cams, cfg).context("setting up the carver")?,
            voxels: VoxelModel::default(),
        })
    }

    /// Carves `masks` and builds the distance field, as `eval` does (pipeline.rs).
    fn carve(&mut self, masks: &[Mask]) -> Result<()> {
        self.carver.set_silhouettes(masks)?;
        let mut octree = Octree::default();
        self.carver.carve_into(&mut octree)?;
        self.voxels
            .update(octree, handclay_carve::DEFAULT_MAX_GRID_CELLS)?;
        self.voxels.build_field(FIELD_BAND);
        Ok(())
    }
}

/// One frame's result, with what the report needs.
struct FrameFit {
    fit: FitResult,
    stage: u8,
    fit_ms: f64,
    carve_ms: Option<f64>,
    segment_ms: Option<f64>,
}

pub fn run(a: FitArgs) -> Result<()> {
    if !(4..=10).contains(&a.level) {
        bail!("--level {}: expected 4..=10", a.level);
    }
    let model = a.hand.model()?;
    let (rig, cams) = load_rig(&a.rig)?;
    let start = match a.start.as_deref() {
        None => Start::Search,
        Some(s) if s.eq_ignore_ascii_case("flat") => Start::Flat,
        Some(file) => Start::Pose(Box::new(start::load(
            Path::new(file),
            a.start_pose.as_deref(),
            &model,
        )?)),
    };
    let (dir, images) = match (&a.silhouettes, &a.images) {
        (Some(d), _) => (d.clone(), false),
        (None, Some(d)) => (d.clone(), true),
        (None, None) => bail!("--silhouettes or --images is needed"),
    };
    if !dir.is_dir() {
        bail!(
            "--{} {}: no such folder",
            if images { "images" } else { "silhouettes" },
            dir.display()
        );
    }
    let frames = if a.sequence {
        sequence_frames(&dir)?
    } else {
        vec![Frame {
            name: None,
            dir: dir.clone(),
        }]
    };
    let mut source = if images {
        SilhouetteSource::images(&a.segment, a.background.as_deref(), &cams)?
    } else {
        SilhouetteSource::Files
    };
    // The full local budget from every start, the previous frame's pose included: offline,
    // accuracy is worth more than the rig's few steps per frame (`FitOptions::tracking`, 6 LM
    // steps, left a 4° turn of the wrist 2.6 mm off, trusted). A loss still runs the searches
    // (`Tracker::step`).
    let options = FitOptions::default();
    let mut tracker = Tracker::new(Fitter::new(&model, options)?);
    let mut carving = Carving::new(&cams, a.level)?;
    for (i, frame) in frames.iter().enumerate() {
        let t = Instant::now();
        let masks = source.masks(&frame.dir, &rig.name, &cams)?;
        let segment_ms = images.then(|| t.elapsed().as_secs_f64() * 1e3);
        let first = (i == 0).then_some(&start);
        let r = fit_frame(&model, &cams, &mut carving, &mut tracker, &masks, first)?;
        let r = FrameFit { segment_ms, ..r };
        let label = frame.name.as_deref();
        if let Some(png) = &a.png {
            let path = match label {
                Some(n) => sequence_png(png, n),
                None => png.clone(),
            };
            picture::fit_picture(&model, &cams, &masks, &r.fit)
                .write_png(&path)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        let report = report(&model, &rig.name, a.level, label, start.name(), &r);
        if a.json && a.sequence {
            println!("{}", serde_json::to_string(&report)?);
        } else if a.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print_summary(&report, &rig.name, cams.len(), &dir);
        }
    }
    Ok(())
}

/// OUT.png → OUT-<frame>.png.
fn sequence_png(png: &Path, frame: &str) -> PathBuf {
    let stem = png.file_stem().map(|s| s.to_string_lossy().into_owned());
    let ext = png.extension().map(|s| s.to_string_lossy().into_owned());
    png.with_file_name(format!(
        "{}-{frame}.{}",
        stem.unwrap_or_else(|| "fit".into()),
        ext.unwrap_or_else(|| "png".into())
    ))
}

/// Carves and fits one frame; `first` is the run's start on its first frame.
fn fit_frame(
    model: &HandModel,
    cams: &[Camera],
    carving: &mut Carving,
    tracker: &mut Tracker,
    masks: &[Mask],
    first: Option<&Start>,
) -> Result<FrameFit> {
    let sil = Silhouettes::new(cams, masks);
    // Nothing to place a hand in (no view, one view, or a view all silhouette): lost before
    // carving, which on an all-white view would carve the cameras' whole common view.
    let nothing = VoxelModel::default();
    let nothing_field = CarvedField::new(&nothing);
    let empty = tracker.fitter.empty(&Observation {
        field: &nothing_field,
        silhouettes: Some(&sil),
    });
    let carve_ms = if empty.is_none() {
        let t = Instant::now();
        carving.carve(masks)?;
        Some(t.elapsed().as_secs_f64() * 1e3)
    } else {
        None
    };
    let field = CarvedField::new(if empty.is_none() {
        &carving.voxels
    } else {
        &nothing
    });
    let obs = Observation {
        field: &field,
        silhouettes: Some(&sil),
    };
    let t = Instant::now();
    match first {
        Some(Start::Pose(p)) => tracker.seed(**p),
        // The thesis's initial pose needs the voxels; with none there is nothing to place.
        Some(Start::Flat) => {
            if let Some(p) = initial_pose(model, &field) {
                tracker.seed(p);
            }
        }
        Some(Start::Search) | None => {}
    }
    let fit = if empty.is_none() {
        fit_cut_arm(model, cams, carving, tracker, masks)?
    } else {
        tracker.step(&obs)?
    };
    Ok(FrameFit {
        fit,
        // Judged lost before any fit: no stage ran.
        stage: if empty.is_none() {
            tracker.last_stage
        } else {
            0
        },
        fit_ms: t.elapsed().as_secs_f64() * 1e3,
        carve_ms,
        segment_ms: None,
    })
}

/// Tracks the frame, cutting a seen forearm off at the prediction's wrist (or one the hull
/// suggests) and again at the fitted wrist (handclay_fit::forearm, which `eval random
/// --forearm` measures and the rig's search runs).
fn fit_cut_arm(
    model: &HandModel,
    cams: &[Camera],
    carving: &mut Carving,
    tracker: &mut Tracker,
    masks: &[Mask],
) -> Result<FitResult> {
    let prediction = tracker.prediction();
    let cut = fit_cutting_arm(
        model,
        cams,
        masks,
        &carving.voxels,
        prediction.as_ref(),
        |obs, pass| match pass {
            Pass::First => tracker.step(obs),
            Pass::From(p) => tracker.fitter.fit(obs, p),
        },
    )?;
    // The refit replaced the tracker's own result: it resumes from it.
    if cut.arm.is_some() && cut.fit.lost.is_none() {
        tracker.resume(cut.fit.pose);
    }
    Ok(cut.fit)
}

/// `Lost::OutOfView { .. }` → "out_of_view": the variant's name in snake case, as the rig's
/// lost reasons are spelled (ipc-types' `lost_reason::name`), and new variants name themselves.
fn lost_name(lost: &Lost) -> String {
    let debug = format!("{lost:?}");
    let variant = debug.split([' ', '{', '(']).next().unwrap_or("");
    let mut out = String::new();
    for (i, c) in variant.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

fn stage_name(stage: u8) -> Option<&'static str> {
    match stage {
        1 => Some("local"),
        2 => Some("local_last"),
        3 => Some("finger_search"),
        4 => Some("search"),
        _ => None,
    }
}

/// The JSON of one frame (module doc; keypoints and DOF as sim's truth.json).
fn report(
    model: &HandModel,
    rig: &str,
    level: u8,
    frame: Option<&str>,
    start: &str,
    r: &FrameFit,
) -> Value {
    let pose = &r.fit.pose;
    let dof: Map<String, Value> = DOF_NAMES
        .iter()
        .zip(pose.dof)
        .map(|(n, v)| (n.to_string(), json!(v)))
        .collect();
    let keypoints = model.skeleton.pose(&pose.dof).keypoints;
    let kp: Map<String, Value> = KEYPOINT_NAMES
        .iter()
        .zip(keypoints.iter())
        .map(|(n, p)| (n.to_string(), json!([p.x, p.y, p.z])))
        .collect();
    let observed: Map<String, Value> = CHAINS
        .iter()
        .zip(r.fit.observed)
        .map(|(n, o)| (n.to_string(), json!(o)))
        .collect();
    let mut out = json!({
        "dof": dof,
        "keypoints": kp,
        "state": if r.fit.lost.is_none() { "trusted" } else { "lost" },
        "lost_reason": r.fit.lost.as_ref().map(lost_name),
        "lost_detail": r.fit.lost.as_ref().map(|l| l.to_string()),
        "observed": observed,
        "stage": stage_name(r.stage),
        "start": start,
        "fit_ms": r.fit_ms,
        "carve_ms": r.carve_ms,
        "segment_ms": r.segment_ms,
        "unexplained": r.fit.agreement.as_ref().map(|a| a.worst_unexplained()),
        "spurious": r.fit.agreement.as_ref().map(|a| a.worst_spurious()),
        "rig": rig,
        "level": level,
        "units": {"angles": "degrees", "lengths": "mm"},
    });
    if let Some(f) = frame {
        out["frame"] = json!(f);
    }
    out
}

/// The readable summary of one frame's report.
fn print_summary(r: &Value, rig: &str, cameras: usize, dir: &Path) {
    let ms = |key: &str, label: &str| {
        r[key]
            .as_f64()
            .map(|v| format!(", {label} {v:.1} ms"))
            .unwrap_or_default()
    };
    let what = match r["frame"].as_str() {
        Some(f) => format!("frame {f}"),
        None => dir.display().to_string(),
    };
    println!(
        "{what}: {} (rig {rig}, {cameras} cameras, level {}; start {}, stage {}{}{}{})",
        match r["lost_detail"].as_str() {
            Some(d) => d.to_string(),
            None => "trusted".into(),
        },
        r["level"],
        r["start"].as_str().unwrap_or("?"),
        r["stage"].as_str().unwrap_or("none"),
        ms("fit_ms", "fit"),
        ms("carve_ms", "carve"),
        ms("segment_ms", "segmentation"),
    );
    let seen: Vec<&str> = CHAINS
        .iter()
        .copied()
        .filter(|c| r["observed"][c].as_bool() == Some(true))
        .collect();
    let unseen: Vec<&str> = CHAINS
        .iter()
        .copied()
        .filter(|c| r["observed"][c].as_bool() != Some(true))
        .collect();
    println!(
        "  observed: {}{}",
        if seen.is_empty() {
            "none".to_string()
        } else {
            seen.join(", ")
        },
        if unseen.is_empty() {
            String::new()
        } else {
            format!("; not observed: {}", unseen.join(", "))
        }
    );
    let d = |n: &str| crate::eval::num(&r["dof"][n]);
    println!(
        "  wrist: rotation ({:.1}, {:.1}, {:.1})°, translation ({:.1}, {:.1}, {:.1}) mm",
        d("wrist_rx"),
        d("wrist_ry"),
        d("wrist_rz"),
        d("wrist_tx"),
        d("wrist_ty"),
        d("wrist_tz")
    );
    for chain in CHAINS {
        let joints: Vec<String> = DOF_NAMES
            .iter()
            .filter_map(|n| n.strip_prefix(chain).and_then(|j| j.strip_prefix('_')))
            .map(|j| format!("{j} {:.1}", d(&format!("{chain}_{j}"))))
            .collect();
        println!("  {chain:7} {}", joints.join("  "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flags_are_consistent() {
        // clap checks its definitions only in debug builds, at parse time: check them here.
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            fit: FitArgs,
        }
        <Cli as clap::CommandFactory>::command().debug_assert();
    }

    #[test]
    fn lost_reasons_are_named_as_the_rig_names_them() {
        assert_eq!(lost_name(&Lost::EmptyModel), "empty_model");
        assert_eq!(lost_name(&Lost::OutOfView { others: 0.1 }), "out_of_view");
        assert_eq!(lost_name(&Lost::WholeView { camera: 2 }), "whole_view");
        let mismatch = Lost::Mismatch {
            unexplained: 0.1,
            spurious: 0.0,
        };
        assert_eq!(lost_name(&mismatch), "mismatch");
    }

    #[test]
    fn sequence_pictures_are_named_by_frame() {
        let p = sequence_png(Path::new("/tmp/out/fit.png"), "0007");
        assert_eq!(p, Path::new("/tmp/out/fit-0007.png"));
    }
}
