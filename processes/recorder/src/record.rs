//! The live recorder / viewer: a thread that receives from the rig's services and copies each
//! sample out at once (so the rig's shared memory is released within microseconds), and a
//! thread that logs the copies to the Foxglove context (MCAP file, WebSocket server). Between
//! them a bounded queue: when the writer falls behind, new samples are dropped and counted —
//! the rig never waits for a recorder.

use crate::channels::Channels;
use crate::paced::PacedFile;
use crate::topics::{Group, TopicSet};
use anyhow::{Context as _, Result};
use foxglove::{Context, McapCompression, McapWriteOptions, McapWriter};
use handclay_ipc_types::{
    control, ports, service, ClaySettingsMsg, ClaySurfaceHeader, ClayTopologyHeader,
    FrameSetHeader, HandPoseMsg, HandShapeMsg, LeafRecord, NodeStats, OctreeHeader, Quad,
    SilhouetteSetHeader, Vertex,
};
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The MCAP file's metadata record holding the rig's resolved config (what replay runs).
pub const RIG_METADATA: &str = "handclay.rig";
/// The key of the rig's hand file in `RIG_METADATA`.
pub const HAND_METADATA_KEY: &str = "hand";
/// A chunk is closed at least this often, so a recorder killed with SIGKILL loses at most
/// this much (plus what the OS had not written).
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    None,
    Lz4,
    Zstd,
}

impl Compression {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Compression::None),
            "lz4" => Some(Compression::Lz4),
            "zstd" => Some(Compression::Zstd),
            _ => None,
        }
    }

    fn mcap(self) -> Option<McapCompression> {
        match self {
            Compression::None => None,
            Compression::Lz4 => Some(McapCompression::Lz4),
            Compression::Zstd => Some(McapCompression::Zstd),
        }
    }
}

#[derive(Clone, Debug)]
pub struct RecordOptions {
    pub run_id: String,
    /// The MCAP file to write (None: live view only).
    pub out: Option<PathBuf>,
    /// Serve the channels over Foxglove's WebSocket protocol on 127.0.0.1 at this port (0: any).
    pub view_port: Option<u16>,
    pub topics: TopicSet,
    pub duration: Option<Duration>,
    pub compression: Compression,
    /// The rig's resolved config, stored in the file for replay.
    pub config_text: Option<String>,
    /// The rig's hand file (its text), stored beside it: the shapes the online calibration
    /// publishes are relative to it (`handclay hand calibrate --from-recording`).
    pub hand_text: Option<String>,
    /// Samples buffered between the receiving and the writing thread.
    pub queue: usize,
    /// The supervisor's pid: when it is gone the rig is, and the recorder stops.
    pub supervisor_pid: Option<u32>,
    /// Disk bandwidth the file may take (MB/s; None: unbounded) — also a stand-in slow disk.
    pub write_limit_mb_s: Option<f64>,
    /// Written once every subscriber is attached: a supervisor starting the recorder with the
    /// rig waits for it before the capture starts, so the file holds the run from its first
    /// frame.
    pub ready_file: Option<PathBuf>,
}

/// How long the recorder keeps receiving after the rig's stop request while the stages still
/// publish (their last frames in flight); then it finishes the file anyway.
const DRAIN_AFTER_STOP: Duration = Duration::from_secs(4);

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecordReport {
    pub seconds: f64,
    /// Samples taken from each service, and those dropped because the writer was behind.
    pub received: BTreeMap<String, u64>,
    pub dropped: BTreeMap<String, u64>,
    /// Frame sets the recorder never saw (sequence gaps: overwritten in its buffer).
    pub frames_missed: u64,
    /// Poses recorded whose frame set is not in the file (with frames recorded): those of
    /// frame sets from before the first it received (in flight, or overwritten in its buffer
    /// while it started) are `poses_before_frames`; the rest are of the sets it missed.
    pub poses_without_frames: u64,
    pub poses_before_frames: u64,
    /// Messages written per topic.
    pub logged: BTreeMap<String, u64>,
    pub bytes: u64,
    /// CPU time of the whole recorder process (both threads), and per frame set received.
    pub cpu_s: f64,
    pub view_port: Option<u16>,
    pub stopped_by: String,
}

