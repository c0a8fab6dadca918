//! The channels a recording (or the live view) carries, in one Foxglove context: each rig
//! message is logged once and every sink attached to the context (the MCAP writer, the
//! WebSocket server) receives it. A Foxglove channel no sink wants costs nothing: its message
//! is not even built.

use crate::native::{self, Layout};
use crate::scene;
use crate::topics::{self, Group, TopicSet};
use anyhow::{Context as _, Result};
use foxglove::schemas::{FrameTransforms, PointCloud, RawImage, SceneUpdate};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};
use handclay_config::hand::HandSpec;
use handclay_geometry::hand::shape::{self, Shape, SHAPE_NAMES};
use handclay_geometry::hand::HandModel;
use handclay_ipc_types::{
    ClaySettingsMsg, ClaySurfaceHeader, ClayTopologyHeader, FrameSetHeader, HandPoseMsg,
    HandShapeMsg, LeafRecord, NodeStats, OctreeHeader, Quad, SilhouetteSetHeader, Vertex,
    CLAY_TRIANGLE_SOUP,
};
use std::collections::BTreeMap;
use std::sync::Arc;

/// Subdivision level of the hand surface sent to Foxglove (level 1: ~1.5k quads, enough to see).
const HAND_LEVEL: usize = 1;
/// The clay mesh goes to Foxglove at most 5 times a second (it is ~150 kB a message).
const CLAY_MESH_EVERY_NS: u64 = 200_000_000;

pub struct Channels {
    pub ctx: Arc<Context>,
    topics: TopicSet,
    frames: Option<Arc<RawChannel>>,
    silhouettes: Option<Arc<RawChannel>>,
    octree: Option<Arc<RawChannel>>,
    pose: Option<Arc<RawChannel>>,
    hand_shape: Option<Arc<RawChannel>>,
    clay_settings: Option<Arc<RawChannel>>,
    clay_steps: Option<Arc<RawChannel>>,
    dimensions: Option<Arc<RawChannel>>,
    clay_surface: Option<Arc<RawChannel>>,
    clay_topology: Option<Arc<RawChannel>>,
    stats: Option<Arc<RawChannel>>,
    cameras: Vec<Channel<RawImage>>,
    voxels: Option<Channel<PointCloud>>,
    skeleton: Option<Channel<SceneUpdate>>,
    hand: Option<Channel<SceneUpdate>>,
    tf: Option<Channel<FrameTransforms>>,
    joints: Option<Arc<RawChannel>>,
    clay: Option<Channel<SceneUpdate>>,
    /// The rig's hand file, and the hand the surface is drawn with (its latest shape).
    base: HandModel,
    model: HandModel,
    topology: Vec<Quad>,
    /// When the clay mesh was last sent, and whether it changed since.
    clay_shown_ns: Option<u64>,
    clay_dirty: bool,
    /// Messages logged per topic.
    pub logged: BTreeMap<String, u64>,
}

fn native_channel(ctx: &Arc<Context>, topic: &str, layout: Layout) -> Result<Arc<RawChannel>> {
    ctx.channel_builder(topic)
        .message_encoding(native::MESSAGE_ENCODING)
        .schema(Schema::new(
            layout.type_name,
            native::SCHEMA_ENCODING,
            layout.text().into_bytes(),
        ))
        .build_raw()
        .with_context(|| format!("channel {topic}"))
}

fn typed_channel<T: foxglove::Encode>(
    ctx: &Arc<Context>,
    on: bool,
    topic: &str,
) -> Option<Channel<T>> {
    on.then(|| ctx.channel_builder(topic).build())
}

