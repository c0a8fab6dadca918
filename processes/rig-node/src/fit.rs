//! The fit process: tracks the hand (handclay-fit's Tracker) and publishes the pose with every
//! stage's stamps. When the frame carried the simulator's true pose it also measures the
//! keypoint error.
//!
//! On silhouettes (the default, `fit.silhouettes` with the `lm` method) a frame is fitted as
//! soon as carve sends its silhouettes — before carve has carved its octree: the local fits
//! read only the silhouettes, so the octree is off the pose's path. The octrees are kept for
//! what needs them, the search after a loss (it places the hand on the voxel model) and the
//! voxel methods; a frame whose silhouettes cannot be used waits for its octree instead.

use crate::config::RigConfig;
use crate::ports;
use crate::recovery::{whole_views, Job, Recovery, WholeViews};
use crate::runtime::{event_loop, NodeContext, StatsPublisher};
use crate::shape_worker::{shape_message, ShapeWorker};
use crate::views;
use anyhow::Result;
use handclay_carve::{Leaf, Octree, VoxelModel, DEFAULT_MAX_GRID_CELLS};
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::{Crop, Silhouettes};
use handclay_fit::tracking::{StartState, Tracker};
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Method, Observation};
use handclay_geometry::hand::{HandModel, HandPose, N_DOF};
use handclay_geometry::image::Mask;
use handclay_ipc_types::{
    lost_reason, service, silhouette_flags, start_flags, HandPoseMsg, OctreeHeader,
    SilhouetteSetHeader, Stage, TrackingState, WristCut, EVENT_OCTREE_TAKEN, EVENT_SAMPLE_SENT,
};
use iceoryx2::prelude::*;
use std::time::Duration;

/// Cells of band around the outer model in which distances are exact (as `handclay eval`).
pub use handclay_fit::forearm::FIELD_BAND;

/// A frame's stamps and truth, from its silhouettes or its octree (whichever fit fitted).
#[derive(Clone, Copy, Debug)]
pub struct FrameStamps {
    pub sequence: u64,
    pub capture_ns: u64,
    pub frame_published_ns: u64,
    pub carve_start_ns: u64,
    /// Carve sent what fit fitted.
    pub carve_done_ns: u64,
    pub frames_handover_ns: u64,
    pub truth: Option<[f64; N_DOF]>,
    /// Where carve cut a seen forearm off (none: not cut).
    pub wrist_cut: WristCut,
}

impl From<&OctreeHeader> for FrameStamps {
    fn from(h: &OctreeHeader) -> Self {
        FrameStamps {
            sequence: h.sequence,
            capture_ns: h.capture_ns,
            frame_published_ns: h.frame_published_ns,
            carve_start_ns: h.carve_start_ns,
            carve_done_ns: h.carve_done_ns,
            frames_handover_ns: h.frames_handover_ns,
            truth: (h.truth_valid != 0).then_some(h.truth_dof),
            wrist_cut: h.wrist_cut,
        }
    }
}