// Each item is moved once through the queue; boxing the headers would cost an allocation each.
#[allow(clippy::large_enum_variant)]
enum Item {
    Frames(FrameSetHeader, Vec<u8>),
    Silhouettes(SilhouetteSetHeader, Vec<u8>),
    Octree(OctreeHeader, Vec<LeafRecord>),
    Pose(Box<HandPoseMsg>),
    Shape(Box<HandShapeMsg>),
    Settings(ClaySettingsMsg),
    Step(ClaySurfaceHeader),
    Surface(ClaySurfaceHeader, Vec<Vertex>),
    Topology(ClayTopologyHeader, Vec<Quad>),
    Stats(NodeStats),
}

fn mono_to_unix_offset() -> i128 {
    let now = |clock| {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: ts is a valid timespec for clock_gettime to fill.
        unsafe { libc::clock_gettime(clock, &mut ts) };
        ts.tv_sec as i128 * 1_000_000_000 + ts.tv_nsec as i128
    };
    now(libc::CLOCK_REALTIME) - now(libc::CLOCK_MONOTONIC)
}

pub fn process_cpu_s() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

fn iox<T>(what: &str) -> impl FnOnce(T) -> anyhow::Error + '_
where
    T: std::fmt::Debug,
{
    move |e| anyhow::anyhow!("{what}: {e:?}")
}

