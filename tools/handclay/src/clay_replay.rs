//! The clay of a recording stepped again, as the live clay stepped it. The live clay steps the
//! newest pose of each wake (it skips some under load) and names in each recorded surface the
//! two poses the step swept between, its tool and its wheel: stepped between the same two
//! poses, the same way, the clay must come out identical, vertex for vertex. A recording
//! without surfaces, or one that starts after the clay's first step (a recorder attached
//! late), is stepped by the contact guard over every pose, as the clay process would, and not
//! compared.

use anyhow::{Context, Result};
use handclay_clay::guard::{Contact, PoseIn};
use handclay_clay::journal::{apply_step, Hands, KIND_FINGERS, KIND_PALM};
use handclay_clay::Workpiece;
use handclay_geometry::hand::HandModel;
use handclay_ipc_types::{
    clay_tool, ClaySettingsMsg, ClaySurfaceHeader, HandPoseMsg, Vertex, CLAY_TRIANGLE_SOUP,
};
use handclay_recorder::native;
use handclay_recorder::reader::Recording;
use handclay_recorder::topics;
use handclay_rig_node::clay::pose_in;
use handclay_rig_node::clay_publish::{surface_vertices, PREVIEW_EVERY_NS, TOPOLOGY_VERSION};
use handclay_rig_node::config::RigConfig;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

#[derive(Debug, Default, Serialize)]
pub struct ClayReplayReport {
    /// Steps applied to the replayed clay.
    pub steps: usize,
    /// The replay followed the live clay's recorded steps and compared each surface.
    pub compared: bool,
    /// Why not, when not compared.
    pub not_compared: Option<String>,
    /// Live clay steps the replayed clay matched bit for bit, and those it did not.
    pub identical: usize,
    pub different: usize,
    /// Largest distance of a replayed vertex from its recorded one (mm; where the surfaces
    /// are recorded — the steps alone carry a hash of each).
    pub max_difference_mm: f64,
    /// Recorded steps whose starting pose is not in the recording (the comparison stops).
    pub unreplayable: usize,
}

/// A replayed clay step: its surface and its header (the tool, the wheel, the two poses).
pub struct Stepped {
    pub vertices: Vec<Vertex>,
    pub header: ClaySurfaceHeader,
}

pub struct ClayReplay {
    pub clay: Workpiece,
    /// When the volume clay's surface was last handed out (the guard-driven replay).
    preview_ns: Option<u64>,
    hands: Hands,
    contact: Contact,
    cfg: RigConfig,
    /// The tool and wheel as the live clay applied them, each from its first pose on (for the
    /// guard-driven replay).
    settings: Vec<ClaySettingsMsg>,
    /// The live clay's recorded steps by the pose that drove them.
    live: Option<HashMap<u64, ClaySurfaceHeader>>,
    /// Recorded surfaces (their message index) by the pose that drove them.
    surfaces: HashMap<u64, usize>,
    /// Replayed poses the live clay may yet sweep from (pruned as the steps pass them).
    poses: BTreeMap<u64, PoseIn>,
    pub report: ClayReplayReport,
}

