//! The clay process: every trusted pose moves the hand's tools (handclay-clay) from the last
//! trusted pose to this one, through whichever clay `[clay] kind` names; its surface goes out
//! after each step (`clay_publish`). On stop the clay is exported.

use crate::clay_publish::ClayPublisher;
use crate::config::RigConfig;
use crate::ports;
use crate::runtime::{event_loop, NodeContext, StatsPublisher};
use anyhow::{Context, Result};
use handclay_clay::export::Format;
use handclay_clay::guard::Contact;
use handclay_clay::guard::PoseIn;
use handclay_clay::journal::{apply_step, Hands, Journal, Step, KIND_FINGERS, KIND_PALM};
use handclay_geometry::hand::HandModel;
use handclay_ipc_types::running;
use handclay_ipc_types::{
    clay_tool, service, ClaySettingsMsg, ClaySurfaceHeader, HandPoseMsg, Stage,
};
use iceoryx2::port::update_connections::UpdateConnections;
use std::time::Duration;

pub fn run(cfg: &RigConfig, ctx: &NodeContext) -> Result<()> {
    // The rig's hand, changed by the shape each pose was fitted with (fit's online
    // calibration publishes its shapes; each step journals the one its tools were built with).
    let mut hands = Hands::new(HandModel::new(cfg.hand_spec()?));
    let (mut clay, mut contact) = cfg.new_clay()?;
    // The clay survives this process: a restarted clay resumes from the run's journal.
    let dir = running::run_dir(&ctx.run_id).join("clay");
    let (mut journal, resumed) = Journal::open(&dir, &mut clay, |c, s| {
        apply_step(&mut hands, c, s).map(|_| ())
    })?;
    if let Some(at) = resumed.snapshot_step {
        let line = format!(
            "clay resumed at step {}: snapshot of step {at} + {} journaled steps{}",
            journal.steps,
            resumed.replayed,
            if resumed.torn_tail {
                " (a torn last record dropped)"
            } else {
                ""
            }
        );
        tracing::info!("{line}");
        let log = dir.join("resumed.log");
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .with_context(|| format!("opening {}", log.display()))?;
        use std::io::Write;
        writeln!(f, "{line}").with_context(|| format!("writing {}", log.display()))?;
    }
    let node = ctx.node(Stage::Clay)?;
    let subscriber = ports::pose(&node, &ctx.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?;
    let pose_ready = ports::event(&node, &service::pose_ready(&ctx.run_id))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose listener: {e:?}"))?;
    let shapes_sub = ports::hand_shape(&node, &ctx.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("hand shape subscriber: {e:?}"))?;
    // The shapes fit has published, by version (0: the hand file's own).
    let mut shapes: Vec<(u32, [f64; 31])> = vec![(0, [0.0; 31])];
    let mut out = ClayPublisher::create(&node, &ctx.run_id, &clay)?;
    if let Some(last) = &resumed.last {
        // The killed clay may have made this step without sending it: said again, so that a
        // recording holds every step the clay made (a second copy of one is harmless).
        let now = ctx.clock.now_ns();
        out.step(&clay, step_header(last, journal.steps, 0, [now, now]), now)?;
    }
    let mut settings = Settings::open(&node, ctx, cfg, &mut contact, &dir)?;
    let mut stats = StatsPublisher::new(&node, ctx, Stage::Clay)?;
    let clock = ctx.clock.clone();
    // Contact sweeps from the last trusted pose to the next, guarded (handclay_clay::guard).
    let mut last_stats_ns = 0u64;

    event_loop(
        ctx,
        &node,
        &[&pose_ready],
        Duration::from_millis(100),
        |_wake| {
            // Shapes first: fit sends a shape before the first pose fitted with it.
            while let Some(m) = shapes_sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive hand shape: {e:?}"))?
            {
                if !shapes.iter().any(|(v, _)| *v == m.version) {
                    shapes.push((m.version, m.shape));
                }
            }
            settings.follow()?;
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
                let pin = pose_in(&p, shape_of(&shapes, p.shape_version));
                settings.before_pose(cfg, &mut contact, p.sequence, journal.steps)?;
                let step = match contact.next(&pin) {
                    Ok(s) => Some(s),
                    Err(why) => {
                        tracing::trace!(sequence = p.sequence, ?why, "no contact");
                        None
                    }
                };
                if let Some(step) = step {
                    let t0 = clock.now_ns();
                    // Written before it is applied: a kill between the two loses nothing.
                    journal.record(&step)?;
                    let moved = apply_step(&mut hands, &mut clay, &step)?;
                    let header = step_header(&step, journal.steps, moved, [t0, clock.now_ns()]);
                    out.step(&clay, header, t0)?;
                    journal.applied(&clay)?;
                    stats.stats.sent += 1;
                    stats.stats.last_step_ns = header.step_ns;
                    stats.stats.busy_ns += clock.now_ns() - t0;
                }
            } else {
                out.idle(&clay, now)?;
            }
            if now.saturating_sub(last_stats_ns) > 200_000_000 {
                // The topology went out once, with history: a subscriber that came later (a
                // recorder, a viewer) is handed it when the publisher next looks.
                out.update_connections();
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
        clay.export(format, path)?;
        tracing::info!("clay written to {}", path.display());
    }
    Ok(())
}

/// The tool and the wheel, as the config starts them and `handclay clay set` changes them.
/// The clay keeps publishing the current ones (history 1: a setter reads them before changing
/// one; the recorder keeps each, with the first pose stepped with it) and keeps them in its run
/// folder, so that a restarted clay goes on with them.
struct Settings {
    subscriber: iceoryx2::port::subscriber::Subscriber<
        iceoryx2::service::ipc::Service,
        ClaySettingsMsg,
        (),
    >,
    publisher:
        iceoryx2::port::publisher::Publisher<iceoryx2::service::ipc::Service, ClaySettingsMsg, ()>,
    current: ClaySettingsMsg,
    /// Received, applied at the next pose.
    pending: Option<ClaySettingsMsg>,
    file: std::path::PathBuf,
}

impl Settings {
    fn open(
        node: &iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
        ctx: &NodeContext,
        cfg: &RigConfig,
        contact: &mut Contact,
        dir: &std::path::Path,
    ) -> Result<Self> {
        let ports::ClaySettingsPorts {
            subscriber,
            publisher,
        } = ports::clay_settings_ports(node, &ctx.run_id)?;
        let file = dir.join("settings");
        // A clay before this one in the run left its last settings: "version tool deg/s seq".
        let kept = std::fs::read_to_string(&file).ok().and_then(|t| {
            let v: Vec<&str> = t.split_whitespace().collect();
            Some(ClaySettingsMsg {
                version: v.first()?.parse().ok()?,
                tool: v.get(1)?.parse().ok()?,
                applied: 1,
                wheel_deg_per_s: v.get(2)?.parse().ok()?,
                from_sequence: v.get(3)?.parse().ok()?,
            })
        });
        let config = ClaySettingsMsg {
            version: 1,
            tool: contact.kind as u32,
            applied: 1,
            wheel_deg_per_s: cfg.clay.wheel_deg_per_s,
            from_sequence: 0,
        };
        let mut s = Settings {
            subscriber,
            publisher,
            current: config,
            pending: None,
            file,
        };
        s.apply(cfg, contact, kept.unwrap_or(config), None)?;
        Ok(s)
    }

    /// Takes the newest settings received, if newer than the current ones, for the next pose;
    /// offers the current ones to setters that connected since.
    fn follow(&mut self) -> Result<()> {
        while let Some(m) = self
            .subscriber
            .receive()
            .map_err(|e| anyhow::anyhow!("receive clay settings: {e:?}"))?
        {
            let newest = self.pending.map_or(self.current.version, |p| p.version);
            let valid = (m.tool == clay_tool::FINGERS || m.tool == clay_tool::PALM)
                && m.wheel_deg_per_s.is_finite()
                && m.wheel_deg_per_s.abs() <= MAX_WHEEL_DEG_PER_S;
            if m.version > newest && !valid {
                // A setter that does not check: the clay keeps what it has, and says so.
                tracing::warn!(
                    "clay settings v{} refused: tool {}, wheel {}°/s (tools 0 or 1, wheel within ±{MAX_WHEEL_DEG_PER_S}°/s)",
                    m.version,
                    m.tool,
                    m.wheel_deg_per_s
                );
            } else if m.version > newest {
                self.pending = Some(*m);
            }
        }
        let _ = self.publisher.update_connections();
        Ok(())
    }

    /// Before pose `sequence` goes to the contact: applies what is pending from it on.
    fn before_pose(
        &mut self,
        cfg: &RigConfig,
        contact: &mut Contact,
        sequence: u64,
        step: u64,
    ) -> Result<()> {
        match self.pending.take() {
            Some(m) => self.apply(cfg, contact, m, Some((sequence, step))),
            None => Ok(()),
        }
    }

    fn apply(
        &mut self,
        cfg: &RigConfig,
        contact: &mut Contact,
        mut m: ClaySettingsMsg,
        at: Option<(u64, u64)>,
    ) -> Result<()> {
        let palm = m.tool == clay_tool::PALM;
        contact.kind = if palm { KIND_PALM } else { KIND_FINGERS };
        contact.wheel_deg = cfg.wheel_deg_per_step(m.wheel_deg_per_s);
        if let Some((sequence, _)) = at {
            m.from_sequence = sequence;
        }
        m.applied = 1;
        self.current = m;
        tracing::info!(
            "clay settings v{}: tool {}, wheel {}°/s, from pose {} (clay step {})",
            m.version,
            if palm { "palm" } else { "fingers" },
            m.wheel_deg_per_s,
            m.from_sequence,
            at.map_or(1, |(_, step)| step + 1)
        );
        std::fs::write(
            &self.file,
            format!(
                "{} {} {} {}\n",
                m.version, m.tool, m.wheel_deg_per_s, m.from_sequence
            ),
        )
        .with_context(|| format!("writing {}", self.file.display()))?;
        self.publisher
            .send_copy(m)
            .map_err(|e| anyhow::anyhow!("send clay settings: {e:?}"))?;
        Ok(())
    }
}

/// The header of a step (the surface's own fields are `ClayPublisher`'s): the two poses it
/// swept between, its tool and wheel, the journal's step count, when it started and ended.
fn step_header(s: &Step, steps: u64, moved: usize, [t0, done]: [u64; 2]) -> ClaySurfaceHeader {
    ClaySurfaceHeader {
        sequence: s.sequence[1],
        capture_ns: s.capture_ns,
        pose_received_ns: t0,
        step_done_ns: done,
        step_ns: done - t0,
        moved: moved.min(u32::MAX as usize) as u32,
        step: steps.min(u32::MAX as u64) as u32,
        tool: s.kind as u32,
        wheel_deg: s.wheel_deg,
        prev_sequence: s.sequence[0],
        ..ClaySurfaceHeader::default()
    }
}

/// A pose as the clay's contact guard takes it, with the hand shape it was fitted with: the
/// clay stage, replay and snapshot alike.
pub fn pose_in(p: &HandPoseMsg, shape: [f64; 31]) -> PoseIn {
    PoseIn {
        trusted: p.is_tracking() && p.dof.iter().all(|v| v.is_finite()),
        dof: p.dof,
        keypoints: p.keypoints,
        observed: p.observed,
        capture_ns: p.capture_ns,
        shape,
        sequence: p.sequence,
    }
}

/// The fastest wheel the clay takes (the config's bound too).
pub const MAX_WHEEL_DEG_PER_S: f64 = 720.0;

/// The shape of `version` among those received; a version not seen (a clay started after it
/// was published and before the history's newer one) takes the newest known.
pub fn shape_of(shapes: &[(u32, [f64; 31])], version: u32) -> [f64; 31] {
    shapes
        .iter()
        .find(|(v, _)| *v == version)
        .or_else(|| shapes.iter().max_by_key(|(v, _)| *v))
        .map(|(_, s)| *s)
        .unwrap_or([0.0; 31])
}
