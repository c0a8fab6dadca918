//! iceoryx2 services of one rig run, opened (or created) the same generous way by whichever
//! process comes first, so any later consumer can attach: the creator fixes the limits.
//!
//! - Every data service has safe overflow on: a full subscriber buffer drops its oldest sample,
//!   so a slow consumer never blocks a producer; consumers take the newest sample and count
//!   the ones they skip, the supervisor counts frames that never became a pose (sequence gaps).
//! - Each run has its own iceoryx2 file prefix (`run_id`), so concurrent rigs (tests, bench)
//!   never meet, and after a stop the supervisor can check that no file of the run is left.

use crate::{
    service, ClaySettingsMsg, ClaySurfaceHeader, ClayTopologyHeader, FrameSetHeader, HandPoseMsg,
    HandShapeMsg, LeafRecord, NodeStats, OctreeHeader, Quad, SilhouetteSetHeader, Vertex,
};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

pub type Srv = ipc::Service;
pub type FramesService = publish_subscribe::PortFactory<Srv, [u8], FrameSetHeader>;
pub type OctreeService = publish_subscribe::PortFactory<Srv, [LeafRecord], OctreeHeader>;
pub type SilhouetteService = publish_subscribe::PortFactory<Srv, [u8], SilhouetteSetHeader>;
pub type PoseService = publish_subscribe::PortFactory<Srv, HandPoseMsg, ()>;
pub type ShapeService = publish_subscribe::PortFactory<Srv, HandShapeMsg, ()>;
pub type SurfaceService = publish_subscribe::PortFactory<Srv, [Vertex], ClaySurfaceHeader>;
pub type TopologyService = publish_subscribe::PortFactory<Srv, [Quad], ClayTopologyHeader>;
pub type ClaySettingsService = publish_subscribe::PortFactory<Srv, ClaySettingsMsg, ()>;
pub type StatsService = publish_subscribe::PortFactory<Srv, NodeStats, ()>;
pub type EventService = event::PortFactory<Srv>;

/// Nodes a service admits: 4 stages + supervisor + restarts in flight + consumers (recorders,
/// viewers, bridges, `handclay topics`).
const MAX_NODES: usize = 32;
/// Subscribers of a bulk service (frames, silhouettes, octree: the next stage, recorders,
/// viewers). Each admitted subscriber sizes the publisher's pool (1.2 MB a frame set).
const MAX_SUBSCRIBERS: usize = 8;
/// Subscribers of a small service (poses, stats, clay): every consumer wants the poses.
const MAX_SMALL_SUBSCRIBERS: usize = 16;
/// Subscribers buffer this many frames / octrees: enough for "take the newest" with one in
/// flight; more would only add latency (and shared memory: 1.2 MB per frame set).
const BULK_BUFFER: usize = 2;
/// Poses and stats are small: buffer enough that the supervisor sees every one.
const SMALL_BUFFER: usize = 64;

/// A service or port that could not be opened or created (iceoryx2's error, with what was
/// being opened).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PortError(pub String);

impl PortError {
    pub fn new(what: String) -> Self {
        PortError(what)
    }
}

pub type Result<T> = std::result::Result<T, PortError>;

/// The iceoryx2 config of one run: its own file prefix.
pub fn iox_config(run_id: &str) -> Result<Config> {
    let mut cfg = Config::default();
    let prefix = format!("{run_id}_");
    cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| {
        PortError::new(format!(
            "run id '{run_id}' is not a valid file prefix: {e:?}"
        ))
    })?;
    Ok(cfg)
}

/// A node of this run. `signals`: let iceoryx2 turn SIGINT/SIGTERM into a termination request
/// seen by WaitSets (the stage processes); the supervisor handles signals itself.
pub fn node(cfg: &Config, name: &str, signals: bool) -> Result<Node<Srv>> {
    let mode = if signals {
        SignalHandlingMode::HandleTerminationRequests
    } else {
        SignalHandlingMode::Disabled
    };
    NodeBuilder::new()
        .config(cfg)
        .name(&NodeName::new(name).map_err(|e| PortError::new(format!("node name {name}: {e:?}")))?)
        .signal_handling_mode(mode)
        .create::<Srv>()
        .map_err(|e| PortError::new(format!("creating iceoryx2 node {name}: {e:?}")))
}

fn name(s: &str) -> Result<ServiceName> {
    ServiceName::new(s).map_err(|e| PortError::new(format!("service name {s}: {e:?}")))
}

