//! `handclay eval random`: poses drawn at random by kind, anywhere in the workspace, on a shipped
//! rig or on random rigs, fitted with no known start (or from the truth, for the cost's floor),
//! optionally with silhouette noise and calibration error. A benchmark that cannot be tuned to:
//! every seed draws new poses.

use super::pipeline::{errors, Pipeline};
use super::FitArgs;
use crate::inputs::{load_rig, HandArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_fit::fitter::Fitter;
use handclay_fit::forearm::{fit_cutting_arm, Pass};
use handclay_fit::voxels::CarvedField;
use handclay_fit::Observation;
use handclay_geometry::camera::{rig_cameras, Camera};
use handclay_geometry::forearm::Forearm;
use handclay_geometry::hand::random::{Drawn, PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::fully_in_view;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

pub use super::summary::{flagged, print_summary, state_name, summarise};

#[derive(Args, Clone)]
#[command(
    after_help = "Each pose is drawn from its own stream of the seed (seed, kind, index), so \
adding poses or kinds never changes the others. A drawn pose whose hand is cut by an image edge in \
any camera is redrawn (counted as refused).\n\n\
JSON (--json): {\"seed\", \"count\", \"kinds\", \"rigs\", \"level\", \"start\", \"noise_px\", \
\"calibration_px\", \"workspace\", \"per_kind\": {kind: {\"n\", \"median_mm\", \"p90_mm\", \"worst_mm\", \
\"flagged\", \"fit_ms_median\"}}, \"all\": {…}, \"confidence\": {\"good_flagged\", \"good\", \"wrong_flagged\", \
\"wrong\", …}, \"cases\": [{\"kind\", \"index\", \"rig\", \"mean_joint_error_mm\", \"max_joint_error_mm\", \
\"state\", \"lost\", \"fingers\", \"fit_ms\", \"refused\", \"truth_dof\", \"fitted_dof\"}]}"
)]
pub struct RandomArgs {
    /// Seed of the draw: report on seeds you did not develop with.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Poses per kind.
    #[arg(long, default_value_t = 10)]
    pub count: usize,
    /// Pose kinds (comma-separated): small, grasp, mixed, extreme, flat.
    #[arg(long, default_value = "small,grasp,mixed,extreme")]
    pub kinds: String,
    /// Rig: a shipped rig name or a rig file (ignored with --random-rigs).
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Instead of --rig: this many random rigs (cameras on the upper hemisphere), the poses
    /// dealt out among them in turn.
    #[arg(long)]
    pub random_rigs: Option<usize>,
    /// Cameras per random rig: a number, or a range LO-HI drawn per rig.
    #[arg(long, default_value = "4-12")]
    pub cameras: String,
    /// Start of each fit: `scratch` (nothing known, the search), `truth` (a local fit from the
    /// true pose: the floor of the objective), or `open` (a local fit from the open hand at home,
    /// no search: the thesis's protocol, which fails often — a population to test the
    /// confidence on).
    #[arg(long, default_value = "scratch", value_parser = ["scratch", "truth", "open"])]
    pub start: String,
    /// Silhouette noise: passes of one-pixel erosion/dilation in random patches along the
    /// boundary.
    #[arg(long, default_value_t = 0)]
    pub noise_px: u32,
    /// Calibration error: the cameras carving and fitting use reproject the hand this many
    /// pixels (RMS) away from the true cameras.
    #[arg(long, default_value_t = 0.0)]
    pub calibration_px: f64,
    /// Render a forearm behind the hand (bent by up to ± this many degrees at random, per
    /// case) and fit with the forearm cut at the wrist.
    #[arg(long, value_name = "BEND_DEG", conflicts_with = "forearm_deg")]
    pub forearm: Option<f64>,
    /// Render a forearm behind the hand, its bend (flexion) drawn in LO..HI degrees and its
    /// sideways turn (deviation) in ±30°, per case; fitted as `handclay fit` fits (the arm
    /// found and cut at the wrist).
    #[arg(long, value_name = "LO..HI", allow_hyphen_values = true)]
    pub forearm_deg: Option<String>,
    /// Real cameras' conditions all at once: `--forearm-deg -30..30 --partial --wrist-deg
    /// 135,70,30 --noise-px 1 --calibration-px 0.5` (each overridable by its own flag).
    #[arg(long)]
    pub realistic: bool,
    /// Wrist rotation per axis about the hand's centre, `RX,RY,RZ` (± degrees, up to 180;
    /// rx turns about the fingers' axis: palm down to palm up; ry flexes; rz deviates):
    /// instead of `--workspace-deg` on all three.
    #[arg(long, value_name = "RX,RY,RZ")]
    pub wrist_deg: Option<String>,
    /// Fit the silhouettes as they are, arm and all: no forearm test, no cut (the baseline
    /// the cut is measured against).
    #[arg(long)]
    pub no_cut: bool,
    /// With a forearm: give the fit the arm's own pixels (the simulator's arm drawn alone,
    /// grown by 2 px) as unknown and cut nothing — the ceiling a perfect "which pixels are
    /// arm" would reach, as `--start truth` is the objective's floor (eval/arm_pixels.rs)
    #[arg(long, conflicts_with = "no_cut")]
    pub arm_known: bool,
    /// Partial views: each pose, drawn wholly in view, is slid across one camera's image
    /// border so that 1–3 views see only 2/3 to 92 % of the hand (every view keeps at least
    /// 2/3 of it); each case reports the share of the hand inside each image (`view_shares`).
    #[arg(long)]
    pub partial: bool,
    /// Workspace: ± translation of the hand's centre from home (mm, per axis).
    #[arg(long, default_value_t = 60.0)]
    pub workspace_mm: f64,
    /// Workspace: ± wrist rotation about the hand's centre (degrees, per axis).
    #[arg(long, default_value_t = 45.0)]
    pub workspace_deg: f64,
    /// Other people's hands: this many hands drawn from an anthropometric spread (overall
    /// scale 0.85–1.15, each phalanx and the thumb's metacarpal ±8 % on top, palm length and
    /// thickness ±8 %, palm width and each finger's section ±12 %, the thumb's CM ±3 mm; a
    /// finger's metacarpal follows the palm), each rendered and fitted from scratch with the
    /// model's hand (`--hand`, default the shipped one). Per-hand medians and the confidence.
    #[arg(long)]
    pub hands: Option<usize>,
    /// With --hands: calibrate each hand first — `N`: from N other random frames of it
    /// (`handclay hand calibrate`), the hand then fitted with the calibrated file and, beside
    /// it, with its exact file; `online`: tracked along a random motion from its first frame
    /// with the online calibration on.
    #[arg(long, requires = "hands", value_name = "N|online")]
    pub calibrate: Option<String>,
    /// The hand in front of the cameras, when it is not the model's (`--hand`): the poses are
    /// drawn and rendered with this hand file and fitted with the model's; errors are measured
    /// between the two hands' keypoints.
    #[arg(long, value_name = "HAND.toml", conflicts_with = "hands")]
    pub true_hand: Option<PathBuf>,
    #[command(flatten)]
    pub fit: FitArgs,
    #[command(flatten)]
    pub hand: HandArgs,
    #[arg(long)]
    pub json: bool,
    /// Write the per-case table as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a picture per case (silhouettes, voxels with fitted and true skeletons) here.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

impl RandomArgs {
    /// `--realistic`'s settings, where no flag of their own was given.
    fn with_realistic(mut self) -> Self {
        if self.realistic {
            if self.forearm.is_none() && self.forearm_deg.is_none() {
                self.forearm_deg = Some("-30..30".into());
            }
            self.partial = true;
            if self.wrist_deg.is_none() {
                self.wrist_deg = Some("135,70,30".into());
            }
            if self.noise_px == 0 {
                self.noise_px = 1;
            }
            if self.calibration_px == 0.0 {
                self.calibration_px = 0.5;
            }
        }
        self
    }
}

/// "LO..HI" (degrees).
fn parse_range(s: &str) -> Result<(f64, f64)> {
    let (lo, hi) = s
        .split_once("..")
        .ok_or_else(|| anyhow::anyhow!("'{s}': expected LO..HI, e.g. -30..30"))?;
    let (lo, hi): (f64, f64) = (lo.trim().parse()?, hi.trim().parse()?);
    if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= -90.0 && hi <= 90.0) {
        bail!("'{s}': expected finite LO ≤ HI within ±90");
    }
    Ok((lo, hi))
}

