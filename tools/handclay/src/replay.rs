//! `handclay replay FILE.mcap`: the recorded frame sets back through carve → fit → clay with
//! the recorded config. Each recorded pose is refitted from the tracker state the live fit
//! started from (recorded in the pose: searches run beside the live tracker, so that state
//! cannot be re-derived from earlier poses) and must come out identical, value for value.

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_carve::{Octree, VoxelModel};
use handclay_fit::fitter::Fitter;
use handclay_fit::shape::evidence::ShapeBelief;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Method, Observation};
use handclay_geometry::hand::shape::Shape;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_ipc_types::{start_flags, FrameSetHeader, HandPoseMsg, HandShapeMsg, N_SHAPE};
use handclay_recorder::channels::Channels;
use handclay_recorder::native;
use handclay_recorder::reader::{self, Recording};
use handclay_recorder::record::RIG_METADATA;
use handclay_recorder::topics::{self, TopicSet};
use handclay_rig_node::config::RigConfig;
use handclay_rig_node::fit::{fit_octree, pose_message, start_of, FrameStamps};
use handclay_rig_node::views::{self, Carvers};
use serde::Serialize;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A recording of `handclay record` (with its frames and poses: topics frames,pose).
    pub file: PathBuf,
    /// Write what the replay produces here, like a recording (frames, poses, clay, Foxglove).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `max`: as fast as it goes; `recorded`: at the recorded pace.
    #[arg(long, default_value = "max")]
    pub speed: String,
    /// Replay what is readable before the first bad record of a truncated or corrupt file.
    #[arg(long)]
    pub salvage: bool,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Default, Serialize)]
pub struct ReplayReport {
    pub poses: usize,
    /// Recorded poses refitted to the same 31 values, bit for bit.
    pub identical: usize,
    pub different: usize,
    /// Largest difference of a DOF between a replayed and its recorded pose (deg or mm).
    pub max_difference: f64,
    /// Recorded poses whose frame set is not in the file (the recorder dropped it).
    pub missing_frames: usize,
    pub fitted_on_voxels: usize,
    pub fit_ms_median: f64,
    pub clay_steps: usize,
    /// The replayed clay against the recorded one (None: the rig had no clay).
    pub clay: Option<crate::clay_replay::ClayReplayReport>,
    pub damage: Option<String>,
    pub seconds: f64,
}

pub fn run(a: ReplayArgs) -> Result<()> {
    let realtime = match a.speed.as_str() {
        "max" => false,
        "recorded" => true,
        s => bail!("--speed '{s}': expected recorded or max"),
    };
    let rec =
        reader::read_file(&a.file).with_context(|| format!("reading {}", a.file.display()))?;
    if let Some(d) = &rec.damage {
        if !a.salvage {
            bail!(
                "{}: {d}; {} messages are readable before it — pass --salvage to replay them",
                a.file.display(),
                rec.messages.len()
            );
        }
        eprintln!(
            "{}: {d}; salvaging the {} messages before it",
            a.file.display(),
            rec.messages.len()
        );
    }
    let report = replay(&rec, a.out.as_ref(), realtime)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "replayed {} poses in {:.1} s: {} identical to the recording, {} different (max {:.3e}), {} without their frame set, {} on voxels; fit p50 {:.2} ms; {} clay steps{}{}",
            report.poses,
            report.seconds,
            report.identical,
            report.different,
            report.max_difference,
            report.missing_frames,
            report.fitted_on_voxels,
            report.fit_ms_median,
            report.clay_steps,
            match &report.clay {
                Some(c) if c.compared => format!(
                    " ({} identical to the recorded clay, {} different)",
                    c.identical, c.different
                ),
                Some(c) => format!(
                    " (not compared: {})",
                    c.not_compared.as_deref().unwrap_or("?")
                ),
                None => String::new(),
            },
            a.out.as_ref().map(|p| format!("; written to {}", p.display())).unwrap_or_default()
        );
    }
    if report.different > 0 {
        bail!(
            "{} replayed poses differ from the recording",
            report.different
        );
    }
    if let Some(c) = report.clay.as_ref().filter(|c| c.different > 0) {
        bail!(
            "{} replayed clay surfaces differ from the recording (by up to {:.3e} mm)",
            c.different,
            c.max_difference_mm
        );
    }
    Ok(())
}

