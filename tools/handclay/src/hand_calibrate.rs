//! `handclay hand calibrate`: the user's hand from frames of it (or from a rig's recording),
//! written as a hand file every `--hand` reads. The work is the fit library's
//! (`handclay_fit::shape::calibrate`); this reads the frames as `handclay fit` does and reports.

use crate::fit::frames::{sequence_frames, Frame, SilhouetteSource};
use crate::inputs::{load_rig, HandArgs};
use crate::segment::SegmentFlags;
use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_carve::{CarveConfig, Carver};
use handclay_config::hand::HandSpec;
use handclay_fit::shape::armed::{calibrate_cutting_arms, ArmedCalibration, FrameViews};
use handclay_fit::shape::calibrate::{Calibration, CalibrationOptions, MIN_EXPLAINED_SHARE};
use handclay_fit::shape::dimensions::{dimensions, Dimension};
use handclay_geometry::hand::HandModel;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
#[command(after_help = "\
Frames: each DIR is one frame as `handclay fit` reads it (<camera>.png silhouettes, or colour \
images with --images and --background / --chroma-key); --sequence DIR takes every numbered \
sub-folder of DIR instead. Any poses work; what the frames show decides what they can tell:
  - the scale, the palm's length, width and thickness, each finger's section: any frame;
  - a phalanx's length apart from its neighbours' (the split between proximal, middle and \
distal): frames with that finger bent at its PIP and DIP joints (straight fingers show only \
their length in all);
  - the thumb's metacarpal and CM position: frames with the thumb moved through its range \
(across the palm, out to the side) — at rest its CM and metacarpal move its skin alike;
  - a finger's metacarpal: only with the palm cupped (its CM joint bent), hardly ever: it is \
inside the palm and follows the palm's length.
Eight frames of varied poses (some fist, some spread, the thumb both ways) constrain most \
parameters. A parameter the frames do not constrain (its spread after them over half its \
prior's) keeps the starting hand's proportion and is named, in the output and in the file's \
header.

A forearm in view is cut off each frame 4 mm into the palm from the wrist of the pose found \
(with the start hand, then again with the calibrated one, until the cuts settle); where the \
palm ends is then where it is cut, so the palm's length keeps the start's proportion (named). \
With a forearm the poses are found less well (random poses: 2–26 mm off) and the calibration \
is coarser: frames without the arm calibrate best.

The calibrated hand must explain (the judge agreeing with the silhouettes) at least 3 in 4 of \
the frames; otherwise nothing is written and the command fails (--keep-unexplained writes it).

--from-recording F.mcap: the shape a rig's online calibration reached (the recording's last \
/hand/shape message, on the hand file the rig started from, kept in the recording).