/// "RX,RY,RZ" (± degrees, each in 0..=180).
fn parse_wrist_deg(s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--wrist-deg '{s}': expected RX,RY,RZ in degrees"))?;
    match v[..] {
        [x, y, z] if [x, y, z].iter().all(|d| (0.0..=180.0).contains(d)) => Ok([x, y, z]),
        _ => bail!("--wrist-deg '{s}': expected three numbers in 0..=180"),
    }
}

/// A rig a case runs on.
pub struct CaseRig {
    pub name: String,
    pub cameras: Vec<Camera>,
}

/// Parses "N" or "LO-HI".
fn camera_range(s: &str) -> Result<(usize, usize)> {
    let parse = |t: &str| {
        t.trim()
            .parse::<usize>()
            .with_context(|| format!("--cameras {s}: expected N or LO-HI"))
    };
    let (lo, hi) = match s.split_once('-') {
        Some((a, b)) => (parse(a)?, parse(b)?),
        None => (parse(s)?, parse(s)?),
    };
    if lo < 2 || hi < lo || hi > 40 {
        bail!("--cameras {s}: expected 2 ≤ LO ≤ HI ≤ 40");
    }
    Ok((lo, hi))
}

/// The rigs of a run: the named one, or `k` random rigs drawn from the seed.
pub fn rigs(seed: u64, rig: &str, random: Option<usize>, cameras: &str) -> Result<Vec<CaseRig>> {
    let Some(k) = random else {
        let (rf, cams) = load_rig(rig)?;
        return Ok(vec![CaseRig {
            name: rf.name,
            cameras: cams,
        }]);
    };
    if k == 0 {
        bail!("--random-rigs 0: expected at least one rig");
    }
    let (lo, hi) = camera_range(cameras)?;
    (0..k)
        .map(|i| {
            let mut rng = Rng::fork(seed ^ 0x5249_4753, i as u64);
            let n = lo + rng.below(hi - lo + 1);
            let rf = handclay_geometry::rigs::random_hemisphere(n, 25.0, &mut rng);
            let cams = rig_cameras(&rf)
                .map_err(|(c, e)| anyhow::anyhow!("random rig {i}, camera {c}: {e}"))?;
            Ok(CaseRig {
                name: format!("random{i}-{n}cam"),
                cameras: cams,
            })
        })
        .collect()
}