/// Records (and/or serves) until `stop` is set, the duration ends, or the rig stops.
/// `on_ready` is called once the sinks are open (with the view's port) — tests and the CLI
/// use it to know when to start looking.
pub fn run(
    opts: &RecordOptions,
    stop: &AtomicBool,
    on_ready: impl FnOnce(Option<u16>),
) -> Result<RecordReport> {
    let ctx = Context::new();
    let mut report = RecordReport::default();
    let offset = mono_to_unix_offset();
    let to_unix = move |mono: u64| (mono as i128 + offset).max(0) as u64;
    let handle = match &opts.out {
        Some(path) => {
            let options = McapWriteOptions::new()
                .compression(opts.compression.mcap())
                .chunk_size(Some(4 << 20))
                .profile("handclay")
                .library(format!("handclay-recorder {}", env!("CARGO_PKG_VERSION")));
            let file = std::fs::File::create_new(path)
                .with_context(|| format!("creating {}", path.display()))?;
            let h = McapWriter::with_options(options)
                .context(&ctx)
                .create(PacedFile::new(file, opts.write_limit_mb_s))
                .with_context(|| format!("starting the recording in {}", path.display()))?;
            let mut meta = BTreeMap::new();
            meta.insert("run_id".to_string(), opts.run_id.clone());
            meta.insert(
                "config".to_string(),
                opts.config_text.clone().unwrap_or_default(),
            );
            meta.insert(
                HAND_METADATA_KEY.to_string(),
                opts.hand_text.clone().unwrap_or_default(),
            );
            meta.insert("clock_offset_ns".to_string(), offset.to_string());
            meta.insert("topics".to_string(), opts.topics.to_string());
            h.write_metadata(RIG_METADATA, meta)
                .context("writing the rig's metadata")?;
            h.flush().context("flushing the recording")?;
            Some(h)
        }
        None => None,
    };
    let server = match opts.view_port {
        Some(port) => Some(
            foxglove::WebSocketServer::new()
                .name(format!("handclay {}", opts.run_id))
                .bind("127.0.0.1", port)
                .context(&ctx)
                .start_blocking()
                .with_context(|| {
                    format!("starting the Foxglove WebSocket server on port {port}")
                })?,
        ),
        None => None,
    };
    report.view_port = server.as_ref().map(|s| s.port());
    let mut channels = Channels::new(ctx.clone(), opts.topics.clone())?;
    if let Some(text) = opts.hand_text.as_deref().filter(|t| !t.is_empty()) {
        channels.set_hand(
            handclay_config::hand::HandSpec::parse(text, "the rig's hand file")
                .context("the rig's hand file")?,
        );
    }

    let (tx, rx) = mpsc::sync_channel::<Item>(opts.queue.max(1));
    let (recycle_tx, recycle_rx) = mpsc::channel::<Vec<u8>>();
    let writer = std::thread::Builder::new()
        .name("recorder-writer".into())
        .spawn(move || -> Result<(Channels, Option<u64>)> {
            let mut last_flush = Instant::now();
            let mut handle = handle;
            loop {
                match rx.recv_timeout(FLUSH_EVERY) {
                    Ok(item) => match item {
                        Item::Frames(h, px) => {
                            channels.frames(&h, &px, to_unix(h.capture_ns));
                            let _ = recycle_tx.send(px);
                        }
                        Item::Silhouettes(h, px) => {
                            channels.silhouettes(&h, &px, to_unix(h.capture_ns))
                        }
                        Item::Octree(h, l) => channels.octree(&h, &l, to_unix(h.capture_ns)),
                        Item::Pose(m) => channels.pose(&m, to_unix(m.capture_ns)),
                        Item::Shape(m) => channels.hand_shape(&m, to_unix(mono_now())),
                        Item::Settings(m) => channels.clay_settings(&m, to_unix(mono_now())),
                        Item::Step(h) => channels.clay_step(&h, to_unix(h.capture_ns)),
                        Item::Surface(h, v) => channels.clay_surface(&h, &v, to_unix(h.capture_ns)),
                        Item::Topology(h, q) => channels.clay_topology(&h, &q, to_unix(mono_now())),
                        Item::Stats(s) => channels.stats(&s, to_unix(s.stamp_ns)),
                    },
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
                if last_flush.elapsed() >= FLUSH_EVERY {
                    if let Some(h) = &handle {
                        h.flush().context("flushing the recording")?;
                    }
                    last_flush = Instant::now();
                }
            }
            let bytes = match handle.take() {
                Some(h) => {
                    let mut w = h.close().context("finishing the recording")?;
                    use std::io::Seek;
                    Some(w.stream_position()?)
                }
                None => None,
            };
            Ok((channels, bytes))
        })?;
    on_ready(report.view_port);

    let started = Instant::now();
    let stopped_by = receive(opts, stop, &tx, &recycle_rx, &mut report, started);
    drop(tx);
    let (channels, bytes) = writer
        .join()
        .map_err(|_| anyhow::anyhow!("the recorder's writer thread panicked"))??;
    if let Some(s) = server {
        s.stop().wait_blocking();
    }
    report.stopped_by = stopped_by?;
    report.seconds = started.elapsed().as_secs_f64();
    report.logged = channels.logged;
    report.bytes = bytes.unwrap_or(0);
    report.cpu_s = process_cpu_s();
    Ok(report)
}

fn mono_now() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: as in mono_to_unix_offset.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The receiving side; returns why it stopped.
fn receive(
    opts: &RecordOptions,
    stop: &AtomicBool,
    tx: &mpsc::SyncSender<Item>,
    recycle: &mpsc::Receiver<Vec<u8>>,
    report: &mut RecordReport,
    started: Instant,
) -> Result<String> {
    let t = &opts.topics;
    let run = opts.run_id.as_str();
    let iox_cfg = ports::iox_config(run)?;
    let node = ports::node(
        &iox_cfg,
        &format!("{run}-recorder-{}", std::process::id()),
        false,
    )?;
    let want_frames = t.has(Group::Frames) || t.has(Group::Images);
    let frames = match want_frames {
        true => Some(
            ports::frames(&node, run)?
                .subscriber_builder()
                .create()
                .map_err(iox("frames subscriber"))?,
        ),
        false => None,
    };
    let silhouettes = match t.has(Group::Silhouettes) {
        true => Some(
            ports::silhouettes(&node, run)?
                .subscriber_builder()
                .create()
                .map_err(iox("silhouettes subscriber"))?,
        ),
        false => None,
    };
    let octree = match t.has(Group::Octree) || t.has(Group::Voxels) {
        true => Some(
            ports::octree(&node, run)?
                .subscriber_builder()
                .create()
                .map_err(iox("octree subscriber"))?,
        ),
        false => None,
    };
    let pose_service = ports::pose(&node, run)?;
    let pose = pose_service
        .subscriber_builder()
        .create()
        .map_err(iox("pose subscriber"))?;
    let shapes = ports::hand_shape(&node, run)?
        .subscriber_builder()
        .create()
        .map_err(iox("hand shape subscriber"))?;
    let settings = ports::clay_settings(&node, run)?
        .subscriber_builder()
        .create()
        .map_err(iox("clay settings subscriber"))?;
    let clay = t.has(Group::Clay) || t.has(Group::ClayScene);
    let surface_service = ports::clay_surface(&node, run)?;
    // Always: each step's header goes with the poses (replay follows the live clay by it).
    let surface = surface_service
        .subscriber_builder()
        .create()
        .map_err(iox("clay surface subscriber"))?;
    let topology = match clay {
        true => Some(
            ports::clay_topology(&node, run)?
                .subscriber_builder()
                .create()
                .map_err(iox("clay topology subscriber"))?,
        ),
        false => None,
    };
    let stats = match t.has(Group::Stats) {
        true => Some(
            ports::stats(&node, run)?
                .subscriber_builder()
                .create()
                .map_err(iox("stats subscriber"))?,
        ),
        false => None,
    };
    let listen = |name: String| -> Result<_> {
        ports::event(&node, &name)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("listener {name}: {e:?}"))
    };
    let listeners = [
        listen(service::frames_ready(run))?,
        listen(service::octree_ready(run))?,
        listen(service::pose_ready(run))?,
    ];
    let control_listener = listen(service::control(run))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ports::Srv>()
        .map_err(iox("waitset"))?;
    let mut guards = Vec::new();
    for l in &listeners {
        guards.push(
            waitset
                .attach_notification(l)
                .map_err(iox("waitset attach"))?,
        );
    }
    let control_guard = waitset
        .attach_notification(&control_listener)
        .map_err(iox("waitset attach"))?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(50))
        .map_err(iox("waitset interval"))?;

    if let Some(f) = &opts.ready_file {
        std::fs::write(f, std::process::id().to_string())
            .with_context(|| format!("writing {}", f.display()))?;
    }
    // After the stop request: the stages still publishing the frames in flight (fit, clay).
    let publishing = || {
        pose_service.dynamic_config().number_of_publishers() > 0
            || (clay && surface_service.dynamic_config().number_of_publishers() > 0)
    };
    let mut stop_requested: Option<Instant> = None;
    let send = |item: Item, topic: &str, report: &mut RecordReport| {
        *report.received.entry(topic.to_string()).or_default() += 1;
        if tx.try_send(item).is_err() {
            *report.dropped.entry(topic.to_string()).or_default() += 1;
        }
    };
    let mut book = FrameBook::default();
    let take_frames = |book: &mut FrameBook, report: &mut RecordReport| -> Result<()> {
        if let Some(s) = &frames {
            while let Some(smp) = s.receive().map_err(iox("receive frames"))? {
                let h = *smp.user_header();
                book.frame(h.sequence, report);
                let mut buf = recycle.try_recv().unwrap_or_default();
                buf.clear();
                buf.extend_from_slice(smp.payload());
                drop(smp);
                send(Item::Frames(h, buf), crate::topics::FRAMES, report);
            }
        }
        Ok(())
    };
    // Why the recorder stops, once it does: a last pass takes the frame sets of the poses
    // already taken (a pose can be taken before its set, which came after the pass's frames).
    let finish = |why: String, book: &mut FrameBook, report: &mut RecordReport| -> Result<String> {
        take_frames(book, report)?;
        book.settle(report, true);
        Ok(why)
    };
    let mut last_alive_check = Instant::now();
    loop {
        let mut rig_stopped = false;
        // Taken before this pass receives: a pass that starts with the stages gone drains
        // everything they published.
        let still_publishing = stop_requested.is_some() && publishing();
        waitset
            .wait_and_process_once(|id| {
                for (l, g) in listeners.iter().zip(&guards) {
                    if id.has_event_from(g) {
                        let _ = l.try_wait(|_| {});
                    }
                }
                if id.has_event_from(&control_guard) {
                    let _ = control_listener.try_wait(|e| {
                        if e.id.as_value() == control::STOP {
                            rig_stopped = true;
                        }
                    });
                }
                CallbackProgression::Continue
            })
            .map_err(iox("waitset wait"))?;
        take_frames(&mut book, report)?;
        book.settle(report, false);
        if let Some(s) = &silhouettes {
            while let Some(smp) = s.receive().map_err(iox("receive silhouettes"))? {
                let item = Item::Silhouettes(*smp.user_header(), smp.payload().to_vec());
                send(item, crate::topics::SILHOUETTES, report);
            }
        }
        if let Some(s) = &octree {
            while let Some(smp) = s.receive().map_err(iox("receive octree"))? {
                let item = Item::Octree(*smp.user_header(), smp.payload().to_vec());
                send(item, crate::topics::OCTREE, report);
            }
        }
        // Shapes before poses: fit sends a shape before the first pose fitted with it.
        while let Some(smp) = shapes.receive().map_err(iox("receive hand shape"))? {
            send(
                Item::Shape(Box::new(*smp)),
                crate::topics::HAND_SHAPE,
                report,
            );
        }
        // The clay's settings as it applied them (`from_sequence` set): replay needs them.
        while let Some(smp) = settings.receive().map_err(iox("receive clay settings"))? {
            send(Item::Settings(*smp), crate::topics::CLAY_SETTINGS, report);
        }
        while let Some(smp) = pose.receive().map_err(iox("receive pose"))? {
            if want_frames {
                book.pose(smp.sequence, report);
            }
            send(Item::Pose(Box::new(*smp)), crate::topics::POSE, report);
        }
        if let Some(s) = &topology {
            while let Some(smp) = s.receive().map_err(iox("receive clay topology"))? {
                let item = Item::Topology(*smp.user_header(), smp.payload().to_vec());
                send(item, crate::topics::CLAY_TOPOLOGY, report);
            }
        }
        while let Some(smp) = surface.receive().map_err(iox("receive clay surface"))? {
            send(
                Item::Step(*smp.user_header()),
                crate::topics::CLAY_STEPS,
                report,
            );
            if clay {
                let item = Item::Surface(*smp.user_header(), smp.payload().to_vec());
                send(item, crate::topics::CLAY_SURFACE, report);
            }
        }
        if let Some(s) = &stats {
            while let Some(smp) = s.receive().map_err(iox("receive stats"))? {
                send(Item::Stats(*smp), crate::topics::STATS, report);
            }
        }
        if stop.load(Ordering::Relaxed) {
            return finish("stop request".into(), &mut book, report);
        }
        if rig_stopped && stop_requested.is_none() {
            stop_requested = Some(Instant::now());
            continue; // the next pass checks who still publishes
        }
        if let Some(t) = stop_requested {
            if !still_publishing {
                return finish("the rig stopped".into(), &mut book, report);
            }
            if t.elapsed() > DRAIN_AFTER_STOP {
                let why = format!(
                    "the rig stopped (its stages still publishing after {} s)",
                    DRAIN_AFTER_STOP.as_secs()
                );
                return finish(why, &mut book, report);
            }
        }
        if opts.duration.is_some_and(|d| started.elapsed() >= d) {
            return finish("duration".into(), &mut book, report);
        }
        if last_alive_check.elapsed() > Duration::from_millis(500) {
            last_alive_check = Instant::now();
            if opts
                .supervisor_pid
                .is_some_and(|p| !handclay_ipc_types::running::pid_alive(p))
            {
                return finish("the rig's supervisor is gone".into(), &mut book, report);
            }
        }
    }
}

