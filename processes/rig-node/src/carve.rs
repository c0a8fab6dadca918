//! The carve process: takes the newest frame set, carves it (handclay-carve) and publishes the
//! octree's leaf records. Older frame sets still in the buffer are skipped and counted.
//!
//! One octree in flight: after sending one, carve waits until fit has taken it (fit's "taken"
//! event) before it takes the next frame set, so frame k+1 is carved while frame k is fitted,
//! but no frame is carved only to be dropped behind a slower fit (on 2 cores that CPU is the
//! fit's), and the frame set carve takes is the newest when fit can use it.

use crate::config::RigConfig;
use crate::forearm::{self, ArmCut};
use crate::pacing::Pacing;
use crate::ports;
use crate::runtime::{event_loop, NodeContext, StatsPublisher};
use crate::views::{self, Carvers};
use anyhow::Result;
use handclay_carve::{Leaf, Octree};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_ipc_types::{
    lost_reason, service, silhouette_flags, start_flags, LeafRecord, OctreeHeader, PixelFormat,
    SilhouetteSetHeader, Stage, TrackingState, EVENT_FRAME_WANTED, EVENT_OCTREE_TAKEN,
    EVENT_SAMPLE_SENT, EVENT_SILHOUETTES_SENT, MAX_CAMERAS,
};
use iceoryx2::prelude::*;
use std::time::Duration;

// The leaf list goes to shared memory by one bulk copy: the two layouts must be one.
const _: () = assert!(std::mem::size_of::<Leaf>() == std::mem::size_of::<LeafRecord>());
const _: () = assert!(std::mem::align_of::<Leaf>() == std::mem::align_of::<LeafRecord>());

/// Carve takes a frame set anyway after this long without fit's "taken" (fit restarting).
const CREDIT_TIMEOUT_NS: u64 = 200_000_000;

