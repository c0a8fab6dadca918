//! The capture process: renders (or reads) a frame set, stamps it, writes the images straight
//! into a loaned shared-memory sample (bulk copies, no `write_from_fn`) and notifies carve.
//!
//! Pacing: `rate_hz > 0` ticks the WaitSet at that rate, like a camera; `rate_hz = 0`
//! (unthrottled) renders the next frame set as soon as carve asks for one (its "wanted" event,
//! sent when fit has taken carve's last octree), so capture never renders frames only to drop
//! them — on 2 cores that CPU belongs to carve and fit — and the frame carve gets is fresh.
//!
//! Colour sources (`v4l` cameras, `images` folders) are segmented into silhouettes here. Live
//! cameras are read when a frame set is due (each read bounded by `capture.v4l.timeout_ms`): a
//! stalled camera or an incomplete set skips that tick, counted; an unplugged camera stops the
//! stage or is left out (`on_unplug`), as the source reports. Their counters (sets dropped,
//! frames missing, duplicates, …) are logged every few seconds and the dropped sets published
//! as the stage's `dropped`. A camera left out is marked in the frame set's `missing_views`
//! (its image zero): carve and fit then use the other views.

use crate::config::{RigConfig, SourceKind};
use crate::ports;
use crate::runtime::{event_loop, DroppedCamera, NodeContext, StatsPublisher};
use anyhow::{Context, Result};
use handclay_capture::camera::settings::{images_source, v4l_source};
use handclay_capture::{FrameSource, PngFolderSource, SimSource};
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_ipc_types::{
    control, service, FrameSetHeader, PixelFormat, Stage, EVENT_FRAME_WANTED, EVENT_SAMPLE_SENT,
    N_DOF,
};
use iceoryx2::prelude::*;
use std::time::Duration;