/// Draws a pose of `kind` from `rng` until the whole hand is in every view of `pipe`'s rig.
/// Returns the pose and how many draws were refused (collisions and views together).
pub fn draw_in_view(
    sampler: &PoseSampler,
    pipe: &mut Pipeline,
    kind: PoseKind,
    rng: &mut Rng,
) -> Result<(Drawn, usize)> {
    let mut refused = 0;
    for _ in 0..200 {
        let Some(d) = sampler.draw(kind, rng) else {
            bail!("could not draw a collision-free '{}' pose", kind.name());
        };
        refused += d.refused;
        pipe.sim.render(sampler.model, &d.pose, &mut pipe.masks);
        if fully_in_view(&pipe.masks, 2) {
            return Ok((d, refused));
        }
        refused += 1;
    }
    bail!(
        "no '{}' pose drawn in 200 tries lies wholly inside every camera: the workspace is too \
         large for this rig (try --workspace-mm / --workspace-deg)",
        kind.name()
    )
}

/// Random keyframes of `kinds` (in turn), each wholly in view of `pipe`'s rig, such that every
/// frame between two keyframes played at `step_deg` is collision-free and in view too (a
/// keyframe whose segment is not is drawn again). Returns the motion and the draws refused.
pub fn random_motion(
    sampler: &PoseSampler,
    pipe: &mut Pipeline,
    kinds: &[PoseKind],
    keys: usize,
    seed: u64,
    step_deg: f64,
) -> Result<(handclay_geometry::hand::motion::Motion, usize)> {
    use handclay_geometry::hand::motion::Motion;
    let mut names = Vec::new();
    let mut poses: Vec<HandPose> = Vec::new();
    let mut refused = 0;
    for k in 0..keys.max(2) {
        // A keyframe of this kind no path reaches (a random hand's thick fingers collide on
        // the way, or the path leaves a view) is drawn of the next kind instead: 3 of 4 fresh
        // seeds of `--hands 5 --calibrate online` had stopped at a 'small' keyframe.
        let mut other = 0;
        let mut kind = kinds[k % kinds.len()];
        let mut rng = Rng::fork(seed ^ 0x7472_6163, k as u64);
        let mut tries = 0;
        loop {
            let (d, r) = draw_in_view(sampler, pipe, kind, &mut rng)?;
            refused += r;
            let ok = match poses.last() {
                None => true,
                Some(prev) => {
                    let seg = Motion {
                        names: vec![String::new(); 2],
                        keys: vec![*prev, d.pose],
                    };
                    seg.frames(step_deg, step_deg / 4.0).iter().all(|(p, _)| {
                        let sk = sampler.model.skeleton.pose(&p.dof);
                        if sampler.volume.max_penetration(&sk) > 0.0 {
                            return false;
                        }
                        pipe.sim.render(sampler.model, p, &mut pipe.masks);
                        fully_in_view(&pipe.masks, 2)
                    })
                }
            };
            if ok {
                names.push(format!("{}{k}", kind.name()));
                poses.push(d.pose);
                break;
            }
            refused += 1;
            tries += 1;
            if tries > 50 {
                other += 1;
                if other >= kinds.len().max(2) {
                    bail!(
                        "no collision-free, in-view motion to keyframe {k} after 50 draws of each kind"
                    );
                }
                kind = kinds[(k + other) % kinds.len()];
                tries = 0;
            }
        }
    }
    Ok((Motion { names, keys: poses }, refused))
}