impl From<&SilhouetteSetHeader> for FrameStamps {
    fn from(h: &SilhouetteSetHeader) -> Self {
        FrameStamps {
            sequence: h.sequence,
            capture_ns: h.capture_ns,
            frame_published_ns: h.frame_published_ns,
            carve_start_ns: h.carve_start_ns,
            carve_done_ns: h.sent_ns,
            frames_handover_ns: h.frames_handover_ns,
            truth: (h.truth_valid != 0).then_some(h.truth_dof),
            wrist_cut: h.wrist_cut,
        }
    }
}

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    // The rig's hand; the simulator's (the truth's keypoints) may be another person's.
    let model = HandModel::new(cfg.hand_spec()?);
    let truth_model = HandModel::new(cfg.sim_hand_spec()?);
    let method = Method::parse(&cfg.fit.method)
        .ok_or_else(|| anyhow::anyhow!("fit.method '{}'", cfg.fit.method))?;
    let fitter = Fitter::new(&model, FitOptions::tracking(method))?;
    let mut tracker = Tracker::new(fitter);
    // The hand's shape refined while tracking; its batches run on a worker.
    let cams = cfg.cameras()?;
    let mut shaper = if cfg.fit.calibrate_hand && tracker.calibrate_online() {
        Some(ShapeWorker::start(
            model.clone(),
            cams.clone(),
            cfg.carve_config(),
        )?)
    } else {
        None
    };
    // Searches run beside the tracker: a loss never stalls the pose stream.
    let mut recovery = Recovery::start(
        FitOptions {
            method,
            ..FitOptions::default()
        },
        model.clone(),
        cams.clone(),
        cfg.carve_config(),
    )?;
    let on_silhouettes = cfg.fit.silhouettes && method == Method::Lm;
    let node = ctx.node(Stage::Fit)?;
    let silhouettes_sub = ports::silhouettes(&node, &ctx.run_id)?
        .subscriber_builder()
        .buffer_size(4)
        .create()
        .map_err(|e| anyhow::anyhow!("silhouettes subscriber: {e:?}"))?;
    let subscriber = ports::octree(&node, &ctx.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("octree subscriber: {e:?}"))?;
    let octree_ready = ports::event(&node, &service::octree_ready(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("octree listener: {e:?}"))?;
    let taken = ports::event(&node, &service::octree_taken(&ctx.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("octree-taken notifier: {e:?}"))?;
    let publisher = ports::pose(&node, &ctx.run_id)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose publisher: {e:?}"))?;
    let ready = ports::event(&node, &service::pose_ready(&ctx.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose notifier: {e:?}"))?;
    let shape_pub = ports::hand_shape(&node, &ctx.run_id)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("hand shape publisher: {e:?}"))?;
    let publish_shape = |tracker: &Tracker<'_>, sequence: u64| -> Result<()> {
        if let Some(c) = &tracker.calibration {
            tracing::info!(
                version = c.version,
                settled = c.settled,
                keyframes = c.keyframes(),
                batches = c.batches,
                scale = c.model.scale(),
                "hand shape"
            );
            shape_pub
                .send_copy(shape_message(c, sequence))
                .map_err(|e| anyhow::anyhow!("send hand shape: {e:?}"))?;
        }
        Ok(())
    };
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Fit)?;
    let clock = ctx.clock.clone();
    let mut voxels = VoxelModel::default();
    // What a fit on silhouettes is given as its voxel model: it reads none (`Fitter::empty`),
    // and building a field's moments and samples each frame would cost 0.2 ms for nothing.
    let no_voxels = VoxelModel::default();
    // The newest octree received (leaves only: its voxel model is built when needed).
    let mut octree = Octree::default();
    let mut octree_hdr: Option<OctreeHeader> = None;
    // Silhouette sets kept for the frames fitted on the voxels (by sequence).
    let mut sets: Vec<(SilhouetteSetHeader, Vec<u8>)> = Vec::new();
    // A loss on silhouettes whose search waits for that frame's octree.
    let mut pending: Option<(u64, Silhouettes, Option<WholeViews>)> = None;
    // The last loss's octree was empty (a view sees nothing): no search can place a hand on
    // it, so until one can, "searching" is published as what it is, an empty model.
    let mut unsearchable = false;
    // A frame whose silhouettes could not be used: fitted on its octree.
    let mut on_voxels: Option<u64> = None;
    let mut last_stats_ns = 0u64;
    let mut last_done_ns = 0u64;

    event_loop(
        ctx,
        &node,
        &[&octree_ready],
        Duration::from_millis(100),
        |_wake| {
            let mut newest_octree = false;
            while let Some(s) = subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("receive octree: {e:?}"))?
            {
                if !on_silhouettes {
                    stats.stats.received += 1;
                    if newest_octree {
                        stats.stats.dropped += 1;
                    }
                }
                let hdr: OctreeHeader = *s.user_header();
                octree.origin = hdr.origin;
                octree.side = hdr.side;
                octree.level = hdr.level as u8;
                octree.unknown_outside = hdr.flags & 1 != 0;
                octree.leaves.clear();
                octree.leaves.extend(s.payload().iter().map(|r| Leaf {
                    x: r.x,
                    y: r.y,
                    z: r.z,
                    level: r.level,
                    color: r.color,
                }));
                octree_hdr = Some(hdr);
                newest_octree = true;
            }
            let mut newest_set = None;
            while let Some(g) = silhouettes_sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive silhouettes: {e:?}"))?
            {
                if on_silhouettes {
                    stats.stats.received += 1;
                    // Only the newest is copied out; an older one is dropped unread.
                    if newest_set.replace(g).is_some() {
                        stats.stats.dropped += 1;
                    }
                } else {
                    if sets.len() >= 4 {
                        sets.remove(0);
                    }
                    sets.push((*g.user_header(), g.payload().to_vec()));
                }
            }
            // The newest frame's sequence: a shape adopted now is first used on it.
            let next_sequence = newest_set
                .as_ref()
                .map(|g| g.user_header().sequence)
                .unwrap_or(0);
            // A search finished: tracking resumes from what it found (with the hand shape it
            // bootstrapped, if it had to).
            if let Some(f) = recovery.poll()? {
                tracing::debug!(
                    sequence = f.sequence,
                    ms = f.ms,
                    found = f.result.lost.is_none(),
                    "search done"
                );
                tracker.searched(f.bootstrapped, &f.result, f.shape.is_some());
                if let Some(b) = f.shape {
                    if tracker.adopt_shape(b) {
                        publish_shape(&tracker, next_sequence)?;
                    }
                }
                match (Lost::followable(&f.result.lost), f.caught_up) {
                    (true, true) => tracker.resume(f.result.pose),
                    (true, false) => tracker.found(f.result.pose),
                    _ => {}
                }
            }
            // A calibration batch finished: its shape is fitted with from this frame on.
            if let Some(w) = &mut shaper {
                match w.poll()? {
                    Some(Ok(b)) => {
                        tracker.adopt_batch(b);
                        publish_shape(&tracker, next_sequence)?;
                    }
                    Some(Err(e)) => {
                        tracing::warn!("hand shape batch failed: {e}");
                        tracker.abandon_batch();
                    }
                    None => {}
                }
            }
            let mut step = |frame: FrameStamps,
                            handover: u64,
                            r: FitResult,
                            tracker: &Tracker<'_>,
                            start: (StartState, bool),
                            t0: u64|
             -> Result<u64> {
                let fit_done_ns = clock.now_ns();
                let mut msg = pose_message(&truth_model, &frame, &r, t0, fit_done_ns, tracker);
                set_start(&mut msg, &start.0, start.1);
                tracing::trace!(
                    sequence = frame.sequence,
                    trusted = r.lost.is_none(),
                    lost = ?r.lost,
                    stage = tracker.last_stage,
                    error_mm = msg.truth_mean_error_mm,
                    "pose"
                );
                msg.octree_handover_ns = handover;
                publisher
                    .send_copy(msg)
                    .map_err(|e| anyhow::anyhow!("send pose: {e:?}"))?;
                let _ = ready.notify_with_custom_event_id(EventId::new(EVENT_SAMPLE_SENT));
                let done = clock.now_ns();
                stats.stats.sent += 1;
                stats.stats.last_step_ns = done - t0;
                stats.stats.busy_ns += done - t0;
                Ok(done)
            };
            if let Some(sample) = newest_set {
                let (g, px) = (*sample.user_header(), sample.payload().to_vec());
                drop(sample);
                let t0 = clock.now_ns();
                let too_few = views::too_few_views(cams.len(), g.missing_views);
                match silhouettes_from_set(&cams, &g, &px) {
                    // Fewer than two cameras have an image: lost, nothing fitted or searched.
                    Some(_) if too_few.is_some() => {
                        let _ = taken.notify_with_custom_event_id(EventId::new(EVENT_OCTREE_TAKEN));
                        let handover = t0.saturating_sub(g.sent_ns.max(last_done_ns));
                        let start = tracker.start_state();
                        let r = tracker.lose(too_few.expect("checked"));
                        last_done_ns = step(
                            FrameStamps::from(&g),
                            handover,
                            r,
                            &tracker,
                            (start, false),
                            t0,
                        )?;
                    }
                    Some(sil) => {
                        // Carve may take the next frame set: it is prepared while this is fitted.
                        let _ = taken.notify_with_custom_event_id(EventId::new(EVENT_OCTREE_TAKEN));
                        let handover = t0.saturating_sub(g.sent_ns.max(last_done_ns));
                        let field = CarvedField::new(&no_voxels);
                        let obs = Observation {
                            field: &field,
                            silhouettes: Some(&sil),
                        };
                        recovery.offer(g.sequence, &sil);
                        let start = tracker.start_state();
                        let r = tracker.step_local(&obs)?;
                        // Nothing seen, too little or a view all silhouette: nothing to search.
                        if r.lost.is_some()
                            && tracker.last.is_none()
                            && !recovery.busy
                            && pending.is_none()
                            && tracker.fitter.empty(&obs).is_none()
                        {
                            pending = Some((g.sequence, sil, whole_views(&cams, &g, &px)));
                        }
                        let mut r = say_unsearchable(r, unsearchable);
                        views::lost_in_rig_order(&mut r.lost, cams.len(), g.missing_views);
                        last_done_ns = step(
                            FrameStamps::from(&g),
                            handover,
                            r,
                            &tracker,
                            (start, false),
                            t0,
                        )?;
                    }
                    None => {
                        tracing::debug!(
                            sequence = g.sequence,
                            "unusable silhouettes: fitted on the voxels"
                        );
                        on_voxels = Some(g.sequence);
                    }
                }
            }
            // The search of a loss starts once its frame's octree is here (or a newer one).
            if let (Some((seq, _, _)), Some(h)) = (&pending, &octree_hdr) {
                if h.sequence >= *seq {
                    let (seq, sil, whole) = pending.take().expect("checked");
                    voxels.update(octree.clone(), DEFAULT_MAX_GRID_CELLS)?;
                    unsearchable = voxels.is_empty();
                    if !voxels.is_empty() && !recovery.busy {
                        let mut job = search_job(seq, voxels.clone(), Some(sil), &tracker);
                        job.whole = whole;
                        recovery.submit(job);
                    }
                }
            }
            let voxel_frame = newest_octree
                && octree_hdr.is_some_and(|h| !on_silhouettes || on_voxels == Some(h.sequence));
            if voxel_frame {
                let hdr = octree_hdr.expect("checked");
                let t0 = clock.now_ns();
                let _ = taken.notify_with_custom_event_id(EventId::new(EVENT_OCTREE_TAKEN));
                let handover = t0.saturating_sub(hdr.carve_done_ns.max(last_done_ns));
                let set = sets.iter().find(|(g, _)| g.sequence == hdr.sequence);
                let sil = match set {
                    Some((g, px)) if cfg.fit.silhouettes => silhouettes_from_set(&cams, g, px),
                    _ => None,
                };
                let start = tracker.start_state();
                // The frame's missing views, from its silhouette set (the octree was carved
                // from the cameras present).
                let missing = set.map_or(0, |(g, _)| g.missing_views);
                let too_few = views::too_few_views(cams.len(), missing);
                let r = match too_few.clone() {
                    // Fewer than two cameras have an image: lost, nothing fitted or searched.
                    Some(why) => tracker.lose(why),
                    None => fit_octree(
                        &mut tracker,
                        &mut voxels,
                        octree.clone(),
                        sil.as_ref(),
                        true,
                    )?,
                };
                if too_few.is_none()
                    && r.lost.is_some()
                    && tracker.last.is_none()
                    && !recovery.busy
                    && sil.as_ref().is_none_or(|s| !s.is_empty())
                    && !voxels.is_empty()
                {
                    let mut job = search_job(hdr.sequence, voxels.clone(), sil.clone(), &tracker);
                    job.whole = set.and_then(|(g, px)| whole_views(&cams, g, px));
                    recovery.submit(job);
                }
                let mut r = say_unsearchable(r, voxels.is_empty());
                views::lost_in_rig_order(&mut r.lost, cams.len(), missing);
                last_done_ns = step(
                    FrameStamps::from(&hdr),
                    handover,
                    r,
                    &tracker,
                    (start, true),
                    t0,
                )?;
            }
            // A calibration batch due: to the worker (when it is free; else the next frame).
            if let Some(w) = shaper.as_mut().filter(|w| !w.busy) {
                if let Some(job) = tracker.take_batch_job() {
                    if !w.submit(job) {
                        tracker.abandon_batch();
                    }
                }
            }
            let now = clock.now_ns();
            if now.saturating_sub(last_stats_ns) > 200_000_000 {
                stats.publish(now);
                last_stats_ns = now;
            }
            Ok(true)
        },
    )?;
    stats.publish(clock.now_ns());
    Ok(())
}

