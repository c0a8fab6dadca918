//! How the clay's surface goes out after each step: the surface clay's data points every step
//! (its fixed topology once, with history, for viewers that come later); the volume clay's
//! surface — whose topology changes every step — as triangles, three vertices each
//! ([`CLAY_TRIANGLE_SOUP`]), at most every [`PREVIEW_EVERY_NS`] and at half its grid's
//! resolution, every other step's header alone (its grid's fingerprint in it), so that a
//! recording and a replay see every step either way.

use crate::ports;
use anyhow::Result;
use handclay_clay::Workpiece;
use handclay_ipc_types::{ClaySurfaceHeader, ClayTopologyHeader, Quad, Vertex, CLAY_TRIANGLE_SOUP};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::AllocationStrategy;
use iceoryx2::service::ipc::Service as Srv;

/// The surface clay's topology (it never changes).
pub const TOPOLOGY_VERSION: u32 = 1;
/// The volume clay's surface goes to viewers at most 5 times a second (~4 ms to extract).
pub const PREVIEW_EVERY_NS: u64 = 200_000_000;
/// The preview takes every second grid point: a quarter of the full surface's triangles.
pub const PREVIEW_STRIDE: usize = 2;

pub struct ClayPublisher {
    surface: Publisher<Srv, [Vertex], ClaySurfaceHeader>,
    topology: Option<Publisher<Srv, [Quad], ClayTopologyHeader>>,
    /// The volume clay's last preview, the fingerprint it showed, and whether the clay has
    /// changed since (a cut, the wheel's turn, a swell: any change of the fingerprint).
    preview_ns: Option<u64>,
    shown: Option<u64>,
    dirty: bool,
    last: Option<ClaySurfaceHeader>,
}

impl ClayPublisher {
    pub fn create(
        node: &iceoryx2::node::Node<Srv>,
        run_id: &str,
        clay: &Workpiece,
    ) -> Result<Self> {
        let (max_len, topology) = match clay {
            Workpiece::Surface(c) => {
                let faces = c.surface.faces();
                let topology = ports::clay_topology(node, run_id)?
                    .publisher_builder()
                    .initial_max_slice_len(faces.len())
                    .create()
                    .map_err(|e| anyhow::anyhow!("clay topology publisher: {e:?}"))?;
                let s = topology
                    .loan_slice_uninit(faces.len())
                    .map_err(|e| anyhow::anyhow!("loan topology: {e:?}"))?;
                let mut s = s.write_from_fn(|i| Quad { v: faces[i] });
                *s.user_header_mut() = ClayTopologyHeader {
                    topology_version: TOPOLOGY_VERSION,
                    vertices: c.surface.data.len() as u32,
                    quads: faces.len() as u64,
                };
                s.send()
                    .map_err(|e| anyhow::anyhow!("send topology: {e:?}"))?;
                (c.surface.data.len(), Some(topology))
            }
            // The start's preview; the publisher grows past it as needed (PowerOfTwo), and
            // every sample slot is this big: no headroom asked for.
            Workpiece::Volume(v) => (3 * v.preview_mesh(PREVIEW_STRIDE).triangles.len(), None),
        };
        let surface = ports::clay_surface(node, run_id)?
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| anyhow::anyhow!("clay surface publisher: {e:?}"))?;
        Ok(ClayPublisher {
            surface,
            topology,
            preview_ns: None,
            shown: None,
            dirty: false,
            last: None,
        })
    }

    /// After a step: its header (the surface's fields filled here) and the surface.
    pub fn step(&mut self, clay: &Workpiece, h: ClaySurfaceHeader, now_ns: u64) -> Result<()> {
        self.send(clay, h, now_ns, false)
    }

    /// Between steps: the volume clay's surface when a preview is owed (the last steps'
    /// changes had to wait for the preview's period). The surface clay sent its whole
    /// surface with each step: nothing is owed.
    pub fn idle(&mut self, clay: &Workpiece, now_ns: u64) -> Result<()> {
        match (clay, self.last) {
            (Workpiece::Volume(_), Some(h)) if self.dirty && self.preview_due(now_ns) => {
                self.send(clay, h, now_ns, true)
            }
            _ => Ok(()),
        }
    }

    /// A subscriber that came later (a recorder, a viewer) is handed the topology.
    pub fn update_connections(&self) {
        if let Some(t) = &self.topology {
            let _ = t.update_connections();
        }
    }

    fn preview_due(&self, now_ns: u64) -> bool {
        self.preview_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= PREVIEW_EVERY_NS)
    }

    fn send(
        &mut self,
        clay: &Workpiece,
        mut h: ClaySurfaceHeader,
        now_ns: u64,
        resend: bool,
    ) -> Result<()> {
        let vertices: Vec<Vertex> = match clay {
            Workpiece::Surface(_) => {
                h.topology_version = TOPOLOGY_VERSION;
                surface_vertices(clay, false)
            }
            Workpiece::Volume(v) => {
                h.topology_version = CLAY_TRIANGLE_SOUP;
                h.surface_fnv = v.fingerprint();
                self.dirty |= self.shown != Some(h.surface_fnv);
                if self.dirty && self.preview_due(now_ns) {
                    self.preview_ns = Some(now_ns);
                    self.shown = Some(h.surface_fnv);
                    self.dirty = false;
                    surface_vertices(clay, true)
                } else if resend {
                    return Ok(());
                } else {
                    Vec::new()
                }
            }
        };
        let mut s = self
            .surface
            .loan_slice_uninit(vertices.len())
            .map_err(|e| anyhow::anyhow!("loan clay surface: {e:?}"))?;
        for (dst, v) in s.payload_mut().iter_mut().zip(&vertices) {
            dst.write(*v);
        }
        // SAFETY: one vertex written per slot above (lengths equal).
        let mut s = unsafe { s.assume_init() };
        h.vertices = vertices.len() as u32;
        if let Workpiece::Surface(_) = clay {
            h.surface_fnv = handclay_ipc_types::vertices_fnv(s.payload());
        }
        *s.user_header_mut() = h;
        s.send()
            .map_err(|e| anyhow::anyhow!("send clay surface: {e:?}"))?;
        self.last = Some(h);
        Ok(())
    }
}

/// The clay's surface as it goes out: the surface clay's data points; the volume clay's
/// preview triangles, three vertices each, when `preview`, else none. The live clay and a
/// replay send the same.
pub fn surface_vertices(clay: &Workpiece, preview: bool) -> Vec<Vertex> {
    match clay {
        Workpiece::Surface(c) => c.surface.data.iter().map(vertex).collect(),
        Workpiece::Volume(v) if preview => {
            let m = v.preview_mesh(PREVIEW_STRIDE);
            m.triangles
                .iter()
                .flat_map(|t| t.map(|i| vertex(&m.positions[i as usize])))
                .collect()
        }
        Workpiece::Volume(_) => Vec::new(),
    }
}

fn vertex(p: &handclay_geometry::mesh::Point) -> Vertex {
    Vertex {
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
    }
}