fn dof_map(p: &HandPose) -> Value {
    Value::Object(
        handclay_config::pose::DOF_NAMES
            .iter()
            .zip(p.dof)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect(),
    )
}

/// Sets up a pipeline for `rig` with the run's corruption (noise, calibration error).
pub fn pipeline_for(
    model: &HandModel,
    rig: &CaseRig,
    level: u8,
    unknown_outside: bool,
    noise_px: u32,
    calibration_px: f64,
    rng: &mut Rng,
) -> Result<Pipeline> {
    let mut pipe = Pipeline::new(model, rig.cameras.clone(), level, unknown_outside)?;
    if calibration_px > 0.0 {
        // Reprojection error measured on the open hand's skin at home.
        let pts = model.pose(&model.flat_pose(), 1).surface;
        let cams = rig
            .cameras
            .iter()
            .map(|c| c.perturbed(calibration_px, &pts, rng))
            .collect();
        pipe.set_fit_cameras(cams)?;
    }
    if noise_px > 0 {
        pipe.noise = Some((noise_px, Rng::new(rng.next_u64())));
    }
    Ok(pipe)
}

/// The arm's bend range (degrees) and turn (± degrees) of `--forearm` / `--forearm-deg`.
pub fn forearm_range(a: &RandomArgs) -> Result<Option<((f64, f64), f64)>> {
    Ok(match (&a.forearm_deg, a.forearm) {
        (Some(r), _) => Some((parse_range(r).context("--forearm-deg")?, 30.0)),
        (None, Some(b)) => Some(((-b, b), 0.0)),
        (None, None) => None,
    })
}