/// A pose lost while "searching" when no search can run (`unsearchable`: its octree was
/// empty) is published as an empty model.
fn say_unsearchable(mut r: FitResult, unsearchable: bool) -> FitResult {
    if unsearchable && r.lost == Some(Lost::Searching) {
        r.lost = Some(Lost::EmptyModel);
    }
    r
}

/// Voxel model, distance field and one tracking step: the fit stage's work, shared with the
/// single-process baseline of `handclay bench rig`. `bounded`: only the local fits (the
/// caller searches elsewhere on a loss); otherwise the tracker searches within the frame.
pub fn fit_octree(
    tracker: &mut Tracker<'_>,
    voxels: &mut VoxelModel,
    octree: Octree,
    silhouettes: Option<&Silhouettes>,
    bounded: bool,
) -> Result<FitResult> {
    voxels.update(octree, DEFAULT_MAX_GRID_CELLS)?;
    // The silhouette fit reads only the voxel model's samples and moments (to place its
    // search): the distance field is for the voxel methods.
    if silhouettes.is_none() || tracker.fitter.options.method.voxels() {
        voxels.build_field(FIELD_BAND);
    }
    let field = CarvedField::new(voxels);
    let obs = Observation {
        field: &field,
        silhouettes,
    };
    Ok(if bounded {
        tracker.step_local(&obs)?
    } else {
        tracker.step(&obs)?
    })
}