impl ClayReplay {
    /// None when the recording's rig had no clay.
    pub fn new(rec: &Recording, cfg: &RigConfig, model: &HandModel) -> Result<Option<Self>> {
        if !cfg.clay.enabled {
            return Ok(None);
        }
        let (clay, contact) = cfg.new_clay()?;
        let mut settings: Vec<ClaySettingsMsg> = Vec::new();
        if let Some(c) = rec.channel_of(topics::CLAY_SETTINGS) {
            native::check_schema(&c.schema_name, &native::clay_settings())
                .context(topics::CLAY_SETTINGS)?;
            for m in rec.topic(topics::CLAY_SETTINGS) {
                let m: ClaySettingsMsg = native::read(&m.data, "recorded clay settings")?;
                // The clay's own (applied), not what a setter asked for.
                if m.applied == 1 {
                    settings.push(m);
                }
            }
        }
        settings.sort_by_key(|m| (m.from_sequence, m.version));
        let mut report = ClayReplayReport::default();
        // The live clay's steps: their headers (recorded with the poses), or the surfaces'
        // (a recording with the clay's topics but before the steps channel).
        let (topic, layout) = match rec.channel_of(topics::CLAY_STEPS) {
            Some(_) => (topics::CLAY_STEPS, native::clay_step()),
            None => (topics::CLAY_SURFACE, native::clay_surface()),
        };
        let mut surfaces = HashMap::new();
        if let Some(c) = rec.channel_of(topics::CLAY_SURFACE) {
            native::check_schema(&c.schema_name, &native::clay_surface())
                .context(topics::CLAY_SURFACE)?;
            for (i, m) in rec.messages.iter().enumerate() {
                if rec.channels.get(&m.channel).map(|c| c.topic.as_str())
                    == Some(topics::CLAY_SURFACE)
                {
                    let (h, _) =
                        native::split::<ClaySurfaceHeader>(&m.data, "recorded clay surface")?;
                    surfaces.insert(h.sequence, i);
                }
            }
        }
        let live = match rec.channel_of(topic) {
            None => {
                report.not_compared = Some("the recording has no clay steps".into());
                None
            }
            Some(c) => {
                native::check_schema(&c.schema_name, &layout).context(topic)?;
                let mut by_pose = HashMap::new();
                let mut first_step = None;
                for m in rec.topic(topic) {
                    let (h, _) = native::split::<ClaySurfaceHeader>(&m.data, "recorded clay step")?;
                    first_step = Some(first_step.map_or(h.step, |f: u32| f.min(h.step)));
                    by_pose.insert(h.sequence, h);
                }
                match first_step {
                    Some(f) if f > 1 => {
                        report.not_compared = Some(format!(
                            "the recording starts at the clay's step {f} (a recorder attached later)"
                        ));
                        None
                    }
                    _ => Some(by_pose),
                }
            }
        };
        report.compared = live.is_some();
        Ok(Some(ClayReplay {
            clay,
            preview_ns: None,
            hands: Hands::new(model.clone()),
            contact,
            cfg: cfg.clone(),
            settings,
            live,
            surfaces,
            poses: BTreeMap::new(),
            report,
        }))
    }

    /// Steps the clay with a (replayed) pose as the live clay did, comparing the surface with
    /// the one recorded for that pose (`rec`: the recording `new` was given).
    pub fn pose(
        &mut self,
        msg: &HandPoseMsg,
        shape: [f64; 31],
        rec: &Recording,
    ) -> Result<Option<Stepped>> {
        let pin = pose_in(msg, shape);
        let Some(live) = &self.live else {
            return self.guarded(pin);
        };
        self.poses.insert(pin.sequence, pin);
        let Some(&h) = live.get(&pin.sequence) else {
            return Ok(None);
        };
        let Some(from) = self.poses.get(&h.prev_sequence).copied() else {
            // The pose it swept from is not in the file: the clay cannot follow from here on.
            self.report.unreplayable += 1;
            self.report.compared = false;
            self.report.not_compared = Some(format!(
                "pose {} (the start of the live clay's step {}) is not in the recording",
                h.prev_sequence, h.step
            ));
            self.live = None;
            self.contact.kind = kind_of(h.tool);
            self.contact.wheel_deg = h.wheel_deg;
            return self.guarded(pin);
        };
        // The same guard the live clay ran, between the same two poses.
        let mut contact = Contact::with_kind(kind_of(h.tool), h.wheel_deg);
        let _ = contact.next(&from);
        let step = contact.next(&pin).map_err(|why| {
            anyhow::anyhow!(
                "the live clay stepped from pose {} to {}, which the replayed poses do not allow ({why:?})",
                h.prev_sequence,
                pin.sequence
            )
        })?;
        let moved = apply_step(&mut self.hands, &mut self.clay, &step)?;
        self.report.steps += 1;
        self.poses = self.poses.split_off(&pin.sequence);
        let recorded = match self.surfaces.get(&pin.sequence) {
            Some(&index) => Some(
                native::split::<ClaySurfaceHeader>(
                    &rec.messages[index].data,
                    "recorded clay surface",
                )?
                .1,
            ),
            None => None,
        };
        // The volume clay's surface where the live one sent its own (a preview), as its
        // header says (the surfaces themselves are recorded only when asked for).
        let vertices = self.vertices(h.vertices > 0);
        let mut same =
            self.fingerprint(&vertices) == h.surface_fnv && vertices.len() == h.vertices as usize;
        if let Some(recorded) = recorded {
            same &= recorded.len() == vertices.len() * 12;
            for (v, r) in vertices.iter().zip(recorded.chunks_exact(12)) {
                let f = |o: usize| f32::from_le_bytes(r[o..o + 4].try_into().unwrap());
                let (x, y, z) = (f(0), f(4), f(8));
                let d = ((x - v.x).powi(2) + (y - v.y).powi(2) + (z - v.z).powi(2)).sqrt() as f64;
                if d != 0.0 || (x, y, z) != (v.x, v.y, v.z) {
                    same = false;
                    let d = if d.is_nan() { f64::INFINITY } else { d };
                    self.report.max_difference_mm = self.report.max_difference_mm.max(d);
                }
            }
        }
        if same {
            self.report.identical += 1;
        } else {
            self.report.different += 1;
        }
        Ok(Some(self.stepped(
            moved,
            vertices,
            &pin,
            (h.tool, h.wheel_deg),
            h.prev_sequence,
        )))
    }