/// Leaves a first octree sample holds; the publisher grows (power of two) when one has more.
/// Generous (1 MB): growing maps a new shared-memory segment in carve and in every subscriber,
/// which made single frames 30–70 ms late in a soak.
const INITIAL_LEAVES: usize = 1 << 17;

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    let cams = cfg.cameras()?;
    // Missing views (an unplugged camera) are left out: carved from the cameras present.
    let mut carvers = Carvers::new(&cams, cfg.carve_config())?;
    let node = ctx.node(Stage::Carve)?;
    let subscriber = ports::frames(&node, &ctx.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames subscriber: {e:?}"))?;
    let frames_ready = ports::event(&node, &service::frames_ready(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames listener: {e:?}"))?;
    let wanted = ports::event(&node, &service::frames_wanted(&ctx.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames-wanted notifier: {e:?}"))?;
    let publisher = ports::octree(&node, &ctx.run_id)?
        .publisher_builder()
        .initial_max_slice_len(INITIAL_LEAVES)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| anyhow::anyhow!("octree publisher: {e:?}"))?;
    if cams.len() > MAX_CAMERAS {
        anyhow::bail!(
            "{} cameras: a frame set holds at most {MAX_CAMERAS}",
            cams.len()
        );
    }
    // Sized for the worst case, the whole images (boxes are a fraction of them): the sample
    // never grows, so no frame pays for mapping a new segment.
    let silhouettes = ports::silhouettes(&node, &ctx.run_id)?
        .publisher_builder()
        .initial_max_slice_len(
            cams.iter()
                .map(|c| (c.width * c.height) as usize)
                .sum::<usize>(),
        )
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| anyhow::anyhow!("silhouettes publisher: {e:?}"))?;
    let ready = ports::event(&node, &service::octree_ready(&ctx.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("octree notifier: {e:?}"))?;
    let octree_taken = ports::event(&node, &service::octree_taken(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("octree-taken listener: {e:?}"))?;
    let send_silhouettes = cfg.fit.silhouettes;
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Carve)?;
    let mut credit = true;
    // When carve last became ready (fit took its octree): hand-over times start there.
    let mut ready_ns = 0u64;
    // Unthrottled, capture renders when carve asks: ask just in time for fit (pacing.rs),
    // learning the delay from the queue the poses report.
    let unthrottled = cfg.capture.rate_hz == 0.0;
    let mut pacing = Pacing::default();
    let paced = unthrottled && cfg.carve.just_in_time;
    // The forearm cut's plane comes from the newest trusted pose (forearm.rs).
    let forearm_cut = cfg.carve.forearm_cut;
    let model = HandModel::new(cfg.hand_spec()?);
    let mut cutter = forearm::Cutter::new(model.clone());
    let mut trusted = forearm::TrustedPoses::default();
    let poses = if paced || forearm_cut {
        Some(
            ports::pose(&node, &ctx.run_id)?
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?,
        )
    } else {
        None
    };
    let _ = wanted.notify_with_custom_event_id(EventId::new(EVENT_FRAME_WANTED));
    let clock = ctx.clock.clone();
    let mut octree = Octree::default();
    let mut last_stats_ns = 0u64;
    let mut last_done_ns = 0u64;

    event_loop(
        ctx,
        &node,
        &[&frames_ready, &octree_taken],
        Duration::from_millis(50),
        |wake| {
            if let Some(sub) = &poses {
                while let Some(p) = sub
                    .receive()
                    .map_err(|e| anyhow::anyhow!("receive pose: {e:?}"))?
                {
                    if paced && p.fit_start_ns != 0 && p.carve_done_ns != 0 {
                        pacing.observe(p.fit_start_ns as i64 - p.carve_done_ns as i64);
                    }
                    // Kept through a loss while it is recent: the hand has moved little, and
                    // a plane from the hull alone is worse (a curled hand keeps some arm).
                    // A pose followed while the hand's shape is being learnt places the wrist
                    // as well as a trusted one.
                    let followed = p.tracking_state == TrackingState::Following as u32;
                    if (p.is_tracking() && p.lost_reason == lost_reason::NONE) || followed {
                        trusted.push(p.capture_ns, HandPose { dof: p.dof });
                    } else if p.start_flags & (start_flags::CATCH_UP | start_flags::FOUND) != 0
                        && p.start_flags & start_flags::LAST != 0
                    {
                        // A search found the hand (its pose is the tracker's start) but the
                        // frame, cut at the hull's guess, still disagreed: cut the next ones
                        // at the found wrist (a static hand would otherwise never be tracked;
                        // the tracker keeps the found pose meanwhile, FOUND_HOLD_FRAMES).
                        trusted.push(p.capture_ns, HandPose { dof: p.start_last });
                    }
                }
            }
            if wake.input(1, EVENT_OCTREE_TAKEN) && !credit {
                credit = true;
                let delay = pacing.delay_ns();
                if delay > 0 {
                    std::thread::sleep(Duration::from_nanos(delay));
                }
                ready_ns = clock.now_ns();
                let _ = wanted.notify_with_custom_event_id(EventId::new(EVENT_FRAME_WANTED));
            }
            if !credit && clock.now_ns().saturating_sub(last_done_ns) < CREDIT_TIMEOUT_NS {
                // The last octree is still waiting for fit: leave the frames in the buffer
                // (overflow drops the oldest) and take the newest when fit is ready.
                return Ok(true);
            }
            // Take the newest frame set; anything older in the buffer is skipped.
            let mut newest = None;
            while let Some(s) = subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("receive frame set: {e:?}"))?
            {
                stats.stats.received += 1;
                // Skipped for a newer one: dropped here.
                if newest.replace(s).is_some() {
                    stats.stats.dropped += 1;
                }
            }
            let now = clock.now_ns();
            if let Some(frame) = newest {
                let t0 = now;
                let hdr = *frame.user_header();
                let handover = t0.saturating_sub(hdr.published_ns.max(last_done_ns).max(ready_ns));
                let (w, h) = (hdr.width as usize, hdr.height as usize);
                if hdr.cameras as usize != cams.len()
                    || PixelFormat::from_u32(hdr.pixel_format) != Some(PixelFormat::Mask8)
                    || cams
                        .iter()
                        .any(|c| (c.width as usize, c.height as usize) != (w, h))
                    || frame.payload().len() != cams.len() * w * h
                {
                    tracing::warn!(
                        "frame {}: {} cameras {w}x{h} format {} does not match the rig; skipped",
                        hdr.sequence,
                        hdr.cameras,
                        hdr.pixel_format
                    );
                    stats.stats.dropped += 1;
                    return Ok(true);
                }
                // The maps are built from the images where they lie in shared memory (no
                // copy); only the boxes fit reads are copied out. A missing view is unknown:
                // left out, not carved as empty.
                let missing = hdr.missing_views;
                let present = views::present(cams.len(), missing);
                let images: Vec<&[u8]> = frame.payload().chunks_exact(w * h).collect();
                let present_images: Vec<&[u8]> = present.iter().map(|&c| images[c]).collect();
                let mut carver = carvers.carver(missing)?;
                let mut boxes = Vec::new();
                let mut arm: Option<ArmCut> = None;
                if let Some(c) = carver.as_deref_mut() {
                    c.set_silhouette_views(&present_images)?;
                    boxes = c
                        .half_maps()
                        .iter()
                        .map(|m| {
                            (!m.is_empty()).then_some([
                                m.x0 as u32,
                                m.y0 as u32,
                                m.x1 as u32,
                                m.y1 as u32,
                            ])
                        })
                        .collect();
                    if forearm_cut {
                        let plane = trusted
                            .predict(hdr.capture_ns)
                            .and_then(|p| forearm::plane_of_pose(&model, &p));
                        arm = cutter.cut(c, &present_images, plane)?;
                    }
                }
                let wrist_cut = arm.as_ref().map(ArmCut::wrist_cut).unwrap_or_default();
                if send_silhouettes {
                    // The silhouettes' boxes (the maps just found them), sent before the
                    // octree: fit tracks from them while the octree is carved.
                    let set = SilhouetteSetHeader {
                        sequence: hdr.sequence,
                        capture_ns: hdr.capture_ns,
                        frame_published_ns: hdr.published_ns,
                        carve_start_ns: t0,
                        frames_handover_ns: handover,
                        truth_valid: hdr.truth_valid,
                        missing_views: missing,
                        truth_dof: hdr.truth_dof,
                        wrist_cut,
                        ..SilhouetteSetHeader::default()
                    };
                    let views = PresentViews {
                        cams: &cams,
                        present: &present,
                        images: &present_images,
                        boxes: &boxes,
                        known: arm.as_ref().map(|a| a.known.as_slice()),
                    };
                    send_boxes(&silhouettes, &views, set, clock.as_ref())?;
                    let _ = ready.notify_with_custom_event_id(EventId::new(EVENT_SILHOUETTES_SENT));
                }
                drop((images, present_images));
                // Release the shared-memory sample before the long part.
                drop(frame);
                match carver {
                    // Carved already while looking for an arm (and clipped where one was cut).
                    Some(_) if cutter.take_octree(&mut octree) => {}
                    Some(c) => {
                        c.carve_into(&mut octree)?;
                    }
                    // Fewer than two cameras have an image: nothing can be placed, nothing
                    // is carved.
                    None => carvers.empty_octree(&mut octree),
                }
                let carve_done_ns = clock.now_ns();
                let n = octree.leaves.len();
                let mut sample = publisher
                    .loan_slice_uninit(n)
                    .map_err(|e| anyhow::anyhow!("loan octree ({n} leaves): {e:?}"))?;
                // SAFETY: Leaf and LeafRecord have one layout (asserted above); n records.
                unsafe {
                    std::ptr::copy_nonoverlapping(
                        octree.leaves.as_ptr() as *const LeafRecord,
                        sample.payload_mut().as_mut_ptr() as *mut LeafRecord,
                        n,
                    )
                };
                // SAFETY: all n records were written above.
                let mut sample = unsafe { sample.assume_init() };
                *sample.user_header_mut() = OctreeHeader {
                    sequence: hdr.sequence,
                    capture_ns: hdr.capture_ns,
                    frame_published_ns: hdr.published_ns,
                    carve_start_ns: t0,
                    carve_done_ns,
                    origin: octree.origin,
                    side: octree.side,
                    level: octree.level as u32,
                    flags: octree.unknown_outside as u32,
                    leaves: n as u64,
                    black_leaves: octree.black_leaves() as u64,
                    frames_handover_ns: handover,
                    truth_valid: hdr.truth_valid,
                    _reserved: 0,
                    truth_dof: hdr.truth_dof,
                    wrist_cut,
                };
                sample
                    .send()
                    .map_err(|e| anyhow::anyhow!("send octree: {e:?}"))?;
                let _ = ready.notify_with_custom_event_id(EventId::new(EVENT_SAMPLE_SENT));
                let done = clock.now_ns();
                last_done_ns = done;
                credit = false;
                stats.stats.sent += 1;
                stats.stats.last_step_ns = done - t0;
                stats.stats.busy_ns += done - t0;
            }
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

/// A frame set's views as carve prepared them: the cameras present (rig indices), their
/// images, their silhouettes' boxes (from the carver's maps) and, when a seen forearm was cut,
/// what the cut left surely hand (`known`, one mask per camera present).
struct PresentViews<'a> {
    cams: &'a [handclay_geometry::camera::Camera],
    present: &'a [usize],
    images: &'a [&'a [u8]],
    boxes: &'a [Option<[u32; 4]>],
    known: Option<&'a [handclay_geometry::image::Mask]>,
}

/// Publishes each silhouette's bounding box and its pixels (bulk row copies); a missing
/// camera's box is empty (and marked in the header's `missing_views`).
fn send_boxes(
    publisher: &iceoryx2::port::publisher::Publisher<ports::Srv, [u8], SilhouetteSetHeader>,
    views: &PresentViews,
    mut hdr: SilhouetteSetHeader,
    clock: &dyn crate::runtime::Clock,
) -> Result<()> {
    let cams = views.cams;
    hdr.cameras = cams.len() as u32;
    hdr.width = cams[0].width;
    hdr.height = cams[0].height;
    hdr.boxes = [[1, 1, 0, 0]; MAX_CAMERAS];
    for (&c, b) in views.present.iter().zip(views.boxes) {
        if let Some(b) = b {
            hdr.boxes[c] = *b;
        }
    }
    if views.known.is_some() {
        hdr.flags |= silhouette_flags::UNKNOWN_MARKED;
    }
    let len = hdr.payload_len();
    let mut sample = publisher
        .loan_slice_uninit(len)
        .map_err(|e| anyhow::anyhow!("loan silhouettes ({len} bytes): {e:?}"))?;
    let out = sample.payload_mut();
    let mut at = 0;
    for (i, (&c, data)) in views.present.iter().zip(views.images).enumerate() {
        let [x0, y0, x1, y1] = hdr.boxes[c];
        if hdr.box_len(c) == 0 {
            continue;
        }
        let (bw, w) = ((x1 - x0 + 1) as usize, cams[c].width as usize);
        let known = views.known.map(|k| &k[i].data);
        for y in y0 as usize..=y1 as usize {
            let row = y * w + x0 as usize..y * w + x0 as usize + bw;
            let src = &data[row.clone()];
            match known {
                None => {
                    for (d, s) in out[at..at + bw].iter_mut().zip(src) {
                        d.write(*s);
                    }
                }
                Some(k) => {
                    for ((d, &s), &k) in out[at..at + bw].iter_mut().zip(src).zip(&k[row]) {
                        d.write(forearm::marked(s, k));
                    }
                }
            }
            at += bw;
        }
    }
    debug_assert_eq!(at, len);
    // SAFETY: the boxes' rows fill the payload exactly (its length is their sum).
    let mut sample = unsafe { sample.assume_init() };
    hdr.sent_ns = clock.now_ns();
    *sample.user_header_mut() = hdr;
    sample
        .send()
        .map_err(|e| anyhow::anyhow!("send silhouettes: {e:?}"))?;
    Ok(())
}