/// The frame sets received lately, for the poses that follow them: a pose comes within a few
/// frames of its set (256 is 8 s at 30 Hz), and may be taken before its set is.
#[derive(Default)]
struct FrameBook {
    first: Option<u64>,
    last: Option<u64>,
    seen: std::collections::VecDeque<u64>,
    /// Poses newer than every set received so far: their sets may come next.
    pending: Vec<u64>,
}

impl FrameBook {
    fn frame(&mut self, sequence: u64, report: &mut RecordReport) {
        if let Some(l) = self.last {
            report.frames_missed += sequence.saturating_sub(l + 1);
        }
        self.last = Some(sequence);
        self.first.get_or_insert(sequence);
        if self.seen.len() == 256 {
            self.seen.pop_front();
        }
        self.seen.push_back(sequence);
    }

    fn pose(&mut self, sequence: u64, report: &mut RecordReport) {
        if self.seen.contains(&sequence) {
            return;
        }
        if self.first.is_none_or(|f| sequence < f) {
            report.poses_without_frames += 1;
            report.poses_before_frames += 1;
        } else if self.last.is_some_and(|l| sequence <= l) {
            report.poses_without_frames += 1;
        } else {
            self.pending.push(sequence);
        }
    }

    /// Poses whose set has come since, or has been passed (missed); at the end, all.
    fn settle(&mut self, report: &mut RecordReport, end: bool) {
        let (seen, last) = (&self.seen, self.last);
        self.pending.retain(|s| {
            if seen.contains(s) {
                false
            } else if end || last.is_some_and(|l| *s <= l) {
                report.poses_without_frames += 1;
                false
            } else {
                true
            }
        });
    }
}