/// The silhouettes of a received set, checked against the rig's cameras (None when they do
/// not match: wrong count or size, or a payload of the wrong length). Only the cameras with an
/// image are views: a missing camera (`missing_views`) is unknown, not a view of nothing. A
/// set whose forearm carve cut (`UNKNOWN_MARKED`) gives silhouettes with those pixels unknown.
pub fn silhouettes_from_set(
    cams: &[handclay_geometry::camera::Camera],
    g: &SilhouetteSetHeader,
    px: &[u8],
) -> Option<Silhouettes> {
    let (crops, present) = present_crops(cams, g, px)?;
    if g.flags & silhouette_flags::UNKNOWN_MARKED != 0 {
        let (whole, known): (Vec<Mask>, Vec<Mask>) = crops.iter().map(unmark).unzip();
        return Some(Silhouettes::with_unknown(&present, &whole, &known));
    }
    Some(Silhouettes::from_crops(&present, &crops))
}

/// A received set's crops of the cameras present (`missing_views` skipped) and those cameras,
/// checked against the rig's cameras (None: wrong count or size, a box outside the image, or
/// a payload of the wrong length).
pub(crate) fn present_crops<'a>(
    cams: &[handclay_geometry::camera::Camera],
    g: &SilhouetteSetHeader,
    px: &'a [u8],
) -> Option<(Vec<Crop<'a>>, Vec<handclay_geometry::camera::Camera>)> {
    if g.cameras as usize != cams.len()
        || cams.len() > handclay_ipc_types::MAX_CAMERAS
        || cams
            .iter()
            .any(|c| (c.width, c.height) != (g.width, g.height))
        || px.len() != g.payload_len()
    {
        return None;
    }
    let mut crops = Vec::with_capacity(cams.len());
    let mut present = Vec::with_capacity(cams.len());
    let mut at = 0;
    for (c, cam) in cams.iter().enumerate() {
        let n = g.box_len(c);
        let [x0, y0, x1, y1] = g.boxes[c];
        if n > 0 && (x1 >= g.width || y1 >= g.height) {
            return None;
        }
        let pixels = &px[at..at + n];
        at += n;
        if g.is_missing(c) {
            continue;
        }
        crops.push(Crop {
            width: g.width,
            height: g.height,
            bounds: (n > 0).then_some((x0, y0, x1, y1)),
            pixels,
        });
        present.push(cam.clone());
    }
    Some((crops, present))
}