/// Unthrottled capture sends anyway after this long without a request (carve restarting).
const CREDIT_TIMEOUT_NS: u64 = 200_000_000;

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    let cams = cfg.cameras()?;
    let mut source: Box<dyn FrameSource> = match cfg.capture.source {
        SourceKind::Sim => Box::new(
            SimSource::new(
                HandModel::new(cfg.sim_hand_spec()?),
                cams.clone(),
                cfg.capture.motion_step_deg,
                cfg.capture.motion_step_mm,
            )?
            .with_dropouts(cfg.capture.dropout_period, cfg.capture.dropout_frames)
            .with_forearm(cfg.capture.forearm_bend_deg),
        ),
        SourceKind::Png => Box::new(PngFolderSource::open(
            cfg.capture.folder.as_deref().context("capture.folder")?,
            &cams,
        )?),
        SourceKind::Images => images_source(
            cfg.capture.folder.as_deref().context("capture.folder")?,
            &cfg.capture.segment,
            &cams,
        )?,
        SourceKind::V4l => {
            let (source, notes) = v4l_source(&cfg.capture.v4l, &cfg.capture.segment, &cams)?;
            for n in notes {
                tracing::info!("capture: {n}");
            }
            source
        }
    };
    if matches!(cfg.capture.source, SourceKind::Images | SourceKind::V4l) {
        // Decoding and segmenting colour images is the rig's heaviest per-frame work, split
        // over two threads: they run on every core, whatever `[capture] cpu` pinned.
        crate::recovery::any_core_thread();
    }
    let (w, h) = (cams[0].width as usize, cams[0].height as usize);
    let bytes = cams.len() * w * h;
    let dropped_cameras = DroppedCamera::from_env(cams.len())?;
    for d in &dropped_cameras {
        tracing::warn!(
            "fault injection: camera {} is marked missing after {} frame sets",
            d.camera,
            d.after_frames
        );
    }

    let node = ctx.node(Stage::Capture)?;
    let publisher = ports::frames(&node, &ctx.run_id)?
        .publisher_builder()
        .initial_max_slice_len(bytes)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| anyhow::anyhow!("frames publisher: {e:?}"))?;
    let ready = ports::event(&node, &service::frames_ready(&ctx.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames notifier: {e:?}"))?;
    let wanted = ports::event(&node, &service::frames_wanted(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames-wanted listener: {e:?}"))?;
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Capture)?;

    let unthrottled = cfg.capture.rate_hz == 0.0;
    let tick = if unthrottled {
        Duration::from_millis(50)
    } else {
        Duration::from_secs_f64(1.0 / cfg.capture.rate_hz)
    };
    let clock = ctx.clock.clone();
    let mut masks: Vec<Mask> = Vec::new();
    let mut sequence = 0u64;
    let mut credit = true;
    let mut last_sent_ns = 0u64;
    let mut last_stats_ns = 0u64;
    let start_ns = clock.now_ns();
    let names: Vec<String> = cams.iter().map(|c| c.name.clone()).collect();
    let mut skipped = 0u64;
    let mut last_counts_ns = start_ns;
    let mut last_counts = None;
    tracing::info!(
        "capture: {} of {} cameras {w}x{h}, {}",
        if source.is_live() {
            "live frames".to_string()
        } else {
            format!("{} frames", source.len())
        },
        cams.len(),
        if unthrottled {
            "unthrottled".to_string()
        } else {
            format!("{} Hz", cfg.capture.rate_hz)
        }
    );
    if cfg.capture.segment.relearn_at_start {
        tracing::info!(
            "capture: learning the background from the first {} frame sets (keep the hand out of view)",
            cfg.capture.segment.relearn_frames
        );
        source.relearn_background(cfg.capture.segment.relearn_frames);
    }
    event_loop(ctx, &node, &[&wanted], tick, |wake| {
        let now = clock.now_ns();
        if wake.control.contains(&control::RELEARN_BACKGROUND) {
            tracing::info!(
                "capture: learning the background again from the next {} frame sets",
                cfg.capture.segment.relearn_frames
            );
            source.relearn_background(cfg.capture.segment.relearn_frames);
        }
        if wake.input(0, EVENT_FRAME_WANTED) {
            credit = true;
        }
        let due = if unthrottled {
            credit || now.saturating_sub(last_sent_ns) > CREDIT_TIMEOUT_NS
        } else {
            wake.tick
        };
        if due {
            let t0 = clock.now_ns();
            // Played in time: the hand moves at playback_fps whatever the capture rate.
            if !source.is_live() {
                let played = (t0 - start_ns) as f64 * 1e-9 * cfg.capture.playback_fps;
                source.seek(played as usize);
            }
            let next = source.next_frame(&mut masks);
            for e in source.take_events() {
                tracing::warn!("capture: {e}");
            }
            if let Some((_, counts)) = source.camera_counts() {
                stats.stats.dropped = counts.dropped;
            }
            let info = match next {
                Ok(info) => info,
                Err(e) if e.is_transient() => {
                    // A stalled camera or a set with a frame missing: skip the tick, counted;
                    // logged at 1, 2, 4, 8, … so a dead camera does not flood the log.
                    skipped += 1;
                    if skipped.is_power_of_two() {
                        tracing::warn!("capture: frame set skipped ({skipped} so far): {e}");
                    }
                    return Ok(true);
                }
                Err(e) => return Err(e.into()),
            };
            let mut missing_views = info.missing;
            for d in dropped_cameras
                .iter()
                .filter(|d| sequence >= d.after_frames)
            {
                if sequence == d.after_frames {
                    tracing::warn!(
                        "fault injection: camera {} '{}' gone from frame set {sequence} on",
                        d.camera,
                        names[d.camera]
                    );
                }
                missing_views = handclay_capture::mark_missing(missing_views, d.camera);
                if let Some(m) = masks.get_mut(d.camera) {
                    m.data.fill(0);
                }
            }
            // The images "exist" now: a camera would stamp its exposure here.
            let capture_ns = clock.now_ns();
            if masks.len() != cams.len()
                || masks
                    .iter()
                    .any(|m| m.width as usize != w || m.height as usize != h)
            {
                anyhow::bail!(
                    "frame {}: the source gave images that do not match the rig's {} × {w}x{h}",
                    info.index,
                    cams.len()
                );
            }
            let mut sample = publisher
                .loan_slice_uninit(bytes)
                .map_err(|e| anyhow::anyhow!("loan frame set: {e:?}"))?;
            {
                let payload = sample.payload_mut();
                for (i, m) in masks.iter().enumerate() {
                    let dst = &mut payload[i * w * h..(i + 1) * w * h];
                    // SAFETY: MaybeUninit<u8> and u8 have one layout; lengths match (w·h).
                    unsafe {
                        std::ptr::copy_nonoverlapping(
                            m.data.as_ptr(),
                            dst.as_mut_ptr() as *mut u8,
                            w * h,
                        )
                    };
                }
            }
            // SAFETY: every byte of the payload was written above.
            let mut sample = unsafe { sample.assume_init() };
            let header = sample.user_header_mut();
            *header = FrameSetHeader {
                sequence,
                capture_ns,
                published_ns: 0,
                cameras: cams.len() as u32,
                width: w as u32,
                height: h as u32,
                pixel_format: PixelFormat::Mask8 as u32,
                truth_valid: info.truth.is_some() as u32,
                missing_views,
                truth_dof: info.truth.map(|p| p.dof).unwrap_or([0.0; N_DOF]),
            };
            header.published_ns = clock.now_ns();
            sample
                .send()
                .map_err(|e| anyhow::anyhow!("send frame set: {e:?}"))?;
            let _ = ready.notify_with_custom_event_id(EventId::new(EVENT_SAMPLE_SENT));
            sequence += 1;
            credit = false;
            last_sent_ns = clock.now_ns();
            stats.stats.sent += 1;
            stats.stats.last_step_ns = last_sent_ns - t0;
            stats.stats.busy_ns += last_sent_ns - t0;
            if let Some(seg) = source.segmentation() {
                stats.stats.segment_ns = seg.ns;
                stats.stats.segment_views = seg.views;
                stats.stats.segment_min_confidence_permille =
                    (seg.min_confidence * 1000.0).round() as u32;
            }
        }
        if now.saturating_sub(last_counts_ns) > 5_000_000_000 {
            if let Some(seg) = source.segmentation().filter(|s| s.views > 0) {
                tracing::info!(
                    "capture: segmentation {:.2} ms per view ({} views), lowest view confidence {:.3}",
                    seg.ns as f64 / seg.views as f64 / 1e6,
                    seg.views,
                    seg.min_confidence
                );
            }
            if let Some((_, counts)) = source.camera_counts() {
                if last_counts.as_ref() != Some(&counts) {
                    tracing::info!("capture: cameras: {}", counts.summary(&names));
                    last_counts = Some(counts);
                }
            }
            last_counts_ns = now;
        }
        if now.saturating_sub(last_stats_ns) > 200_000_000 {
            stats.publish(now);
            last_stats_ns = now;
        }
        Ok(true)
    })?;
    if let Some((_, counts)) = source.camera_counts() {
        tracing::info!("capture: cameras at the stop: {}", counts.summary(&names));
    }
    stats.publish(clock.now_ns());
    Ok(())
}