impl Channels {
    /// The channels of the groups in `topics` (only those are advertised and written).
    pub fn new(ctx: Arc<Context>, topics: TopicSet) -> Result<Self> {
        let has = |g| topics.has(g);
        let native = |g, topic, layout| -> Result<Option<Arc<RawChannel>>> {
            has(g)
                .then(|| native_channel(&ctx, topic, layout))
                .transpose()
        };
        let joints = match has(Group::Hand) {
            true => Some(
                ctx.channel_builder(topics::JOINTS)
                    .message_encoding("json")
                    .schema(Schema::new(
                        "handclay.HandJoints",
                        "jsonschema",
                        serde_json::to_vec(&scene::joints_schema())?,
                    ))
                    .build_raw()
                    .context("channel /hand/joints")?,
            ),
            false => None,
        };
        let dimensions = match has(Group::Hand) {
            true => Some(
                ctx.channel_builder(topics::DIMENSIONS)
                    .message_encoding("json")
                    .schema(Schema::new(
                        "handclay.HandDimensions",
                        "jsonschema",
                        serde_json::to_vec(&dimensions_schema())?,
                    ))
                    .build_raw()
                    .context("channel /hand/dimensions")?,
            ),
            false => None,
        };
        Ok(Channels {
            hand_shape: native(Group::Pose, topics::HAND_SHAPE, native::hand_shape())?,
            clay_settings: native(Group::Pose, topics::CLAY_SETTINGS, native::clay_settings())?,
            clay_steps: native(Group::Pose, topics::CLAY_STEPS, native::clay_step())?,
            dimensions,
            frames: native(Group::Frames, topics::FRAMES, native::frames())?,
            silhouettes: native(
                Group::Silhouettes,
                topics::SILHOUETTES,
                native::silhouettes(),
            )?,
            octree: native(Group::Octree, topics::OCTREE, native::octree())?,
            pose: native(Group::Pose, topics::POSE, native::pose())?,
            clay_surface: native(Group::Clay, topics::CLAY_SURFACE, native::clay_surface())?,
            clay_topology: native(Group::Clay, topics::CLAY_TOPOLOGY, native::clay_topology())?,
            stats: native(Group::Stats, topics::STATS, native::stats())?,
            cameras: Vec::new(),
            voxels: typed_channel(&ctx, has(Group::Voxels), topics::VOXELS),
            skeleton: typed_channel(&ctx, has(Group::Hand), topics::SKELETON),
            hand: typed_channel(&ctx, has(Group::Hand), topics::HAND_SURFACE),
            tf: typed_channel(&ctx, has(Group::Hand), topics::HAND_FRAMES),
            clay: typed_channel(&ctx, has(Group::ClayScene), topics::CLAY),
            joints,
            base: HandModel::default_adult(),
            model: HandModel::default_adult(),
            topology: Vec::new(),
            clay_shown_ns: None,
            clay_dirty: false,
            logged: BTreeMap::new(),
            topics,
            ctx,
        })
    }

    fn count(&mut self, topic: &str) {
        *self.logged.entry(topic.to_string()).or_default() += 1;
    }

    fn raw(&mut self, ch: fn(&Self) -> &Option<Arc<RawChannel>>, parts: &[&[u8]], t: u64) {
        let Some(c) = ch(self).clone() else {
            return;
        };
        if !c.has_sinks() {
            return;
        }
        c.log_with_meta(&parts.concat(), PartialMetadata::with_log_time(t));
        self.count(c.topic());
    }

    /// Logs on a typed channel when it exists and some sink wants it.
    fn typed<T: foxglove::Encode>(
        ch: &Option<Channel<T>>,
        logged: &mut BTreeMap<String, u64>,
        t: u64,
        make: impl FnOnce() -> T,
    ) {
        if let Some(c) = ch {
            if c.has_sinks() {
                c.log_with_time(&make(), t);
                *logged.entry(c.topic().to_string()).or_default() += 1;
            }
        }
    }

    /// A frame set (native) and its images (Foxglove); `t`: log time, unix ns.
    pub fn frames(&mut self, h: &FrameSetHeader, px: &[u8], t: u64) {
        self.raw(|s| &s.frames, &[native::bytes_of(h), px], t);
        if !self.topics.has(Group::Images) {
            return;
        }
        // Cameras' channels are made when the first frame set says how many there are.
        let n = h.cameras as usize * h.width as usize * h.height as usize;
        if px.len() != n {
            return;
        }
        while self.cameras.len() < h.cameras as usize {
            let topic = format!("{}{}", topics::CAMERA_PREFIX, self.cameras.len());
            self.cameras.push(self.ctx.channel_builder(topic).build());
        }
        for c in 0..h.cameras as usize {
            if self.cameras[c].has_sinks() {
                let img = scene::camera_image(h, px, c, scene::timestamp(t));
                self.cameras[c].log_with_time(&img, t);
                let topic = self.cameras[c].topic().to_string();
                self.count(&topic);
            }
        }
    }

    pub fn silhouettes(&mut self, h: &SilhouetteSetHeader, px: &[u8], t: u64) {
        self.raw(|s| &s.silhouettes, &[native::bytes_of(h), px], t);
    }

    pub fn octree(&mut self, h: &OctreeHeader, leaves: &[LeafRecord], t: u64) {
        self.raw(
            |s| &s.octree,
            &[native::bytes_of(h), native::slice_bytes(leaves)],
            t,
        );
        let stamp = scene::timestamp(t);
        Self::typed(&self.voxels, &mut self.logged, t, || {
            scene::voxels(h, leaves, stamp)
        });
    }

    pub fn pose(&mut self, m: &HandPoseMsg, t: u64) {
        self.raw(|s| &s.pose, &[native::bytes_of(m)], t);
        let stamp = scene::timestamp(t);
        if let Some(j) = self.joints.as_ref().filter(|j| j.has_sinks()) {
            let body = serde_json::to_vec(&scene::joints_json(m, t)).unwrap_or_default();
            j.log_with_meta(&body, PartialMetadata::with_log_time(t));
            *self.logged.entry(topics::JOINTS.to_string()).or_default() += 1;
        }
        Self::typed(&self.skeleton, &mut self.logged, t, || {
            scene::skeleton(m, stamp)
        });
        Self::typed(&self.tf, &mut self.logged, t, || scene::frames(m, stamp));
        if m.dof.iter().all(|v| v.is_finite()) {
            let model = &self.model;
            Self::typed(&self.hand, &mut self.logged, t, || {
                scene::hand_surface(model, m, HAND_LEVEL, stamp)
            });
        }
    }