JSON (--json): {\"frames\": [{\"frame\", \"used\", \"cost\", \"unexplained\", \"spurious\", \
\"disagrees\", \"searches\"}], \"dimensions\": [{\"name\", \"unit\", \"value\", \"sigma\", \
\"start\", \"constrained\"}], \"not_constrained\": [names], \"ms\", \"arm_cut_frames\", \
\"recuts\", \"explained_frames\", \"written\", \"out\"}")]
pub struct CalibrateHandArgs {
    /// Rig: a shipped rig name or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Octree level of the voxel models the searches place the hand on.
    #[arg(long, default_value_t = 8)]
    pub level: u8,
    /// The frames: one folder each (see below).
    #[arg(value_name = "DIR", conflicts_with_all = ["sequence", "from_recording"])]
    pub frames: Vec<PathBuf>,
    /// A folder of numbered frame folders, instead of DIR….
    #[arg(long, value_name = "DIR", conflicts_with = "from_recording")]
    pub sequence: Option<PathBuf>,
    /// The frames hold colour camera images (segmented as `handclay segment` does).
    #[arg(long)]
    pub images: bool,
    /// With --images: folder of empty frames, <camera>.png and <camera>-<k>.png.
    #[arg(long, requires = "images")]
    pub background: Option<PathBuf>,
    #[command(flatten)]
    pub segment: SegmentFlags,
    /// Instead of frames: a rig's recording (its online calibration's shape).
    #[arg(long, value_name = "F.mcap")]
    pub from_recording: Option<PathBuf>,
    /// The calibrated hand file to write (an existing file is refused unless --force).
    #[arg(long, value_name = "HAND.toml")]
    pub out: PathBuf,
    /// Replace an existing --out.
    #[arg(long)]
    pub force: bool,
    /// Write the file even when the calibrated hand leaves more than a quarter of the frames
    /// unexplained (it is then refused: a hand that does not explain its frames is no
    /// measurement of them).
    #[arg(long)]
    pub keep_unexplained: bool,
    /// The starting hand (default: the shipped adult hand).
    #[command(flatten)]
    pub hand: HandArgs,
    /// Print the result as JSON (see below).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: CalibrateHandArgs) -> Result<()> {
    if a.out.exists() && !a.force {
        bail!(
            "--out {}: the file exists (pass --force to replace it)",
            a.out.display()
        );
    }
    if let Some(rec) = &a.from_recording {
        return from_recording(rec, &a);
    }
    if !(4..=10).contains(&a.level) {
        bail!("--level {}: expected 4..=10", a.level);
    }
    let model = a.hand.model()?;
    let (rig, cams) = load_rig(&a.rig)?;
    let frames: Vec<Frame> = match &a.sequence {
        Some(d) => sequence_frames(d)?,
        None if a.frames.is_empty() => {
            bail!("no frames: give one folder per frame (DIR…) or --sequence DIR")
        }
        None => a
            .frames
            .iter()
            .map(|d| Frame {
                name: Some(d.display().to_string()),
                dir: d.clone(),
            })
            .collect(),
    };
    let mut source = if a.images {
        SilhouetteSource::images(&a.segment, a.background.as_deref(), &cams)?
    } else {
        SilhouetteSource::Files
    };
    let mut carver = Carver::new(
        &cams,
        CarveConfig {
            level: a.level,
            ..CarveConfig::default()
        },
    )
    .context("setting up the carver")?;
    let t = Instant::now();
    let mut views = Vec::new();
    for f in &frames {
        let name = f
            .name
            .clone()
            .unwrap_or_else(|| f.dir.display().to_string());
        let masks = source
            .masks(&f.dir, &rig.name, &cams)
            .with_context(|| format!("frame {name}"))?;
        views.push(FrameViews::carve(&mut carver, masks).with_context(|| format!("frame {name}"))?);
    }
    let ArmedCalibration {
        calibration: cal,
        armed_frames: armed,
        recuts,
    } = calibrate_cutting_arms(&model, &cams, &views, &CalibrationOptions::default())?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let dims = dimensions(&cal.base, &cal.shape, &cal.covariance, &cal.constrained);
    let names: Vec<String> = frames
        .iter()
        .map(|f| {
            f.name
                .clone()
                .unwrap_or_else(|| f.dir.display().to_string())
        })
        .collect();
    let comment = header(&a, &rig.name, &model, &cal, &dims, &names);
    let explained = cal.explained_frames();
    let write = cal.is_explained() || a.keep_unexplained;
    if write {
        write_hand(&a.out, &cal.spec, &comment)?;
    }
    let refused = || {
        anyhow::anyhow!(
            "the calibrated hand explains only {explained} of the {} frames (at least {:.0} % needed): {} not written{}",
            frames.len(),
            100.0 * MIN_EXPLAINED_SHARE,
            a.out.display(),
            if armed > 0 {
                "; with a forearm in view the poses are found less well — calibrate from frames \
                 without the arm if you can (or pass --keep-unexplained to write it anyway)"
            } else {
                " (pass --keep-unexplained to write it anyway)"
            }
        )
    };
    if a.json {
        let doc = json!({
            "frames": cal.frames.iter().zip(&names).map(|(f, n)| json!({
                "frame": n, "used": f.used, "cost": f.cost, "unexplained": f.unexplained,
                "spurious": f.spurious, "disagrees": f.disagrees, "searches": f.searches,
            })).collect::<Vec<_>>(),
            "dimensions": dims.iter().map(|d| json!({
                "name": d.name, "unit": d.unit, "value": d.value, "sigma": d.sigma,
                "start": d.start, "constrained": d.constrained,
            })).collect::<Vec<_>>(),
            "not_constrained": dims.iter().filter(|d| !d.constrained).map(|d| d.name).collect::<Vec<_>>(),
            "ms": ms,
            "arm_cut_frames": armed,
            "recuts": recuts,
            "explained_frames": explained,
            "written": write,
            "out": a.out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return if write { Ok(()) } else { Err(refused()) };
    }
    println!(
        "hand calibrate: {} frames, rig {}, level {}, from '{}': {:.1} s",
        frames.len(),
        rig.name,
        a.level,
        model.spec.name,
        ms / 1e3
    );
    if armed > 0 {
        println!(
            "a forearm cut off {armed} of the frames at the hand's wrist; calibrated again on frames cut at the calibrated wrists {recuts} time(s)"
        );
    }
    print_dimensions(&dims);
    println!("frames (the objective at the calibrated hand, mm², and the judge's worst view):");
    for (f, n) in cal.frames.iter().zip(&names) {
        println!(
            "  {n}: {:.1} mm², {:.1} % unexplained, {:.1} % spurious{}{}",
            f.cost,
            100.0 * f.unexplained,
            100.0 * f.spurious,
            if f.used {
                ""
            } else {
                " — left out (no pose found that the hand explains)"
            },
            if f.disagrees && f.used {
                " — disagrees with the silhouettes"
            } else {
                ""
            },
        );
    }
    if !write {
        return Err(refused());
    }
    println!(
        "{explained} of {} frames explained; wrote {}",
        frames.len(),
        a.out.display()
    );
    Ok(())
}

/// The dimensions' table (shared with `--from-recording`).
pub fn print_dimensions(dims: &[Dimension]) {
    println!(
        "{:>18} {:>10} {:>8} {:>10}",
        "dimension", "value", "± σ", "start"
    );
    for d in dims {
        println!(
            "{:>18} {:>10.3} {:>8.3} {:>10.3} {}{}",
            d.name,
            d.value,
            d.sigma,
            d.start,
            d.unit,
            if d.constrained {
                ""
            } else {
                "   not constrained by the frames: kept the start's proportion"
            }
        );
    }
}

/// The calibrated file's header: how and when, from what, and what the frames left open.
fn header(
    a: &CalibrateHandArgs,
    rig: &str,
    model: &HandModel,
    cal: &Calibration,
    dims: &[Dimension],
    frames: &[String],
) -> String {
    let open: Vec<&str> = dims
        .iter()
        .filter(|d| !d.constrained)
        .map(|d| d.name)
        .collect();
    format!(
        "Calibrated by `handclay hand calibrate` on {} from {} frames ({}) through rig {rig} at \
         level {},\nstarting from the hand '{}'{}; {} of them used.\nNot constrained by the \
         frames (kept the starting hand's proportion): {}.",
        utc_date(),
        frames.len(),
        frames.join(", "),
        a.level,
        model.spec.name,
        a.hand
            .hand
            .as_ref()
            .map(|p| format!(" ({})", p.display()))
            .unwrap_or_default(),
        cal.frames.iter().filter(|f| f.used).count(),
        if open.is_empty() {
            "none".into()
        } else {
            open.join(", ")
        }
    )
}

/// Writes a hand file (a new name: the calibrated hand's file stem).
pub fn write_hand(out: &Path, spec: &HandSpec, comment: &str) -> Result<()> {
    let mut spec = spec.clone();
    if let Some(stem) = out.file_stem() {
        spec.name = stem.to_string_lossy().into_owned();
    }
    let text = spec.to_toml(comment);
    // What is written must read back as this hand (every `--hand` reads it).
    HandSpec::parse(&text, &out.display().to_string())
        .context("the calibrated hand file does not read back")?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))
}

