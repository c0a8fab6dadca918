//! The rig's config file (TOML, every key optional, unknown keys rejected). The embedded default
//! is config/rig/default.toml. [`RigConfig::load`] checks everything a process would trip over
//! later — rig file, camera count, folders, CPUs, clay config, export format — so the supervisor
//! reports config errors with file, key and expectation before it starts anything.
//!
//! The supervisor hands its children the *resolved* config (paths made absolute) as a file, so
//! every process reads the same settings.

use handclay_capture::camera::settings::{SegmentSection, V4lSection};
use handclay_config::hand::HandSpec;
use handclay_config::rig::RigFile;
use handclay_config::{parse_toml, read_text, ConfigError};
use handclay_geometry::camera::{rig_cameras, Camera};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const DEFAULT_TOML: &str = include_str!("../../../config/rig/default.toml");
pub const DEFAULT_ORIGIN: &str = "embedded:rig/default.toml";

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    #[serde(default)]
    pub rig: RigSection,
    #[serde(default)]
    pub capture: CaptureSection,
    #[serde(default)]
    pub carve: CarveSection,
    #[serde(default)]
    pub fit: FitSection,
    #[serde(default)]
    pub clay: ClaySection,
    #[serde(default)]
    pub supervisor: SupervisorSection,
    #[serde(default)]
    pub record: RecordSection,
    #[serde(default)]
    pub view: ViewSection,
}

/// A recorder started with the group (`handclay record`); off unless `out` is given.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSection {
    /// The MCAP file; `{run}` is replaced by the run id (an existing file is never overwritten).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    /// Topic groups, as `handclay record --topics`.
    pub topics: String,
}

impl Default for RecordSection {
    fn default() -> Self {
        RecordSection {
            out: None,
            topics: "default".into(),
        }
    }
}

/// The live view started with the group (`handclay view`): Foxglove's WebSocket on 127.0.0.1.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ViewSection {
    pub enabled: bool,
    pub port: u16,
}