pub fn frames(node: &Node<Srv>, prefix: &str) -> Result<FramesService> {
    node.service_builder(&name(&service::frames(prefix))?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameSetHeader>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(BULK_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .open_or_create()
        .map_err(|e| PortError::new(format!("frames service: {e:?}")))
}

pub fn octree(node: &Node<Srv>, prefix: &str) -> Result<OctreeService> {
    node.service_builder(&name(&service::octree(prefix))?)
        .publish_subscribe::<[LeafRecord]>()
        .user_header::<OctreeHeader>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(BULK_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .open_or_create()
        .map_err(|e| PortError::new(format!("octree service: {e:?}")))
}

pub fn silhouettes(node: &Node<Srv>, prefix: &str) -> Result<SilhouetteService> {
    node.service_builder(&name(&service::silhouettes(prefix))?)
        .publish_subscribe::<[u8]>()
        .user_header::<SilhouetteSetHeader>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        // Small (the silhouettes' boxes): room for the frames carved ahead of the fit.
        .subscriber_max_buffer_size(4)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .open_or_create()
        .map_err(|e| PortError::new(format!("silhouettes service: {e:?}")))
}

pub fn pose(node: &Node<Srv>, prefix: &str) -> Result<PoseService> {
    node.service_builder(&name(&service::pose(prefix))?)
        .publish_subscribe::<HandPoseMsg>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(SMALL_BUFFER)
        .subscriber_max_borrowed_samples(2)
        // A late viewer gets the current pose at once.
        .history_size(1)
        .open_or_create()
        .map_err(|e| PortError::new(format!("pose service: {e:?}")))
}

pub fn hand_shape(node: &Node<Srv>, prefix: &str) -> Result<ShapeService> {
    node.service_builder(&name(&service::hand_shape(prefix))?)
        .publish_subscribe::<HandShapeMsg>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(8)
        .subscriber_max_borrowed_samples(2)
        // Published when the model changes: history is how a later consumer gets it.
        .history_size(1)
        .open_or_create()
        .map_err(|e| PortError::new(format!("hand shape service: {e:?}")))
}

pub fn clay_surface(node: &Node<Srv>, prefix: &str) -> Result<SurfaceService> {
    node.service_builder(&name(&service::clay_surface(prefix))?)
        .publish_subscribe::<[Vertex]>()
        .user_header::<ClaySurfaceHeader>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(BULK_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(1)
        .open_or_create()
        .map_err(|e| PortError::new(format!("clay surface service: {e:?}")))
}

pub fn clay_topology(node: &Node<Srv>, prefix: &str) -> Result<TopologyService> {
    node.service_builder(&name(&service::clay_topology(prefix))?)
        .publish_subscribe::<[Quad]>()
        .user_header::<ClayTopologyHeader>()
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        // Published once: history is how a subscriber that comes later gets it.
        .history_size(1)
        .open_or_create()
        .map_err(|e| PortError::new(format!("clay topology service: {e:?}")))
}

pub fn clay_settings(node: &Node<Srv>, prefix: &str) -> Result<ClaySettingsService> {
    node.service_builder(&name(&service::clay_settings(prefix))?)
        .publish_subscribe::<ClaySettingsMsg>()
        .enable_safe_overflow(true)
        .max_publishers(8)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(8)
        .subscriber_max_borrowed_samples(2)
        // A setter (or a late clay) reads the current settings from the history.
        .history_size(1)
        .open_or_create()
        .map_err(|e| PortError::new(format!("clay settings service: {e:?}")))
}

/// The clay settings' two ends, as the clay stage and `handclay clay set` both hold them: a
/// subscriber (the history gives the current settings) and a publisher (requests, or acks).
pub struct ClaySettingsPorts {
    pub subscriber: iceoryx2::port::subscriber::Subscriber<Srv, ClaySettingsMsg, ()>,
    pub publisher: iceoryx2::port::publisher::Publisher<Srv, ClaySettingsMsg, ()>,
}

pub fn clay_settings_ports(node: &Node<Srv>, prefix: &str) -> Result<ClaySettingsPorts> {
    let service = clay_settings(node, prefix)?;
    Ok(ClaySettingsPorts {
        subscriber: service
            .subscriber_builder()
            .create()
            .map_err(|e| PortError::new(format!("clay settings subscriber: {e:?}")))?,
        publisher: service
            .publisher_builder()
            .create()
            .map_err(|e| PortError::new(format!("clay settings publisher: {e:?}")))?,
    })
}

pub fn stats(node: &Node<Srv>, prefix: &str) -> Result<StatsService> {
    node.service_builder(&name(&service::stats(prefix))?)
        .publish_subscribe::<NodeStats>()
        .enable_safe_overflow(true)
        .max_publishers(8)
        .max_subscribers(MAX_SMALL_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(SMALL_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .open_or_create()
        .map_err(|e| PortError::new(format!("stats service: {e:?}")))
}

pub fn event(node: &Node<Srv>, service_name: &str) -> Result<EventService> {
    node.service_builder(&name(service_name)?)
        .event()
        .max_listeners(16)
        .max_notifiers(8)
        .max_nodes(MAX_NODES)
        .event_id_max_value(8)
        .open_or_create()
        .map_err(|e| PortError::new(format!("event service {service_name}: {e:?}")))
}

/// Every service of a run, created up front by the supervisor so that the limits are its own.
pub struct AllServices {
    pub frames: FramesService,
    pub octree: OctreeService,
    pub silhouettes: SilhouetteService,
    pub pose: PoseService,
    pub clay_surface: SurfaceService,
    pub clay_topology: TopologyService,
    pub stats: StatsService,
    pub hand_shape: ShapeService,
    pub clay_settings: ClaySettingsService,
    pub events: Vec<EventService>,
}

pub fn create_all(node: &Node<Srv>, prefix: &str) -> Result<AllServices> {
    let events = [
        service::frames_ready(prefix),
        service::frames_wanted(prefix),
        service::octree_ready(prefix),
        service::octree_taken(prefix),
        service::pose_ready(prefix),
        service::control(prefix),
    ]
    .iter()
    .map(|n| event(node, n))
    .collect::<Result<Vec<_>>>()?;
    Ok(AllServices {
        frames: frames(node, prefix)
            .map_err(|e| PortError::new(format!("creating the rig's services: {e}")))?,
        octree: octree(node, prefix)?,
        silhouettes: silhouettes(node, prefix)?,
        pose: pose(node, prefix)?,
        clay_surface: clay_surface(node, prefix)?,
        clay_topology: clay_topology(node, prefix)?,
        stats: stats(node, prefix)?,
        hand_shape: hand_shape(node, prefix)?,
        clay_settings: clay_settings(node, prefix)?,
        events,
    })
}