    /// The rig's hand file (the hand surface is drawn with it, changed by the shapes logged).
    pub fn set_hand(&mut self, spec: HandSpec) {
        self.base = HandModel::new(spec);
        self.model = self.base.clone();
    }

    /// The online calibration's shape (native), its dimensions (JSON), and the hand drawn
    /// from now on.
    pub fn clay_settings(&mut self, m: &ClaySettingsMsg, t: u64) {
        self.raw(|s| &s.clay_settings, &[native::bytes_of(m)], t);
    }

    /// A clay step's header (the surface goes to `clay_surface`, when recorded).
    pub fn clay_step(&mut self, h: &ClaySurfaceHeader, t: u64) {
        self.raw(|s| &s.clay_steps, &[native::bytes_of(h)], t);
    }

    pub fn hand_shape(&mut self, m: &HandShapeMsg, t: u64) {
        self.raw(|s| &s.hand_shape, &[native::bytes_of(m)], t);
        let s = Shape(m.shape);
        if s.is_finite() {
            self.model = self.base.with_spec(shape::apply(&self.base.spec, &s));
        }
        if let Some(j) = self.dimensions.as_ref().filter(|j| j.has_sinks()) {
            let body = serde_json::to_vec(&dimensions_json(m)).unwrap_or_default();
            j.log_with_meta(&body, PartialMetadata::with_log_time(t));
            *self
                .logged
                .entry(topics::DIMENSIONS.to_string())
                .or_default() += 1;
        }
    }

    pub fn clay_topology(&mut self, h: &ClayTopologyHeader, quads: &[Quad], t: u64) {
        self.topology = quads.to_vec();
        self.raw(
            |s| &s.clay_topology,
            &[native::bytes_of(h), native::slice_bytes(quads)],
            t,
        );
    }

    /// The native surface every step; the Foxglove mesh (~150 kB) at most every
    /// `CLAY_MESH_EVERY_NS` and only when the clay changed (plus its first state).
    pub fn clay_surface(&mut self, h: &ClaySurfaceHeader, v: &[Vertex], t: u64) {
        self.raw(
            |s| &s.clay_surface,
            &[native::bytes_of(h), native::slice_bytes(v)],
            t,
        );
        self.clay_dirty |= h.moved > 0;
        if h.topology_version == CLAY_TRIANGLE_SOUP {
            // The volume clay sends its surface only now and then (and no more often than
            // Foxglove is sent one): each one that comes is shown.
            if !v.is_empty() {
                let stamp = scene::timestamp(t);
                Self::typed(&self.clay, &mut self.logged, t, || {
                    scene::clay_triangles(h, v, stamp)
                });
                self.clay_shown_ns = Some(t);
                self.clay_dirty = false;
            }
            return;
        }
        let due = match self.clay_shown_ns {
            None => true,
            Some(s) => self.clay_dirty && t.saturating_sub(s) >= CLAY_MESH_EVERY_NS,
        };
        if due && !self.topology.is_empty() {
            let stamp = scene::timestamp(t);
            let quads = &self.topology;
            Self::typed(&self.clay, &mut self.logged, t, || {
                scene::clay(h, v, quads, stamp)
            });
            self.clay_shown_ns = Some(t);
            self.clay_dirty = false;
        }
    }

    pub fn stats(&mut self, s: &NodeStats, t: u64) {
        self.raw(|c| &c.stats, &[native::bytes_of(s)], t);
    }
}

/// `/hand/dimensions`: the calibrated hand as a person would measure it.
pub fn dimensions_json(m: &HandShapeMsg) -> serde_json::Value {
    let named = |v: &[f64]| -> serde_json::Map<String, serde_json::Value> {
        SHAPE_NAMES
            .iter()
            .zip(v)
            .map(|(n, x)| (n.to_string(), serde_json::json!(x)))
            .collect()
    };
    serde_json::json!({
        "version": m.version,
        "settled": m.settled != 0,
        "frames": m.frames,
        "keyframes": m.keyframes,
        "batches": m.batches,
        "dimensions": named(&m.dimensions),
        "sigma": named(&m.sigma),
        "constrained": SHAPE_NAMES
            .iter()
            .enumerate()
            .map(|(j, n)| (n.to_string(), serde_json::json!(m.constrained & (1 << j) != 0)))
            .collect::<serde_json::Map<_, _>>(),
    })
}

fn dimensions_schema() -> serde_json::Value {
    let numbers = serde_json::json!({"type": "object", "additionalProperties": {"type": "number"}});
    serde_json::json!({
        "type": "object",
        "properties": {
            "version": {"type": "integer"},
            "settled": {"type": "boolean"},
            "frames": {"type": "integer"},
            "keyframes": {"type": "integer"},
            "batches": {"type": "integer"},
            "dimensions": numbers,
            "sigma": numbers,
            "constrained": {"type": "object", "additionalProperties": {"type": "boolean"}},
        },
    })
}