/// The rig config a recording was made with (its metadata), parsed, and its text.
pub fn config_of(rec: &Recording) -> Result<(RigConfig, String)> {
    let text = rec
        .metadata
        .get(RIG_METADATA)
        .and_then(|m| m.get("config"))
        .filter(|t| !t.is_empty())
        .context("the recording has no rig config (metadata 'handclay.rig'): was it written by `handclay record`?")?;
    Ok((
        RigConfig::parse(text, "the recording's rig config", None)?,
        text.clone(),
    ))
}

fn check_channel(rec: &Recording, topic: &str, layout: &native::Layout) -> Result<()> {
    let c = rec.channel_of(topic).with_context(|| {
        format!("the recording has no {topic} channel (record with --topics frames,pose,…)")
    })?;
    native::check_schema(&c.schema_name, layout).with_context(|| topic.to_string())?;
    Ok(())
}

pub fn replay(rec: &Recording, out: Option<&PathBuf>, realtime: bool) -> Result<ReplayReport> {
    let (cfg, config_text) = config_of(rec)?;
    check_channel(rec, topics::FRAMES, &native::frames())?;
    check_channel(rec, topics::POSE, &native::pose())?;
    let cams = cfg.cameras()?;
    let (model, shapes) = recorded_hands(rec, &cfg)?;
    let truth_model = HandModel::new(cfg.sim_hand_spec()?);
    let method = Method::parse(&cfg.fit.method).context("fit.method")?;
    let fitter = Fitter::new(&model, FitOptions::tracking(method))?;
    let mut tracker = Tracker::new(fitter);
    let mut carvers = rig_carvers(&cfg, &cams)?;
    let mut cutter = handclay_rig_node::forearm::Cutter::new(model.clone());
    let mut clay = crate::clay_replay::ClayReplay::new(rec, &cfg, &model)?;

    // Frame sets by sequence (the index of their message).
    let mut frames: HashMap<u64, usize> = HashMap::new();
    for (i, m) in rec.messages.iter().enumerate() {
        if rec
            .channels
            .get(&m.channel)
            .is_some_and(|c| c.topic == topics::FRAMES)
        {
            let (h, _) = native::frame_set(&m.data).context("a recorded frame set")?;
            frames.insert(h.sequence, i);
        }
    }
    let mut writer = match out {
        Some(path) => {
            let ctx = foxglove::Context::new();
            let h = foxglove::McapWriter::with_options(
                foxglove::McapWriteOptions::new()
                    .compression(Some(foxglove::McapCompression::Lz4))
                    .profile("handclay"),
            )
            .context(&ctx)
            .create_new_buffered_file(path)
            .with_context(|| format!("creating {}", path.display()))?;
            let mut meta = rec.metadata.get(RIG_METADATA).cloned().unwrap_or_default();
            meta.insert("config".into(), config_text.clone());
            meta.insert("replayed_from".into(), "handclay replay".into());
            h.write_metadata(RIG_METADATA, meta)?;
            let mut channels = Channels::new(ctx, TopicSet::all())?;
            channels.set_hand(model.spec.clone());
            Some((h, channels))
        }
        None => None,
    };

    let mut topology_written = false;
    let no_voxels = VoxelModel::default();
    let mut voxels = VoxelModel::default();
    let mut report = ReplayReport::default();
    let mut fit_ms = Vec::new();
    let started = Instant::now();
    let mut first_log: Option<u64> = None;
    for m in rec.topic(topics::POSE) {
        let live: HandPoseMsg = native::read(&m.data, "recorded pose")?;
        report.poses += 1;
        let Some(&fi) = frames.get(&live.sequence) else {
            report.missing_frames += 1;
            continue;
        };
        let fm = &rec.messages[fi];
        if realtime {
            let f = *first_log.get_or_insert(fm.log_time);
            let due = Duration::from_nanos(fm.log_time.saturating_sub(f));
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let (fh, px) = native::frame_set(&fm.data)?;
        let n = fh.width as usize * fh.height as usize;
        let masks = masks_of(&fh, px, cams.len())?;
        // As live: only the cameras with an image are views, and a forearm carve cut off is
        // cut again at the recorded plane.
        let images: Vec<&[u8]> = px.chunks_exact(n).collect();
        let mut cut_octree = Octree::default();
        let recut = handclay_rig_node::forearm::recut(
            &mut cutter,
            &mut carvers,
            &images,
            fh.missing_views,
            &live.wrist_cut,
            &mut cut_octree,
        )?;
        let was_cut = recut.is_some();
        let sil =
            recut.unwrap_or_else(|| views::present_silhouettes(&cams, &masks, fh.missing_views));
        tracker.restore(start_of(&live));
        // The hand the live fit had: the online calibration's shape of that version.
        let version = tracker.calibration.as_ref().map_or(0, |c| c.version);
        if live.shape_version != version {
            let s = shapes
                .iter()
                .find(|m| m.version == live.shape_version)
                .with_context(|| {
                    format!(
                        "pose {} was fitted with hand shape version {}, which the recording does not hold",
                        live.sequence, live.shape_version
                    )
                })?;
            tracker.set_shape(s.version, Shape(s.shape), belief_of(s));
            if let Some((_, ch)) = writer.as_mut() {
                ch.hand_shape(s, m.log_time);
            }
        }
        let t0 = Instant::now();
        let on_voxels = live.start_flags & start_flags::ON_VOXELS != 0;
        if on_voxels {
            report.fitted_on_voxels += 1;
        }
        let r = if let Some(why) = views::too_few_views(cams.len(), fh.missing_views) {
            tracker.lose(why)
        } else if on_voxels {
            let mut octree = cut_octree;
            if !was_cut {
                carvers.carve(&images, fh.missing_views, &mut octree)?;
            }
            let s = cfg.fit.silhouettes.then_some(&sil);
            fit_octree(&mut tracker, &mut voxels, octree, s, true)?
        } else {
            let field = CarvedField::new(&no_voxels);
            tracker.step_local(&Observation {
                field: &field,
                silhouettes: Some(&sil),
            })?
        };
        fit_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let diff = r
            .pose
            .dof
            .iter()
            .zip(live.dof)
            .map(|(a, b)| {
                if a.to_bits() == b.to_bits() {
                    0.0
                } else {
                    (a - b).abs()
                }
            })
            .fold(0.0, f64::max);
        if r.pose
            .dof
            .iter()
            .zip(live.dof)
            .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            report.identical += 1;
        } else {
            report.different += 1;
            report.max_difference =
                report
                    .max_difference
                    .max(if diff.is_nan() { f64::INFINITY } else { diff });
        }
        let stamps = FrameStamps {
            sequence: live.sequence,
            capture_ns: live.capture_ns,
            frame_published_ns: live.frame_published_ns,
            carve_start_ns: live.carve_start_ns,
            carve_done_ns: live.carve_done_ns,
            frames_handover_ns: live.frames_handover_ns,
            truth: (fh.truth_valid != 0).then_some(fh.truth_dof),
            wrist_cut: live.wrist_cut,
        };
        let mut msg = pose_message(
            &truth_model,
            &stamps,
            &r,
            live.fit_start_ns,
            live.fit_done_ns,
            &tracker,
        );
        msg.start_flags = live.start_flags;
        msg.start_last = live.start_last;
        msg.start_previous = live.start_previous;
        let mut surface = None;
        if let Some(c) = clay.as_mut() {
            let shape = shape_of(&shapes, msg.shape_version);
            surface = c.pose(&msg, shape, rec)?;
        }
        if let Some((_, ch)) = writer.as_mut() {
            ch.frames(&fh, px, fm.log_time);
            ch.pose(&msg, m.log_time);
            if let (Some(c), Some(st)) = (clay.as_ref(), surface) {
                if let (false, Some(sc)) = (topology_written, c.clay.surface_clay()) {
                    topology_written = true;
                    let quads: Vec<handclay_ipc_types::Quad> = sc
                        .surface
                        .faces()
                        .iter()
                        .map(|f| handclay_ipc_types::Quad { v: *f })
                        .collect();
                    let th = handclay_ipc_types::ClayTopologyHeader {
                        topology_version: 1,
                        vertices: st.vertices.len() as u32,
                        quads: quads.len() as u64,
                    };
                    ch.clay_topology(&th, &quads, m.log_time);
                }
                ch.clay_step(&st.header, m.log_time);
                ch.clay_surface(&st.header, &st.vertices, m.log_time);
            }
        }
    }
    if let Some((h, _)) = writer {
        h.close().context("finishing the replay's recording")?;
    }
    if let Some(c) = clay {
        report.clay_steps = c.report.steps;
        report.clay = Some(c.report);
    }
    fit_ms.sort_by(f64::total_cmp);
    report.fit_ms_median = fit_ms.get(fit_ms.len() / 2).copied().unwrap_or(0.0);
    report.damage = rec.damage.as_ref().map(|d| d.to_string());
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// The rig's hand a recording was made with (its metadata; the config's file otherwise) and
/// the hand shapes the live fit published.
pub fn recorded_hands(rec: &Recording, cfg: &RigConfig) -> Result<(HandModel, Vec<HandShapeMsg>)> {
    let spec = match handclay_recorder::shape::recorded_hand(rec, "the recording") {
        Ok(s) => s,
        Err(_) => cfg.hand_spec()?,
    };
    let shapes = handclay_recorder::shape::shapes(rec).map_err(|e| anyhow::anyhow!(e))?;
    Ok((HandModel::new(spec), shapes))
}

/// The shape of `version` among the recorded ones (0: the hand file's own).
pub fn shape_of(shapes: &[HandShapeMsg], version: u32) -> [f64; N_SHAPE] {
    shapes
        .iter()
        .find(|m| m.version == version)
        .map(|m| m.shape)
        .unwrap_or([0.0; N_SHAPE])
}

/// The belief a recorded shape carries (its mean and information).
pub fn belief_of(m: &HandShapeMsg) -> ShapeBelief {
    ShapeBelief {
        mean: Shape(m.shape),
        info: nalgebra::DMatrix::from_row_slice(N_SHAPE, N_SHAPE, &m.info),
    }
}

/// A recorded frame set's images as masks, one per camera of the rig.
pub fn masks_of(fh: &FrameSetHeader, px: &[u8], cameras: usize) -> Result<Vec<Mask>> {
    let n = fh.width as usize * fh.height as usize;
    let masks: Vec<Mask> = px
        .chunks_exact(n.max(1))
        .map(|d| Mask {
            width: fh.width,
            height: fh.height,
            data: d.to_vec(),
        })
        .collect();
    anyhow::ensure!(
        masks.len() == cameras,
        "frame {}: {} images for {} cameras",
        fh.sequence,
        masks.len(),
        cameras
    );
    Ok(masks)
}

/// The carvers the rig's carve stage builds from its config (one for the cameras present
/// when a frame set has views missing).
pub fn rig_carvers(cfg: &RigConfig, cams: &[handclay_geometry::camera::Camera]) -> Result<Carvers> {
    Carvers::new(cams, cfg.carve_config())
}