    /// As the clay process steps, for a recording that cannot say which poses it stepped.
    fn guarded(&mut self, pin: PoseIn) -> Result<Option<Stepped>> {
        if let Some(m) = self
            .settings
            .iter()
            .rev()
            .find(|m| m.from_sequence <= pin.sequence)
        {
            self.contact.kind = kind_of(m.tool);
            self.contact.wheel_deg = self.cfg.wheel_deg_per_step(m.wheel_deg_per_s);
        }
        let Ok(step) = self.contact.next(&pin) else {
            return Ok(None);
        };
        let moved = apply_step(&mut self.hands, &mut self.clay, &step)?;
        self.report.steps += 1;
        // The volume clay's surface as often as the live clay would send it.
        let due = self
            .preview_ns
            .is_none_or(|t| pin.capture_ns.saturating_sub(t) >= PREVIEW_EVERY_NS);
        if due {
            self.preview_ns = Some(pin.capture_ns);
        }
        let vertices = self.vertices(due);
        let how = (self.contact.kind as u32, self.contact.wheel_deg);
        let from = self.contact.swept_from;
        Ok(Some(self.stepped(moved, vertices, &pin, how, from)))
    }

    /// The clay's surface as the live clay sends it (`preview`: the volume clay's).
    fn vertices(&self, preview: bool) -> Vec<Vertex> {
        surface_vertices(&self.clay, preview)
    }

    /// What the live clay's header carries for this surface.
    fn fingerprint(&self, vertices: &[Vertex]) -> u64 {
        match &self.clay {
            Workpiece::Surface(_) => handclay_ipc_types::vertices_fnv(vertices),
            Workpiece::Volume(c) => c.fingerprint(),
        }
    }

    fn stepped(
        &self,
        moved: usize,
        vertices: Vec<Vertex>,
        pin: &PoseIn,
        (tool, wheel_deg): (u32, f64),
        prev_sequence: u64,
    ) -> Stepped {
        let header = ClaySurfaceHeader {
            sequence: pin.sequence,
            capture_ns: pin.capture_ns,
            topology_version: match self.clay {
                Workpiece::Surface(_) => TOPOLOGY_VERSION,
                Workpiece::Volume(_) => CLAY_TRIANGLE_SOUP,
            },
            vertices: vertices.len() as u32,
            moved: moved as u32,
            step: self.report.steps as u32,
            tool,
            wheel_deg,
            prev_sequence,
            surface_fnv: self.fingerprint(&vertices),
            ..ClaySurfaceHeader::default()
        };
        Stepped { vertices, header }
    }
}

fn kind_of(tool: u32) -> u8 {
    if tool == clay_tool::PALM {
        KIND_PALM
    } else {
        KIND_FINGERS
    }
}