impl Default for ViewSection {
    fn default() -> Self {
        ViewSection {
            enabled: false,
            port: 8765,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RigSection {
    /// A shipped rig name or a rig file.
    pub cameras: String,
    pub level: u8,
    pub unknown_outside: bool,
    /// The user's hand file (`handclay hand calibrate` writes one); default: the shipped adult
    /// hand. Every stage that builds a hand builds this one (fit, its search worker, carve's
    /// forearm cut, the clay's tools, and the simulator unless `capture.sim_hand` says).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand: Option<PathBuf>,
}

impl Default for RigSection {
    fn default() -> Self {
        RigSection {
            cameras: "thesis4".into(),
            level: 8,
            unknown_outside: false,
            hand: None,
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    Sim,
    Png,
    /// V4L2 cameras (`[capture.v4l]`), segmented (`[capture.segment]`).
    V4l,
    /// Folders of colour camera images (`folder`), segmented (`[capture.segment]`).
    Images,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum RestartWhen {
    /// Restart after a non-zero exit or a signal (not after a clean exit).
    OnFailure,
    /// Restart after any exit that the supervisor did not ask for.
    Always,
    Never,
}

/// Per-process restart policy (dora-style): when, how often, and how long to wait first.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RestartPolicy {
    pub when: RestartWhen,
    /// Restarts allowed over the run; one more failure stops the rig.
    pub max_restarts: u32,
    /// Wait before the first restart, doubled for each further one (capped at 8×).
    pub backoff_ms: u64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy {
            when: RestartWhen::OnFailure,
            max_restarts: 5,
            backoff_ms: 100,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureSection {
    pub source: SourceKind,
    /// `source = "png"`: one sub-folder of silhouettes per camera; `source = "images"`: one
    /// sub-folder of colour images per camera, or what `handclay sim --images` writes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub folder: Option<PathBuf>,
    /// Frame sets per second; 0 = unthrottled (paced by carve taking the last one).
    pub rate_hz: f64,
    pub motion_step_deg: f64,
    pub motion_step_mm: f64,
    /// The source's frames per second of real time: the hand moves at the same speed whatever
    /// `rate_hz` is (a faster capture repeats frames, a slower one skips them).
    pub playback_fps: f64,
    /// `source = "sim"`: every `dropout_period` frames of the motion the hand vanishes for
    /// `dropout_frames` (losses to recover from); 0 = never. Default: 12 of every 150 (0.4 s
    /// every 5 s at 30 frames a second).
    pub dropout_period: usize,
    pub dropout_frames: usize,
    /// `source = "sim"`: render a forearm with the hand, bent this much at the wrist
    /// (degrees, |bend| ≤ 60), as a real camera sees the arm; unset: the hand alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forearm_bend_deg: Option<f64>,
    /// `source = "sim"`: the hand in front of the simulated cameras (a hand file), when it is
    /// not the rig's own (`rig.hand`): another person, for the online calibration to learn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sim_hand: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    pub restart: RestartPolicy,
    /// `source = "v4l"`: the cameras' devices, format, rate, exposure, grouping, unplug policy.
    pub v4l: V4lSection,
    /// `source = "v4l"` and `"images"`: background model or chroma key, and clean-up.
    pub segment: SegmentSection,
}

impl Default for CaptureSection {
    fn default() -> Self {
        CaptureSection {
            source: SourceKind::Sim,
            folder: None,
            rate_hz: 30.0,
            motion_step_deg: 3.0,
            motion_step_mm: 4.0,
            playback_fps: 30.0,
            dropout_period: 150,
            dropout_frames: 12,
            forearm_bend_deg: None,
            sim_hand: None,
            cpu: None,
            restart: RestartPolicy::default(),
            v4l: V4lSection::default(),
            segment: SegmentSection::default(),
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CarveSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    pub restart: RestartPolicy,
    /// Unthrottled rigs: ask capture for each frame set just in time for fit (a delay learned
    /// from the queue), so frames do not wait for fit; off, as soon as fit takes one.
    pub just_in_time: bool,
    /// Cut a seen forearm off at the wrist before fitting (only frames whose silhouettes reach
    /// an image border are touched; see rig-node's forearm.rs).
    pub forearm_cut: bool,
}

impl Default for CarveSection {
    fn default() -> Self {
        CarveSection {
            cpu: None,
            restart: RestartPolicy::default(),
            just_in_time: true,
            forearm_cut: true,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FitSection {
    pub method: String,
    /// Carve sends each frame's silhouettes (their boxes) to fit, which the default method
    /// (`lm`) fits; off, fit has the octree only and `lm` falls back to the voxel fit.
    pub silhouettes: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    pub restart: RestartPolicy,
    /// Refine the hand's shape from the frames followed (`handclay_fit::shape::online`),
    /// publishing it on the hand-shape service; off, the hand file's hand is kept. Either
    /// way a pose the hand model does not fit is not trusted (`model_mismatch`).
    pub calibrate_hand: bool,
}

impl Default for FitSection {
    fn default() -> Self {
        FitSection {
            method: "lm".into(),
            silhouettes: true,
            cpu: None,
            restart: RestartPolicy::default(),
            calibrate_hand: true,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ClaySection {
    pub enabled: bool,
    /// A clay config file; default: the embedded config/clay/default.toml.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub config: Option<PathBuf>,
    /// Where the clay sits (mm, world frame), instead of its config's `lattice.centre`: the
    /// rig's default puts it where the scripted motion presses, pinches and strokes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre: Option<[f64; 3]>,
    /// Where the clay is written when the rig stops (.obj, .ply or .stl); none = not written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub export: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    pub restart: RestartPolicy,
    /// What of the hand works the clay: the finger tools (fingertip spheres and finger
    /// capsules) or the palm as a spatula (thesis §6.4.3).
    pub tool: ClayTool,
    /// The potter's wheel (thesis §6.4.2): degrees per second, counter-clockwise seen from
    /// above, about the vertical axis through the clay's centre; 0 = off. The clay turns by
    /// `wheel_deg_per_s / capture.rate_hz` at each step (one per followed frame), so that a
    /// journal or a recording replays it exactly.
    pub wheel_deg_per_s: f64,
    /// Which clay: "surface" (the thesis's Catmull–Clark surface under direct FFD) or
    /// "volume" (a signed distance grid that cannot fold and keeps its volume; its `[sdf]`
    /// in the clay config). Viewers get the volume clay's surface at most 5 times a second,
    /// at half its grid's resolution; the export at `clay.export` is the full surface.
    pub kind: handclay_clay::ClayKind,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ClayTool {
    #[default]
    Fingers,
    Palm,
}

impl Default for ClaySection {
    fn default() -> Self {
        ClaySection {
            enabled: true,
            config: None,
            centre: None,
            export: None,
            cpu: None,
            restart: RestartPolicy::default(),
            tool: ClayTool::Fingers,
            wheel_deg_per_s: 0.0,
            kind: handclay_clay::ClayKind::Surface,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSection {
    /// After the stop request, how long processes get to finish before SIGTERM…
    pub grace_ms: u64,
    /// …and after SIGTERM before SIGKILL.
    pub term_ms: u64,
    /// Live status line period.
    pub status_ms: u64,
    /// A stage that sends no heartbeat (its stats, at least every ~0.3 s while its loop runs)
    /// for this long is taken for hung (stopped, deadlocked, spinning in a step): it is killed
    /// and restarted by its policy. 0 = never. Before its first heartbeat a process gets five
    /// times as long (start-up: models, journal replay).
    pub hang_ms: u64,
    /// The order the stages are started in (every stage once; a disabled clay is skipped), and
    /// the pause between two starts. Any order works: frames nobody takes yet are dropped.
    pub start_order: Vec<String>,
    pub start_stagger_ms: u64,
}

impl Default for SupervisorSection {
    fn default() -> Self {
        SupervisorSection {
            grace_ms: 3000,
            term_ms: 1000,
            status_ms: 1000,
            hang_ms: 2000,
            // Consumers first, so that the first frames find their subscribers.
            start_order: ["clay", "fit", "carve", "capture"]
                .map(String::from)
                .to_vec(),
            start_stagger_ms: 0,
        }
    }
}

/// Levels the rig accepts (the carver goes to 10, but level 10's grids do not fit the budget).
pub const LEVELS: std::ops::RangeInclusive<u8> = 4..=9;

impl RigConfig {
    pub fn embedded_default() -> Self {
        Self::parse(DEFAULT_TOML, DEFAULT_ORIGIN, None).expect("the embedded rig config is valid")
    }

    /// Reads, resolves relative paths against the file's folder, and validates.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(
            &read_text(path)?,
            &path.display().to_string(),
            path.parent(),
        )
    }

    /// `base`: folder relative paths are taken from (None: the working directory).
    pub fn parse(text: &str, origin: &str, base: Option<&Path>) -> Result<Self, ConfigError> {
        let mut c: RigConfig = parse_toml(text, origin)?;
        c.resolve_paths(base);
        c.validate(origin)?;
        Ok(c)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the rig config serialises")
    }

    fn resolve_paths(&mut self, base: Option<&Path>) {
        let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        let base = match base {
            Some(b) if b.as_os_str().is_empty() => cwd.clone(),
            Some(b) if b.is_relative() => cwd.join(b),
            Some(b) => b.to_path_buf(),
            None => cwd,
        };
        let abs = |p: &mut Option<PathBuf>| {
            if let Some(q) = p {
                if q.is_relative() {
                    *q = base.join(&*q);
                }
            }
        };
        abs(&mut self.capture.folder);
        abs(&mut self.rig.hand);
        abs(&mut self.capture.sim_hand);
        abs(&mut self.capture.segment.background);
        abs(&mut self.clay.config);
        abs(&mut self.clay.export);
        abs(&mut self.record.out);
        // A rig given as a relative file path (not a shipped name).
        if handclay_config::embedded::rig(&self.rig.cameras).is_none() {
            let p = Path::new(&self.rig.cameras);
            if p.is_relative() {
                self.rig.cameras = base.join(p).display().to_string();
            }
        }
    }

    /// How the rig carves (carve's and a replay's carvers).
    pub fn carve_config(&self) -> handclay_carve::CarveConfig {
        handclay_carve::CarveConfig {
            level: self.rig.level,
            unknown_outside: self.rig.unknown_outside,
            ..handclay_carve::CarveConfig::default()
        }
    }

    /// The rig's hand file (`rig.hand`, or the shipped adult hand).
    pub fn hand_spec(&self) -> Result<HandSpec, ConfigError> {
        match &self.rig.hand {
            Some(p) => HandSpec::load(p),
            None => Ok(HandSpec::default_adult()),
        }
    }

    /// The hand in front of the simulated cameras (`capture.sim_hand`, or the rig's hand).
    pub fn sim_hand_spec(&self) -> Result<HandSpec, ConfigError> {
        match &self.capture.sim_hand {
            Some(p) => HandSpec::load(p),
            None => self.hand_spec(),
        }
    }

    /// The rig's cameras (the rig was checked by `load`).
    pub fn cameras(&self) -> Result<Vec<Camera>, ConfigError> {
        let rig = RigFile::load_or_named(&self.rig.cameras)?;
        rig_cameras(&rig).map_err(|(i, e)| {
            ConfigError::invalid(&self.rig.cameras, format!("camera[{i}]"), e.to_string())
        })
    }

    /// The clay the rig sculpts — its config, its wheel — and the contact guard that turns poses
    /// into its steps with the rig's tool: one place for the clay stage, replay and snapshot.
    pub fn new_clay(
        &self,
    ) -> Result<(handclay_clay::Workpiece, handclay_clay::guard::Contact), ConfigError> {
        let clay = handclay_clay::Workpiece::new(self.clay.kind, self.clay_config()?)
            .map_err(|e| ConfigError::invalid("[clay]", "clay.config", e.to_string()))?;
        let kind = match self.clay.tool {
            ClayTool::Fingers => handclay_clay::journal::KIND_FINGERS,
            ClayTool::Palm => handclay_clay::journal::KIND_PALM,
        };
        let wheel = self.wheel_deg_per_step(self.clay.wheel_deg_per_s);
        Ok((clay, handclay_clay::guard::Contact::with_kind(kind, wheel)))
    }

    /// The wheel's turn per step for a rate in degrees a second: one step per frame set of
    /// `capture.rate_hz` (unthrottled, 0: no turn — a step has no duration of its own).
    pub fn wheel_deg_per_step(&self, deg_per_s: f64) -> f64 {
        if self.capture.rate_hz > 0.0 {
            deg_per_s / self.capture.rate_hz
        } else {
            0.0
        }
    }

    /// The clay's config: its file (or the embedded default) with the rig's `centre`.
    pub fn clay_config(&self) -> Result<handclay_clay::ClayConfig, ConfigError> {
        let mut c = match &self.clay.config {
            Some(p) => handclay_clay::ClayConfig::load(p)?,
            None => handclay_clay::ClayConfig::default(),
        };
        if let Some(centre) = self.clay.centre {
            c.lattice.centre = centre;
        }
        Ok(c)
    }

    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, msg: String| Err(ConfigError::invalid(origin, key, msg));
        if !LEVELS.contains(&self.rig.level) {
            return bad("rig.level", format!("{}: expected 4..=9", self.rig.level));
        }
        let cams = self
            .cameras()
            .map_err(|e| ConfigError::invalid(origin, "rig.cameras", format!("{e}")))?;
        if cams.len() > handclay_ipc_types::MAX_CAMERAS {
            return bad(
                "rig.cameras",
                format!(
                    "{} cameras: expected at most {}",
                    cams.len(),
                    handclay_ipc_types::MAX_CAMERAS
                ),
            );
        }
        let (w, h) = (cams[0].width, cams[0].height);
        if let Some(c) = cams.iter().find(|c| (c.width, c.height) != (w, h)) {
            return bad(
                "rig.cameras",
                format!(
                    "camera '{}' is {}x{}, camera '{}' {w}x{h}: a frame set needs one image size",
                    c.name, c.width, c.height, cams[0].name
                ),
            );
        }
        let cap = &self.capture;
        if !(cap.rate_hz.is_finite() && (0.0..=10_000.0).contains(&cap.rate_hz)) {
            return bad(
                "capture.rate_hz",
                format!("{}: expected 0 (unthrottled) to 10000", cap.rate_hz),
            );
        }
        for (key, v) in [
            ("capture.motion_step_deg", cap.motion_step_deg),
            ("capture.motion_step_mm", cap.motion_step_mm),
            ("capture.playback_fps", cap.playback_fps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, format!("{v}: expected a positive number"));
            }
        }
        if let Some(b) = cap.forearm_bend_deg {
            if !(b.is_finite() && b.abs() <= 60.0) {
                return bad(
                    "capture.forearm_bend_deg",
                    format!("{b}: expected degrees within -60..=60"),
                );
            }
        }
        if cap.dropout_period > 0 && cap.dropout_frames >= cap.dropout_period {
            return bad(
                "capture.dropout_frames",
                format!(
                    "{}: must be less than dropout_period ({}), or the hand is never in sight",
                    cap.dropout_frames, cap.dropout_period
                ),
            );
        }
        match (cap.source, &cap.folder) {
            (SourceKind::Png, None) => {
                return bad(
                    "capture.folder",
                    "missing: source = \"png\" needs a folder with one sub-folder per camera"
                        .into(),
                )
            }
            (SourceKind::Png, Some(dir)) => {
                if !dir.is_dir() {
                    return bad(
                        "capture.folder",
                        format!("{}: no such folder", dir.display()),
                    );
                }
                // Every file's header too: a wrong size or format is refused before the start.
                handclay_capture::PngFolderSource::open(dir, &cams)
                    .map_err(|e| ConfigError::invalid(origin, "capture.folder", e.to_string()))?;
            }
            (SourceKind::Images, None) => {
                return bad(
                    "capture.folder",
                    "missing: source = \"images\" needs a folder of colour camera images (a sub-folder per camera, or `handclay sim --images` output)".into(),
                )
            }
            (SourceKind::Images, Some(dir)) => {
                if !dir.is_dir() {
                    return bad(
                        "capture.folder",
                        format!("{}: no such folder", dir.display()),
                    );
                }
                handclay_capture::camera::images::ImageFolderSource::open(dir, &cams)
                    .map_err(|e| ConfigError::invalid(origin, "capture.folder", e.to_string()))?;
            }
            _ => {}
        }
        // Colour sources: the segmentation, and for cameras every device (probed).
        let key_error = |e: handclay_capture::camera::settings::KeyError| {
            ConfigError::invalid(origin, e.key, e.msg)
        };
        match cap.source {
            SourceKind::V4l => {
                cap.segment.validate("v4l", &cams).map_err(key_error)?;
                cap.v4l
                    .validate(&cams, self.supervisor.hang_ms)
                    .map_err(key_error)?;
            }
            SourceKind::Images => cap.segment.validate("images", &cams).map_err(key_error)?,
            SourceKind::Sim | SourceKind::Png => {}
        }
        self.hand_spec()
            .map_err(|e| ConfigError::invalid(origin, "rig.hand", e.to_string()))?;
        self.sim_hand_spec()
            .map_err(|e| ConfigError::invalid(origin, "capture.sim_hand", e.to_string()))?;
        if handclay_fit::Method::parse(&self.fit.method).is_none() {
            return bad(
                "fit.method",
                format!(
                    "'{}': expected lm, lm-voxels, lm-voxels-fine, thesis or thesis-fine",
                    self.fit.method
                ),
            );
        }
        let clay_config = match &self.clay.config {
            Some(p) => handclay_clay::ClayConfig::load(p)
                .map_err(|e| ConfigError::invalid(origin, "clay.config", e.to_string()))?,
            None => handclay_clay::ClayConfig::default(),
        };
        if self.clay.kind == handclay_clay::ClayKind::Volume {
            if clay_config.lattice.shape != handclay_clay::config::LatticeShape::Cube {
                return bad(
                    "clay.kind",
                    "\"volume\" starts from a cube: the clay config's lattice.shape must be \"cube\""
                        .into(),
                );
            }
            clay_config
                .sdf
                .validate()
                .map_err(|e| ConfigError::invalid(origin, "clay.config", e))?;
        }
        if let Some(c) = self
            .clay
            .centre
            .filter(|c| !c.iter().all(|v| v.is_finite()))
        {
            return bad(
                "clay.centre",
                format!("{c:?}: expected three finite numbers (mm)"),
            );
        }
        if !(self.clay.wheel_deg_per_s.is_finite() && self.clay.wheel_deg_per_s.abs() <= 720.0) {
            return bad(
                "clay.wheel_deg_per_s",
                format!(
                    "{}: expected degrees per second within ±720",
                    self.clay.wheel_deg_per_s
                ),
            );
        }
        if let Some(p) = &self.clay.export {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if handclay_clay::export::Format::parse(ext).is_none() {
                return bad(
                    "clay.export",
                    format!("{}: expected a .obj, .ply or .stl file", p.display()),
                );
            }
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                if !dir.is_dir() {
                    return bad("clay.export", format!("{}: no such folder", dir.display()));
                }
            }
        }
        // Times are held to an hour (and backoffs to ten minutes): a supervisor adds them to
        // clocks and doubles the backoff, which must not overflow.
        let s = &self.supervisor;
        for (key, ms, max) in [
            ("supervisor.grace_ms", s.grace_ms, 3_600_000),
            ("supervisor.term_ms", s.term_ms, 3_600_000),
            ("supervisor.status_ms", s.status_ms, 3_600_000),
            ("supervisor.hang_ms", s.hang_ms, 3_600_000),
            ("supervisor.start_stagger_ms", s.start_stagger_ms, 60_000),
            (
                "capture.restart.backoff_ms",
                self.capture.restart.backoff_ms,
                600_000,
            ),
            (
                "carve.restart.backoff_ms",
                self.carve.restart.backoff_ms,
                600_000,
            ),
            (
                "fit.restart.backoff_ms",
                self.fit.restart.backoff_ms,
                600_000,
            ),
            (
                "clay.restart.backoff_ms",
                self.clay.restart.backoff_ms,
                600_000,
            ),
        ] {
            if ms > max {
                return bad(key, format!("{ms}: expected at most {max} ms"));
            }
        }
        let order = &self.supervisor.start_order;
        if let Some(s) = order
            .iter()
            .find(|s| !["capture", "carve", "fit", "clay"].contains(&s.as_str()))
        {
            return bad(
                "supervisor.start_order",
                format!("'{s}': expected capture, carve, fit or clay"),
            );
        }
        for name in ["capture", "carve", "fit", "clay"] {
            let n = order.iter().filter(|s| s.as_str() == name).count();
            if n != 1 {
                return bad(
                    "supervisor.start_order",
                    format!(
                        "{order:?}: expected each of capture, carve, fit and clay once ('{name}' {n} times)"
                    ),
                );
            }
        }
        let ncpu = online_cpus();
        for (key, cpu) in [
            ("capture.cpu", self.capture.cpu),
            ("carve.cpu", self.carve.cpu),
            ("fit.cpu", self.fit.cpu),
            ("clay.cpu", self.clay.cpu),
        ] {
            if let Some(c) = cpu {
                if c >= ncpu {
                    return bad(
                        key,
                        format!("{c}: this machine has CPUs 0..{} only", ncpu - 1),
                    );
                }
            }
        }
        Ok(())
    }
}

/// CPUs the process may run on.
pub fn online_cpus() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

#[cfg(test)]
mod tests;