/// A forearm drawn from `range` (its own stream `rng`) for `model`.
pub fn draw_forearm(model: &HandModel, range: ((f64, f64), f64), rng: &mut Rng) -> Forearm {
    let ((lo, hi), turn) = range;
    let bend = rng.range(lo, hi);
    let turn = if turn > 0.0 {
        rng.range(-turn, turn)
    } else {
        0.0
    };
    Forearm::adult_turned(model, bend, turn)
}

pub fn run(a: RandomArgs) -> Result<()> {
    if let Some(k) = a.hands {
        if k == 0 {
            bail!("--hands 0: expected at least one hand");
        }
        if a.start != "scratch" {
            bail!("--hands fits from scratch (drop --start)");
        }
        let mode = match &a.calibrate {
            Some(c) => super::hands::Calibrate::parse(c)?,
            None => super::hands::Calibrate::None,
        };
        let armed = a.forearm.is_some() || a.forearm_deg.is_some();
        if armed && !matches!(mode, super::hands::Calibrate::Frames(_)) {
            bail!("--hands with --forearm needs --calibrate N (online calibration is not measured with an arm)");
        }
        return super::hands::run(&a, k, mode);
    }
    let model = a.hand.model()?;
    let kinds = PoseKind::parse_list(&a.kinds).map_err(|e| anyhow::anyhow!("--kinds: {e}"))?;
    if a.count == 0 {
        bail!("--count 0: expected at least one pose per kind");
    }
    let a = a.with_realistic();
    if !(a.workspace_mm >= 0.0 && a.workspace_deg >= 0.0 && a.workspace_deg <= 180.0) {
        bail!("--workspace-mm must be ≥ 0 and --workspace-deg in 0..=180");
    }
    let rotation_deg = match &a.wrist_deg {
        Some(w) => parse_wrist_deg(w)?,
        None => [a.workspace_deg; 3],
    };
    let forearm_range = forearm_range(&a)?;
    if a.arm_known && forearm_range.is_none() {
        bail!(
            "--arm-known needs a forearm: add --forearm-deg LO..HI, --forearm BEND or --realistic"
        );
    }
    if !(a.calibration_px >= 0.0 && a.calibration_px.is_finite()) {
        bail!("--calibration-px must be a finite number ≥ 0");
    }
    let ws = Workspace {
        translation_mm: [a.workspace_mm; 3],
        rotation_deg,
    };
    let true_model = match &a.true_hand {
        Some(p) => model.with_spec(
            handclay_config::hand::HandSpec::load(p)
                .with_context(|| format!("--true-hand {}", p.display()))?,
        ),
        None => model.clone(),
    };
    let sampler = PoseSampler::new(&true_model, ws);
    let rigs = rigs(a.seed, &a.rig, a.random_rigs, &a.cameras)?;
    let mut opts = a.fit.options()?;
    if a.start == "truth" {
        // The floor of the exact objective: a local fit from the truth (no finger search, no
        // coarse stage — its coarser skin and slack are for far starts).
        opts.multistart = false;
        opts.coarse_iterations = 0;
    } else if a.start == "open" {
        opts.multistart = false;
    }
    let fitter = Fitter::new(&model, opts.clone())?;
    let mut corrupt = Rng::new(a.seed ^ 0xC0DE);
    let mut pipes = rigs
        .iter()
        .map(|r| {
            pipeline_for(
                &model,
                r,
                a.fit.level,
                a.fit.unknown_outside,
                a.noise_px,
                a.calibration_px,
                &mut corrupt,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    if let Some(d) = &a.png {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut cases = Vec::new();
    let mut n = 0usize;
    for (ki, &kind) in kinds.iter().enumerate() {
        for i in 0..a.count {
            let ri = n % rigs.len();
            n += 1;
            let pipe = &mut pipes[ri];
            let mut rng = Rng::fork(a.seed, (kind as u64) << 32 | i as u64);
            let (drawn, refused) = draw_in_view(&sampler, pipe, kind, &mut rng)?;
            let mut truth = drawn.pose;
            let mut view_shares = None;
            if a.partial {
                // Its own stream: the poses are those of the same seed without --partial.
                let mut slide = Rng::fork(a.seed ^ 0x9A57, (kind as u64) << 32 | i as u64);
                let (p, s) = super::partial::slide_across_border(
                    &true_model,
                    &pipe.sim.cameras,
                    &truth,
                    &mut slide,
                )?;
                truth = p;
                view_shares = Some(s);
            }
            if let Some(range) = forearm_range {
                // Its own stream: the poses drawn are those of the same seed without --forearm.
                let mut arm = Rng::fork(a.seed ^ 0xF0AE, (kind as u64) << 32 | i as u64);
                pipe.forearm = Some(draw_forearm(&true_model, range, &mut arm));
            }
            let (_, carve_ms, field_ms) = pipe.observe(&true_model, &truth)?;
            let t = Instant::now();
            let flat = model.flat_pose();
            let start = match a.start.as_str() {
                "truth" => Some(&truth),
                "open" => Some(&flat),
                _ => None,
            };
            let mut cut_px = None;
            let mut cut_errors = None;
            let r = if a.arm_known {
                super::arm_pixels::fit(pipe, &true_model, &truth, &fitter, start)?
            } else if !a.no_cut {
                // The offline fit's and the rig's search's own path (handclay_fit::forearm).
                let masks = pipe.masks.clone();
                let cut = fit_cutting_arm(
                    &model,
                    &pipe.fit_cameras,
                    &masks,
                    &pipe.voxels,
                    start,
                    |obs, pass| match (pass, start) {
                        (Pass::From(p), _) | (Pass::First, Some(p)) => fitter.fit(obs, p),
                        (Pass::First, None) => fitter.fit_from_scratch(obs),
                    },
                )?;
                if cut.arm.is_some() {
                    cut_errors =
                        super::arm_pixels::cut_errors(pipe, &true_model, &truth, &cut.known);
                }
                pipe.masks = cut.known;
                cut_px = cut.unknown_px;
                cut.fit
            } else {
                let field = CarvedField::new(&pipe.voxels);
                let sil =
                    handclay_fit::silhouette::Silhouettes::new(&pipe.fit_cameras, &pipe.masks);
                let obs = Observation {
                    field: &field,
                    silhouettes: Some(&sil),
                };
                match start {
                    Some(s) => fitter.fit(&obs, s)?,
                    None => fitter.fit_from_scratch(&obs)?,
                }
            };
            let fit_ms = t.elapsed().as_secs_f64() * 1e3;
            let mut e = errors(&model, &r.pose, &truth);
            if a.true_hand.is_some() {
                (e.mean_mm, e.max_mm) =
                    super::hands::mean_error(&model.spec, &r.pose, &true_model.spec, &truth);
            }
            let _ = ki;
            if let Some(d) = &a.png {
                super::pictures::case_picture(&model, pipe, &r.pose, &truth)
                    .write_png(&d.join(format!("{}-{i:03}.png", kind.name())))?;
            }
            cases.push(json!({
                "kind": kind.name(),
                "index": i,
                "rig": rigs[ri].name,
                "cameras": rigs[ri].cameras.len(),
                "mean_joint_error_mm": e.mean_mm,
                "max_joint_error_mm": e.max_mm,
                "max_angle_error_deg": e.max_angle_deg,
                "state": state_name(&r),
                "flagged": flagged(&r),
                "lost": r.lost.as_ref().map(|l| l.to_string()),
                "shape_shift_mm": r.shape.as_ref().map(|s| s.shift_mm),
                "fit_ms": fit_ms,
                "carve_ms": carve_ms,
                "field_ms": field_ms,
                "refused": refused,
                "forearm_cut_px": cut_px,
                "cut_errors": cut_errors.map(|(taken, left)| json!({
                    "hand_taken": taken,
                    "arm_left": left,
                })),
                "forearm_deg": pipe.forearm.as_ref().map(|f| [f.bend_deg, f.turn_deg]),
                "view_shares": view_shares,
                "observed": r.observed,
                "agreement": r.agreement.as_ref().map(|a| json!({
                    "unexplained": a.views.iter().map(|v| v.unexplained).collect::<Vec<_>>(),
                    "spurious": a.views.iter().map(|v| v.spurious).collect::<Vec<_>>(),
                    "visible": a.chains.iter().map(|c| c.visible).collect::<Vec<_>>(),
                    "visible_px": a.chains.iter().map(|c| c.visible_px).collect::<Vec<_>>(),
                    "chain_spurious": a.chains.iter().map(|c| c.spurious).collect::<Vec<_>>(),
                    "seen_once": a.seen_once,
                })),
                "truth_dof": dof_map(&truth),
                "fitted_dof": dof_map(&r.pose),
            }));
        }
    }
    let (per_kind, all, confidence) = summarise(&cases);
    if let Some(p) = &a.csv {
        let mut s = String::from(
            "kind,index,rig,cameras,mean_joint_error_mm,max_joint_error_mm,max_angle_error_deg,state,fit_ms,refused\n",
        );
        for c in &cases {
            s += &format!(
                "{},{},{},{},{:.3},{:.3},{:.2},{},{:.2},{}\n",
                c["kind"].as_str().unwrap_or(""),
                c["index"],
                c["rig"].as_str().unwrap_or(""),
                c["cameras"],
                c["mean_joint_error_mm"].as_f64().unwrap_or(f64::NAN),
                c["max_joint_error_mm"].as_f64().unwrap_or(f64::NAN),
                c["max_angle_error_deg"].as_f64().unwrap_or(f64::NAN),
                c["state"].as_str().unwrap_or(""),
                c["fit_ms"].as_f64().unwrap_or(f64::NAN),
                c["refused"],
            );
        }
        std::fs::write(p, s).with_context(|| format!("writing {}", p.display()))?;
    }
    let rig_names: Vec<&str> = rigs.iter().map(|r| r.name.as_str()).collect();
    let doc = json!({
        "seed": a.seed,
        "count": a.count,
        "kinds": kinds.iter().map(|k| k.name()).collect::<Vec<_>>(),
        "rigs": rig_names,
        "level": a.fit.level,
        "method": opts.method.name(),
        "start": a.start,
        "noise_px": a.noise_px,
        "calibration_px": a.calibration_px,
        "workspace": {"translation_mm": a.workspace_mm, "rotation_deg": rotation_deg},
        "partial": a.partial,
        "arm_known": a.arm_known,
        "forearm_deg": forearm_range.map(|((lo, hi), turn)| json!({"bend": [lo, hi], "turn": turn})),
        "per_kind": per_kind,
        "all": all,
        "confidence": confidence,
        "cases": cases,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "eval random: seed {}, {} per kind, {} ({}), level {}, method {}, from {}{}{}; workspace ±{} mm, wrist ±{:?}°{}{}",
        a.seed,
        a.count,
        if rigs.len() == 1 { rig_names[0].to_string() } else { format!("{} random rigs", rigs.len()) },
        if rigs.len() == 1 { format!("{} cameras", rigs[0].cameras.len()) } else { a.cameras.clone() + " cameras" },
        a.fit.level,
        opts.method.name(),
        match a.start.as_str() {
            "truth" => "the true pose (floor)",
            "open" => "the open hand at home (no search)",
            _ => "scratch",
        },
        if a.noise_px > 0 { format!(", silhouette noise {} px", a.noise_px) } else { String::new() },
        if a.calibration_px > 0.0 { format!(", calibration error {} px", a.calibration_px) } else { String::new() },
        a.workspace_mm,
        rotation_deg,
        if a.partial { ", partial views" } else { "" },
        match forearm_range {
            Some(((lo, hi), t)) => format!(
                ", forearm bent {lo}..{hi}°, turned ±{t}°{}",
                if a.arm_known { ", the arm's pixels given (ceiling)" } else { "" }
            ),
            None => String::new(),
        },
    );
    print_summary(
        doc["per_kind"]
            .as_object()
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .as_ref()
            .unwrap_or(&BTreeMap::new()),
        &doc["all"],
        &doc["confidence"],
    );
    Ok(())
}
