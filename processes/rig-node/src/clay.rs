//! The clay process: every trusted pose moves the finger tools (handclay-clay) from the last
//! trusted pose to this one; the surface positions go out after each step, the fixed topology
//! once (history 1, so a viewer that comes later still gets it). On stop the clay is exported.

use crate::config::RigConfig;
use crate::ports;
use crate::runtime::{event_loop, NodeContext, StatsPublisher};
use anyhow::{Context, Result};
use handclay_clay::export::{self, Format};
use handclay_clay::tools::{hand_tools, Primitive, ToolKind};
use handclay_clay::{Clay, ClayConfig};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_ipc_types::{
    service, ClaySurfaceHeader, ClayTopologyHeader, HandPoseMsg, Quad, Stage, Vertex,
};
use iceoryx2::port::update_connections::UpdateConnections;
use std::time::Duration;

const TOPOLOGY_VERSION: u32 = 1;

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    let model = HandModel::default_adult();
    let clay_cfg = match &cfg.clay.config {
        Some(p) => ClayConfig::load(p)?,
        None => ClayConfig::default(),
    };
    let tools_cfg = clay_cfg.tools.clone();
    let mut clay = Clay::new(clay_cfg)?;
    let node = ctx.node(Stage::Clay)?;
    let subscriber = ports::pose(&node, &ctx.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?;
    let pose_ready = ports::event(&node, &service::pose_ready(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose listener: {e:?}"))?;
    let n_vertices = clay.surface.data.len();
    let surface = ports::clay_surface(&node, &ctx.run_id)?
        .publisher_builder()
        .initial_max_slice_len(n_vertices)
        .create()
        .map_err(|e| anyhow::anyhow!("clay surface publisher: {e:?}"))?;
    let topology = ports::clay_topology(&node, &ctx.run_id)?
        .publisher_builder()
        .initial_max_slice_len(clay.surface.faces().len())
        .create()
        .map_err(|e| anyhow::anyhow!("clay topology publisher: {e:?}"))?;
    {
        let faces = clay.surface.faces();
        let mut s = topology
            .loan_slice_uninit(faces.len())
            .map_err(|e| anyhow::anyhow!("loan topology: {e:?}"))?;
        *s.user_header_mut() = ClayTopologyHeader {
            topology_version: TOPOLOGY_VERSION,
            vertices: n_vertices as u32,
            quads: faces.len() as u64,
        };
        let s = s.write_from_fn(|i| Quad { v: faces[i] });
        s.send()
            .map_err(|e| anyhow::anyhow!("send topology: {e:?}"))?;
    }
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Clay)?;
    let clock = ctx.clock.clone();
    let mut prev_tools: Option<Vec<Primitive>> = None;
    let mut last_stats_ns = 0u64;

    event_loop(
        ctx,
        &node,
        &[&pose_ready],
        Duration::from_millis(100),
        |_wake| {
            // Poses are small: step on the newest, count the rest as skipped.
            let mut newest: Option<HandPoseMsg> = None;
            while let Some(s) = subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("receive pose: {e:?}"))?
            {
                stats.stats.received += 1;
                if newest.replace(*s).is_some() {
                    stats.stats.dropped += 1;
                }
            }
            let now = clock.now_ns();
            if let Some(p) = newest {
                if !p.is_tracking() {
                    // An untrusted pose never touches the clay; the next trusted one starts anew.
                    prev_tools = None;
                } else {
                    let t0 = clock.now_ns();
                    let cur = hand_tools(
                        &model,
                        &HandPose { dof: p.dof },
                        ToolKind::Fingers,
                        &tools_cfg,
                    )?;
                    let prev = prev_tools.take().unwrap_or_else(|| cur.clone());
                    let rep = clay.step(&prev, &cur)?;
                    let step_ns = clock.now_ns() - t0;
                    prev_tools = Some(cur);
                    let data = &clay.surface.data;
                    let mut s = surface
                        .loan_slice_uninit(data.len())
                        .map_err(|e| anyhow::anyhow!("loan clay surface: {e:?}"))?;
                    for (dst, q) in s.payload_mut().iter_mut().zip(data.iter()) {
                        dst.write(Vertex {
                            x: q.x as f32,
                            y: q.y as f32,
                            z: q.z as f32,
                        });
                    }
                    // SAFETY: one vertex written per surface point above (lengths equal).
                    let mut s = unsafe { s.assume_init() };
                    *s.user_header_mut() = ClaySurfaceHeader {
                        sequence: p.sequence,
                        capture_ns: p.capture_ns,
                        pose_received_ns: t0,
                        step_done_ns: clock.now_ns(),
                        step_ns,
                        topology_version: TOPOLOGY_VERSION,
                        vertices: data.len() as u32,
                        moved: rep.moved as u32,
                        _reserved: 0,
                        volume_mm3: 0.0,
                    };
                    s.send()
                        .map_err(|e| anyhow::anyhow!("send clay surface: {e:?}"))?;
                    let done = clock.now_ns();
                    stats.stats.sent += 1;
                    stats.stats.last_step_ns = step_ns;
                    stats.stats.busy_ns += done - t0;
                }
            }
            if now.saturating_sub(last_stats_ns) > 200_000_000 {
                // The topology went out once, with history: a subscriber that came later (a
                // recorder, a viewer) is handed it when the publisher next looks.
                let _ = topology.update_connections();
                stats.publish(now);
                last_stats_ns = now;
            }
            Ok(true)
        },
    )?;
    stats.publish(clock.now_ns());
    if let Some(path) = &cfg.clay.export {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let format = Format::parse(ext).context("clay.export: expected .obj, .ply or .stl")?;
        export::write(&clay.mesh(), format, path)?;
        tracing::info!("clay written to {}", path.display());
    }
    Ok(())
}