/// A cut view's crop as whole-image masks: the silhouette, and its pixels surely hand.
pub(crate) fn unmark(c: &Crop) -> (Mask, Mask) {
    let blank = || Mask {
        width: c.width,
        height: c.height,
        data: vec![0; (c.width * c.height) as usize],
    };
    let (mut whole, mut known) = (blank(), blank());
    if let Some((x0, y0, x1, y1)) = c.bounds {
        let bw = (x1 - x0 + 1) as usize;
        for (j, row) in c.pixels.chunks_exact(bw).enumerate() {
            let at = (y0 as usize + j) * c.width as usize + x0 as usize;
            for (i, &v) in row.iter().enumerate() {
                whole.data[at + i] = if v != 0 { 255 } else { 0 };
                known.data[at + i] = if v == 255 { 255 } else { 0 };
            }
            if y0 as usize + j >= y1 as usize {
                break;
            }
        }
    }
    (whole, known)
}

/// The set carve sends for `masks` (its encoding), for tests and the single-process baseline.
pub fn silhouette_set(masks: &[Mask], sequence: u64) -> (SilhouetteSetHeader, Vec<u8>) {
    silhouette_set_cut(masks, None, sequence)
}

/// As [`silhouette_set`] for views cut at a wrist (`cut`: the plane and what it left surely
/// hand, one mask per view), marked as carve marks them.
pub fn silhouette_set_cut(
    masks: &[Mask],
    cut: Option<(&WristCut, &[Mask])>,
    sequence: u64,
) -> (SilhouetteSetHeader, Vec<u8>) {
    let mut hdr = SilhouetteSetHeader {
        sequence,
        cameras: masks.len() as u32,
        width: masks[0].width,
        height: masks[0].height,
        ..SilhouetteSetHeader::default()
    };
    if let Some((plane, _)) = cut {
        hdr.flags |= silhouette_flags::UNKNOWN_MARKED;
        hdr.wrist_cut = *plane;
    }
    let mut px = Vec::new();
    for (c, m) in masks.iter().enumerate() {
        match m.bounds() {
            Some((x0, y0, x1, y1)) => {
                hdr.boxes[c] = [x0, y0, x1, y1];
                for y in y0..=y1 {
                    let r = (y * m.width) as usize;
                    let row = r + x0 as usize..=r + x1 as usize;
                    match cut {
                        None => px.extend_from_slice(&m.data[row]),
                        Some((_, known)) => px.extend(
                            m.data[row.clone()]
                                .iter()
                                .zip(&known[c].data[row])
                                .map(|(&s, &k)| crate::forearm::marked(s, k)),
                        ),
                    }
                }
            }
            None => hdr.boxes[c] = [1, 1, 0, 0],
        }
    }
    (hdr, px)
}