/// Today's date, UTC (YYYY-MM-DD).
pub fn utc_date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    // Howard Hinnant's days-to-civil.
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn from_recording(rec: &Path, a: &CalibrateHandArgs) -> Result<()> {
    let found = handclay_recorder::shape::last_shape(rec)
        .with_context(|| format!("--from-recording {}", rec.display()))?;
    let dims = dimensions(
        &found.base,
        &found.shape,
        &found.covariance,
        &found.constrained,
    );
    let open: Vec<&str> = dims
        .iter()
        .filter(|d| !d.constrained)
        .map(|d| d.name)
        .collect();
    let comment = format!(
        "Calibrated online by a handclay rig (shape version {}, {}), read by `handclay hand \
         calibrate --from-recording {}` on {},\nstarting from the hand '{}'.\nNot constrained \
         (kept the starting hand's proportion): {}.",
        found.version,
        if found.settled {
            format!("settled after {} followed frames", found.settled_at)
        } else {
            "not yet settled when the recording ended".into()
        },
        rec.display(),
        utc_date(),
        found.base.name,
        if open.is_empty() {
            "none".into()
        } else {
            open.join(", ")
        }
    );
    write_hand(
        &a.out,
        &handclay_geometry::hand::shape::apply(&found.base, &found.shape),
        &comment,
    )?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "version": found.version, "settled": found.settled,
                "dimensions": dims.iter().map(|d| json!({
                    "name": d.name, "unit": d.unit, "value": d.value, "sigma": d.sigma,
                    "start": d.start, "constrained": d.constrained,
                })).collect::<Vec<_>>(),
                "out": a.out.display().to_string(),
            }))?
        );
        return Ok(());
    }
    println!(
        "{}: the online calibration's shape version {}{}",
        rec.display(),
        found.version,
        if found.settled {
            ", settled"
        } else {
            ", not yet settled"
        }
    );
    print_dimensions(&dims);
    println!("wrote {}", a.out.display());
    Ok(())
}
