//! The fit process: takes the newest octree, builds the voxel model and its distance field,
//! tracks the hand (handclay-fit's Tracker) and publishes the pose with every stage's stamps.
//! When the frame carried the simulator's true pose it also measures the keypoint error.

use crate::config::RigConfig;
use crate::ports;
use crate::runtime::{event_loop, NodeContext, StatsPublisher};
use anyhow::Result;
use handclay_carve::{Leaf, Octree, VoxelModel, DEFAULT_MAX_GRID_CELLS};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::{Fitter, Tracker};
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Lost, Method, Observation};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_ipc_types::{
    lost_reason, service, HandPoseMsg, OctreeHeader, SilhouetteGridHeader, Stage, TrackingState,
    EVENT_OCTREE_TAKEN, EVENT_SAMPLE_SENT,
};
use iceoryx2::prelude::*;
use std::time::Duration;

/// Cells of band around the outer model in which distances are exact (as `handclay eval`).
pub const FIELD_BAND: u32 = 16;

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    let model = HandModel::default_adult();
    let method = Method::parse(&cfg.fit.method)
        .ok_or_else(|| anyhow::anyhow!("fit.method '{}'", cfg.fit.method))?;
    let fitter = Fitter::new(
        &model,
        FitOptions {
            method,
            // Tracking: each frame starts from the last; multistart is for cold starts.
            multistart: false,
            ..FitOptions::default()
        },
    )?;
    let mut tracker = Tracker::new(fitter);
    let cams = cfg.cameras()?;
    let node = ctx.node(Stage::Fit)?;
    let silhouettes_sub = ports::silhouettes(&node, &ctx.run_id)?
        .subscriber_builder()
        .buffer_size(4)
        .create()
        .map_err(|e| anyhow::anyhow!("silhouettes subscriber: {e:?}"))?;
    // Recent silhouette grids by sequence (a few: carve runs at most one frame ahead).
    let mut grids: Vec<(SilhouetteGridHeader, Vec<u8>)> = Vec::new();
    let mut sil_masks: Vec<Mask> = cams.iter().map(|c| Mask::new(c.width, c.height)).collect();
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
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Fit)?;
    let clock = ctx.clock.clone();
    let mut voxels = VoxelModel::default();
    let mut last_stats_ns = 0u64;
    let mut last_done_ns = 0u64;

    event_loop(
        ctx,
        &node,
        &[&octree_ready],
        Duration::from_millis(100),
        |_wake| {
            let mut newest = None;
            while let Some(s) = subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("receive octree: {e:?}"))?
            {
                stats.stats.received += 1;
                if newest.replace(s).is_some() {
                    stats.stats.dropped += 1;
                }
            }
            while let Some(g) = silhouettes_sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive silhouettes: {e:?}"))?
            {
                if grids.len() >= 4 {
                    grids.remove(0);
                }
                grids.push((*g.user_header(), g.payload().to_vec()));
            }
            let now = clock.now_ns();
            if let Some(sample) = newest {
                let t0 = now;
                // Carve may start the next frame set now: it is carved while this one is fitted.
                let _ = taken.notify_with_custom_event_id(EventId::new(EVENT_OCTREE_TAKEN));
                let hdr: OctreeHeader = *sample.user_header();
                let handover = t0.saturating_sub(hdr.carve_done_ns.max(last_done_ns));
                // Reuse the voxel model's leaf buffer: no allocation per frame.
                let mut octree = std::mem::take(&mut voxels.octree);
                octree.origin = hdr.origin;
                octree.side = hdr.side;
                octree.level = hdr.level as u8;
                octree.unknown_outside = hdr.flags & 1 != 0;
                octree.leaves.clear();
                octree.leaves.extend(sample.payload().iter().map(|r| Leaf {
                    x: r.x,
                    y: r.y,
                    z: r.z,
                    level: r.level,
                    color: r.color,
                }));
                drop(sample);
                let grid = grids.iter().find(|(g, _)| g.sequence == hdr.sequence);
                let sil = match grid {
                    Some((g, cells)) if cfg.fit.silhouettes => {
                        masks_from_grid(g, cells, &mut sil_masks)
                            .then(|| Silhouettes::new(&cams, &sil_masks))
                    }
                    _ => None,
                };
                let r = fit_octree(&mut tracker, &mut voxels, octree, sil.as_ref())?;
                let fit_done_ns = clock.now_ns();
                let mut msg = pose_message(&model, &hdr, &r, t0, fit_done_ns, &tracker);
                msg.octree_handover_ns = handover;
                publisher
                    .send_copy(msg)
                    .map_err(|e| anyhow::anyhow!("send pose: {e:?}"))?;
                let _ = ready.notify_with_custom_event_id(EventId::new(EVENT_SAMPLE_SENT));
                let done = clock.now_ns();
                last_done_ns = done;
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

/// Voxel model, distance field and one tracking step: the fit stage's work, shared with the
/// single-process baseline of `handclay bench rig`.
pub fn fit_octree(
    tracker: &mut Tracker<'_>,
    voxels: &mut VoxelModel,
    octree: Octree,
    silhouettes: Option<&Silhouettes>,
) -> Result<FitResult> {
    voxels.update(octree, DEFAULT_MAX_GRID_CELLS)?;
    voxels.build_field(FIELD_BAND);
    let field = CarvedField::new(voxels);
    let obs = Observation {
        field: &field,
        silhouettes,
    };
    Ok(tracker.step(&obs)?)
}

/// Masks holding exactly the sampled pixels of a silhouette grid (all that `Silhouettes::new`
/// reads), so the silhouette term sees what it would see on the full images.
pub fn masks_from_grid(g: &SilhouetteGridHeader, cells: &[u8], masks: &mut [Mask]) -> bool {
    let (gw, gh) = (g.grid_w as usize, g.grid_h as usize);
    if g.cameras as usize != masks.len()
        || cells.len() != masks.len() * gw * gh
        || masks
            .iter()
            .any(|m| (m.width, m.height) != (g.width, g.height))
    {
        return false;
    }
    let (step, off, w) = (g.step as usize, g.offset as usize, g.width as usize);
    for (v, m) in masks.iter_mut().enumerate() {
        m.data.fill(0);
        for j in 0..gh {
            for i in 0..gw {
                if cells[(v * gh + j) * gw + i] != 0 {
                    m.data[(off + j * step) * w + off + i * step] = 255;
                }
            }
        }
    }
    true
}

/// The grid `masks_from_grid` reads back (carve's encoding), for tests and the baseline.
pub fn sample_grid(masks: &[Mask], step: usize, offset: usize) -> (usize, usize, Vec<u8>) {
    let (w, h) = (masks[0].width as usize, masks[0].height as usize);
    let (gw, gh) = (
        w.saturating_sub(offset).div_ceil(step),
        h.saturating_sub(offset).div_ceil(step),
    );
    let mut out = vec![0u8; masks.len() * gw * gh];
    for (v, m) in masks.iter().enumerate() {
        for j in 0..gh {
            for i in 0..gw {
                out[(v * gh + j) * gw + i] =
                    (m.data[(offset + j * step) * w + offset + i * step] != 0) as u8;
            }
        }
    }
    (gw, gh, out)
}

/// Mean and max keypoint distance (mm) between two poses.
pub fn keypoint_errors(model: &HandModel, a: &HandPose, b: &HandPose) -> (f64, f64) {
    let ka = model.skeleton.pose(&a.dof).keypoints;
    let kb = model.skeleton.pose(&b.dof).keypoints;
    let d: Vec<f64> = ka
        .iter()
        .zip(kb.iter())
        .map(|(p, q)| (p - q).norm())
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (mean, d.iter().cloned().fold(0.0, f64::max))
}

fn pose_message(
    model: &HandModel,
    hdr: &OctreeHeader,
    r: &FitResult,
    fit_start_ns: u64,
    fit_done_ns: u64,
    tracker: &Tracker<'_>,
) -> HandPoseMsg {
    let mut m = HandPoseMsg::zeroed();
    m.sequence = hdr.sequence;
    m.capture_ns = hdr.capture_ns;
    m.frame_published_ns = hdr.frame_published_ns;
    m.carve_start_ns = hdr.carve_start_ns;
    m.carve_done_ns = hdr.carve_done_ns;
    m.fit_start_ns = fit_start_ns;
    m.fit_done_ns = fit_done_ns;
    m.frames_handover_ns = hdr.frames_handover_ns;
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
    m.outside_fraction = r.outside_fraction;
    m.iterations = r.iterations as u32;
    m.lost_reason = match r.lost {
        None => lost_reason::NONE,
        Some(Lost::EmptyModel) => lost_reason::EMPTY_MODEL,
        Some(Lost::PoorFit { .. }) | Some(Lost::Unexplained { .. }) => lost_reason::POOR_FIT,
        Some(Lost::NotFinite) => lost_reason::NOT_FINITE,
    };
    m.tracking_state = if r.lost.is_none() && tracker.last.is_some() {
        TrackingState::Tracking as u32
    } else {
        TrackingState::Searching as u32
    };
    if hdr.truth_valid != 0 {
        let (mean, max) = keypoint_errors(model, &r.pose, &HandPose { dof: hdr.truth_dof });
        m.truth_valid = 1;
        m.truth_mean_error_mm = mean;
        m.truth_max_error_mm = max;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::carve::SAMPLE_STEP;

    #[test]
    fn silhouette_grid_round_trips_to_the_same_samples() {
        let cams = handclay_geometry::camera::rig_cameras(
            &handclay_config::rig::RigFile::load_or_named("thesis4").unwrap(),
        )
        .unwrap();
        let model = HandModel::default_adult();
        let mut sim = handclay_geometry::sim::SimRig::new(&model, cams.clone(), 2);
        let mut masks = Vec::new();
        sim.render(&model, &model.flat_pose(), &mut masks);
        let (step, off) = (SAMPLE_STEP as usize, (SAMPLE_STEP / 2) as usize);
        let (gw, gh, cells) = sample_grid(&masks, step, off);
        let g = SilhouetteGridHeader {
            sequence: 0,
            cameras: masks.len() as u32,
            width: masks[0].width,
            height: masks[0].height,
            step: step as u32,
            offset: off as u32,
            grid_w: gw as u32,
            grid_h: gh as u32,
            _reserved: 0,
        };
        let mut back: Vec<Mask> = cams.iter().map(|c| Mask::new(c.width, c.height)).collect();
        assert!(masks_from_grid(&g, &cells, &mut back));
        let a = Silhouettes::new(&cams, &masks);
        let b = Silhouettes::new(&cams, &back);
        for (va, vb) in a.views.iter().zip(&b.views) {
            assert!(!va.samples.is_empty());
            assert_eq!(va.samples, vb.samples);
        }
    }
}