/// Records the tracker's state before a fit in its pose (`on_voxels`: fitted on the octree).
pub fn set_start(m: &mut HandPoseMsg, s: &StartState, on_voxels: bool) {
    m.start_flags = 0;
    if let Some(p) = s.last {
        m.start_flags |= start_flags::LAST;
        m.start_last = p.dof;
    }
    if let Some(p) = s.previous {
        m.start_flags |= start_flags::PREVIOUS;
        m.start_previous = p.dof;
    }
    if s.catch_up {
        m.start_flags |= start_flags::CATCH_UP;
    }
    if s.found {
        m.start_flags |= start_flags::FOUND;
    }
    if on_voxels {
        m.start_flags |= start_flags::ON_VOXELS;
    }
    if s.unconfirmed {
        m.start_flags |= start_flags::SHAPE_UNCONFIRMED;
    }
    m.start_frames = s.frames;
    m.start_shift_mm = s.last_shift.unwrap_or(f64::NAN);
}

/// The tracker's state a pose was fitted from (the inverse of [`set_start`]).
pub fn start_of(m: &HandPoseMsg) -> StartState {
    StartState {
        last: (m.start_flags & start_flags::LAST != 0).then_some(HandPose { dof: m.start_last }),
        previous: (m.start_flags & start_flags::PREVIOUS != 0).then_some(HandPose {
            dof: m.start_previous,
        }),
        catch_up: m.start_flags & start_flags::CATCH_UP != 0,
        found: m.start_flags & start_flags::FOUND != 0,
        frames: m.start_frames,
        last_shift: m.start_shift_mm.is_finite().then_some(m.start_shift_mm),
        unconfirmed: m.start_flags & start_flags::SHAPE_UNCONFIRMED != 0,
    }
}

/// A search for the worker, with the tracker's hand and shape belief.
fn search_job(
    sequence: u64,
    voxels: VoxelModel,
    silhouettes: Option<Silhouettes>,
    tracker: &Tracker<'_>,
) -> Job {
    Job {
        sequence,
        voxels,
        silhouettes,
        shape: tracker
            .calibration
            .as_ref()
            .map(|c| c.model)
            .unwrap_or_default(),
        belief: tracker.fitter.belief.clone(),
        bootstrap: tracker.bootstrap_belief().is_some(),
        whole: None,
    }
}

/// Mean and max keypoint distance (mm) between a pose of hand `model_a` and one of `model_b`.
pub fn keypoint_errors(
    model_a: &HandModel,
    a: &HandPose,
    model_b: &HandModel,
    b: &HandPose,
) -> (f64, f64) {
    let ka = model_a.skeleton.pose(&a.dof).keypoints;
    let kb = model_b.skeleton.pose(&b.dof).keypoints;
    let d: Vec<f64> = ka
        .iter()
        .zip(kb.iter())
        .map(|(p, q)| (p - q).norm())
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (mean, d.iter().cloned().fold(0.0, f64::max))
}

/// The pose message of a fit: keypoints on the tracker's hand (the calibration's current
/// shape), the truth's on `truth_model` (the simulator's hand).
pub fn pose_message(
    truth_model: &HandModel,
    hdr: &FrameStamps,
    r: &FitResult,
    fit_start_ns: u64,
    fit_done_ns: u64,
    tracker: &Tracker<'_>,
) -> HandPoseMsg {
    let model = &*tracker.fitter.ctx.model;
    let mut m = HandPoseMsg::zeroed();
    m.sequence = hdr.sequence;
    m.capture_ns = hdr.capture_ns;
    m.frame_published_ns = hdr.frame_published_ns;
    m.carve_start_ns = hdr.carve_start_ns;
    m.carve_done_ns = hdr.carve_done_ns;
    m.fit_start_ns = fit_start_ns;
    m.fit_done_ns = fit_done_ns;
    m.frames_handover_ns = hdr.frames_handover_ns;
    m.wrist_cut = hdr.wrist_cut;
    m.dof = r.pose.dof;
    let sk = model.skeleton.pose(&r.pose.dof);
    for (dst, k) in m.keypoints.iter_mut().zip(sk.keypoints.iter()) {
        *dst = [k.x, k.y, k.z];
    }
    for i in 0..3 {
        for j in 0..3 {
            m.wrist_rotation[3 * i + j] = sk.wrist.r[(i, j)];
        }
        m.wrist_translation[i] = sk.wrist.t[i];
    }
    m.convergence = r.convergence;
    m.observed = (0..5).filter(|&c| r.observed[c]).fold(0, |b, c| b | 1 << c);
    if let Some(a) = &r.agreement {
        m.unexplained = a.worst_unexplained();
        m.spurious = a.worst_spurious();
    }
    m.outside_fraction = r.outside_fraction;
    m.iterations = r.iterations as u32;
    m.lost_reason = match r.lost {
        None => lost_reason::NONE,
        Some(Lost::EmptyModel) => lost_reason::EMPTY_MODEL,
        Some(Lost::PoorFit { .. }) | Some(Lost::Unexplained { .. }) => lost_reason::POOR_FIT,
        Some(Lost::Mismatch { .. }) => lost_reason::MISMATCH,
        Some(Lost::Searching) => lost_reason::SEARCHING,
        Some(Lost::NotFinite) => lost_reason::NOT_FINITE,
        Some(Lost::OutOfView { .. }) => lost_reason::OUT_OF_VIEW,
        Some(Lost::OutsideWorkspace { .. }) => lost_reason::OUTSIDE_WORKSPACE,
        Some(Lost::WholeView { .. }) => lost_reason::WHOLE_VIEW,
        Some(Lost::TooFewViews { .. }) => lost_reason::TOO_FEW_VIEWS,
        Some(Lost::ModelMismatch { .. }) => lost_reason::MODEL_MISMATCH,
    };
    m.tracking_state = match (&r.lost, tracker.last.is_some()) {
        (None, true) => TrackingState::Tracking as u32,
        (Some(Lost::ModelMismatch { .. }), true) => TrackingState::Following as u32,
        _ => TrackingState::Searching as u32,
    };
    m.shape_version = tracker.calibration.as_ref().map_or(0, |c| c.version);
    if let Some(dof) = hdr.truth {
        let (mean, max) = keypoint_errors(model, &r.pose, truth_model, &HandPose { dof });
        m.truth_valid = 1;
        m.truth_mean_error_mm = mean;
        m.truth_max_error_mm = max;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silhouette_sets_round_trip_to_the_same_silhouettes() {
        let cams = handclay_geometry::camera::rig_cameras(
            &handclay_config::rig::RigFile::load_or_named("thesis4").unwrap(),
        )
        .unwrap();
        let model = HandModel::default_adult();
        let mut sim = handclay_geometry::sim::SimRig::new(&model, cams.clone(), 2);
        let mut masks = Vec::new();
        sim.render(&model, &model.flat_pose(), &mut masks);
        // One camera sees nothing.
        masks[2].data.fill(0);
        let (g, px) = silhouette_set(&masks, 7);
        assert!(
            px.len() < masks.len() * masks[0].data.len() / 4,
            "boxes, not images"
        );
        let a = Silhouettes::new(&cams, &masks);
        let b = silhouettes_from_set(&cams, &g, &px).expect("a matching set");
        for (va, vb) in a.views.iter().zip(&b.views) {
            assert_eq!(va.roi, vb.roi);
            assert_eq!(va.inside, vb.inside);
            assert_eq!(va.outline, vb.outline);
            assert_eq!(va.area, vb.area);
        }
        assert_eq!(b.views[2].area, 0);
        // A payload of the wrong length, or another camera count, is refused.
        assert!(silhouettes_from_set(&cams, &g, &px[1..]).is_none());
        assert!(silhouettes_from_set(&cams[..3], &g, &px).is_none());
    }
}
