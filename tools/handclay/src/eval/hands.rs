//! `handclay eval random --hands K`: other people's hands. K hands drawn from an anthropometric
//! spread are rendered and fitted from scratch with the shipped (or `--hand`) model — doing
//! nothing about the difference — and, with `--calibrate N`, with the hand calibrated from N
//! other random frames of that hand, beside the exact hand file (the floor); `--calibrate
//! online` tracks a random motion of each hand from its first frame with the online
//! calibration on (`online_hands.rs`).

use super::pipeline::Pipeline;
use super::random::{
    draw_forearm, draw_in_view, flagged, forearm_range, pipeline_for, print_summary, state_name,
    summarise, RandomArgs,
};
use crate::timing::{median, percentile};
use anyhow::{bail, Result};
use handclay_config::hand::HandSpec;
use handclay_fit::fitter::Fitter;
use handclay_fit::forearm::{fit_cutting_arm, Pass};
use handclay_fit::shape::armed::{calibrate_cutting_arms, FrameViews};
use handclay_fit::shape::calibrate::{calibrate, CalibrationOptions};
use handclay_fit::shape::dimensions::dimensions;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, FitResult, Observation};
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::{self, random_shape, Shape, Spread, SCALE, SHAPE_NAMES};
use handclay_geometry::hand::HandPose;
use handclay_geometry::rng::Rng;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::time::Instant;

/// How a run handles the hand's difference from the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Calibrate {
    /// Nothing: the model's hand is fitted as it is.
    None,
    /// Offline, from this many other random frames of the hand.
    Frames(usize),
    /// Online, tracking a random motion.
    Online,
}

impl Calibrate {
    pub fn parse(s: &str) -> Result<Self> {
        if s == "online" {
            return Ok(Calibrate::Online);
        }
        match s.parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Calibrate::Frames(n)),
            _ => bail!("--calibrate {s}: expected a number of frames (≥ 1) or `online`"),
        }
    }
}

/// The mean keypoint error between a pose of one hand and a pose of another (mm).
pub fn mean_error(
    est_spec: &HandSpec,
    est: &HandPose,
    true_spec: &HandSpec,
    truth: &HandPose,
) -> (f64, f64) {
    let d = keypoint_errors(est_spec, est, true_spec, truth);
    (
        d.iter().sum::<f64>() / d.len() as f64,
        d.iter().cloned().fold(0.0, f64::max),
    )
}

/// Each keypoint's error (mm) between a pose of one hand and a pose of another.
pub fn keypoint_errors(
    est_spec: &HandSpec,
    est: &HandPose,
    true_spec: &HandSpec,
    truth: &HandPose,
) -> Vec<f64> {
    let a = shape::keypoints(est_spec, &est.dof);
    let b = shape::keypoints(true_spec, &truth.dof);
    a.iter().zip(&b).map(|(p, q)| (p - q).norm()).collect()
}

/// The random hand `h` of `seed`: its shape relative to `base`.
pub fn drawn_hand(seed: u64, h: usize) -> Shape {
    let mut rng = Rng::fork(seed ^ 0x4841_4E44, h as u64);
    random_shape(&Spread::default(), &mut rng)
}

/// Bone lengths (thumb metacarpal … little distal) of a hand file.
fn bones(s: &HandSpec) -> Vec<f64> {
    let mut v = vec![s.thumb.metacarpal, s.thumb.proximal, s.thumb.distal];
    for f in &s.finger {
        v.extend([f.metacarpal, f.proximal, f.middle, f.distal]);
    }
    v
}

/// The recovered dimensions against the truth: scale error (%), largest bone error (mm) over
/// all bones and over those the frames constrain, palm width error (mm).
pub fn dimension_errors(
    base: &HandSpec,
    est: &HandSpec,
    truth: &HandSpec,
    constrained: Option<&[bool; 31]>,
) -> Value {
    let sd = shape::dimensions(base, est)[SCALE];
    let st = shape::dimensions(base, truth)[SCALE];
    let (be, bt) = (bones(est), bones(truth));
    let bone_names: Vec<&str> = SHAPE_NAMES[4..23].to_vec();
    let mut worst = (0.0f64, "");
    let mut worst_constrained = (0.0f64, "");
    for (k, (a, b)) in be.iter().zip(&bt).enumerate() {
        let e = (a - b).abs();
        if e > worst.0 {
            worst = (e, bone_names[k]);
        }
        if constrained.is_none_or(|c| c[4 + k]) && e > worst_constrained.0 {
            worst_constrained = (e, bone_names[k]);
        }
    }
    json!({
        "scale": sd, "true_scale": st, "scale_error_pct": 100.0 * (sd / st - 1.0),
        "max_bone_error_mm": worst.0, "max_bone": worst.1,
        "max_constrained_bone_error_mm": worst_constrained.0, "max_constrained_bone": worst_constrained.1,
        "palm_width_error_mm": est.palm.width - truth.palm.width,
        "bone_errors_mm": be.iter().zip(&bt).map(|(a, b)| a - b).collect::<Vec<_>>(),
    })
}

/// One fit from scratch of the pipeline's current silhouettes with `fitter`; with a forearm
/// rendered, cut off as the offline fit cuts it (handclay_fit::forearm).
fn fit_scratch(pipe: &mut Pipeline, fitter: &Fitter) -> Result<(FitResult, f64)> {
    let t = Instant::now();
    if pipe.forearm.is_some() {
        let masks = pipe.masks.clone();
        let cut = fit_cutting_arm(
            &fitter.ctx.model,
            &pipe.fit_cameras,
            &masks,
            &pipe.voxels,
            None,
            |obs, pass| match pass {
                Pass::First => fitter.fit_from_scratch(obs),
                Pass::From(p) => fitter.fit(obs, p),
            },
        )?;
        return Ok((cut.fit, t.elapsed().as_secs_f64() * 1e3));
    }
    let field = CarvedField::new(&pipe.voxels);
    let sil = Silhouettes::new(&pipe.fit_cameras, &pipe.masks);
    let r = fitter.fit_from_scratch(&Observation {
        field: &field,
        silhouettes: Some(&sil),
    })?;
    Ok((r, t.elapsed().as_secs_f64() * 1e3))
}

fn case_row(
    kind: PoseKind,
    i: usize,
    hand: usize,
    model: &str,
    r: &FitResult,
    e: (f64, f64),
    ms: f64,
) -> Value {
    json!({
        "kind": kind.name(), "index": i, "hand": hand, "model": model,
        "mean_joint_error_mm": e.0, "max_joint_error_mm": e.1,
        "state": state_name(r), "flagged": flagged(r),
        "lost": r.lost.as_ref().map(|l| l.to_string()),
        "shape_shift_mm": r.shape.as_ref().map(|s| s.shift_mm),
        "fit_ms": ms,
    })
}

fn med_p90(cases: &[&Value]) -> (f64, f64) {
    let mut e: Vec<f64> = cases
        .iter()
        .map(|c| c["mean_joint_error_mm"].as_f64().unwrap_or(f64::NAN))
        .collect();
    e.sort_by(f64::total_cmp);
    (median(&e), percentile(&e, 0.9))
}

pub fn run(a: &RandomArgs, hands: usize, mode: Calibrate) -> Result<()> {
    if mode == Calibrate::Online {
        return super::online_hands::run(a, hands);
    }
    let start_model = a.hand.model()?;
    let base = start_model.spec.clone();
    let kinds = PoseKind::parse_list(&a.kinds).map_err(|e| anyhow::anyhow!("--kinds: {e}"))?;
    let rigs = super::random::rigs(a.seed, &a.rig, a.random_rigs, &a.cameras)?;
    let ws = Workspace {
        translation_mm: [a.workspace_mm; 3],
        rotation_deg: [a.workspace_deg; 3],
    };
    let opts: FitOptions = a.fit.options()?;
    let start_fitter = Fitter::new(&start_model, opts.clone())?;
    let arms = forearm_range(a)?;
    if arms.is_some() && rigs.len() > 1 {
        bail!("--hands with --forearm calibrates on one rig (--rig R or --random-rigs 1)");
    }
    let mut corrupt = Rng::new(a.seed ^ 0xC0DE);
    let mut pipes = rigs
        .iter()
        .map(|r| {
            pipeline_for(
                &start_model,
                r,
                a.fit.level,
                a.fit.unknown_outside,
                a.noise_px,
                a.calibration_px,
                &mut corrupt,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let mut cases: Vec<Value> = Vec::new();
    let mut per_hand = Vec::new();
    for h in 0..hands {
        let true_shape = drawn_hand(a.seed, h);
        let true_spec = shape::apply(&base, &true_shape);
        let true_model = start_model.with_spec(true_spec.clone());
        let sampler = PoseSampler::new(&true_model, ws);
        // Offline calibration from N other frames of this hand (their own stream).
        let calibrated = match mode {
            Calibrate::Frames(n) => {
                let mut obs_data = Vec::new();
                for i in 0..n {
                    let np = pipes.len();
                    let pipe = &mut pipes[i % np];
                    let kind = [
                        PoseKind::Mixed,
                        PoseKind::Grasp,
                        PoseKind::Small,
                        PoseKind::Extreme,
                    ][i % 4];
                    let mut rng = Rng::fork(a.seed ^ 0xCA1B, (h as u64) << 16 | i as u64);
                    let (d, _) = draw_in_view(&sampler, pipe, kind, &mut rng)?;
                    // The arm its own stream: the poses are those of the same seed without it.
                    pipe.forearm = arms.map(|range| {
                        let mut arm = Rng::fork(a.seed ^ 0xCA1F, (h as u64) << 16 | i as u64);
                        draw_forearm(&true_model, range, &mut arm)
                    });
                    pipe.observe(&true_model, &d.pose)?;
                    obs_data.push((
                        pipe.voxels.clone(),
                        Silhouettes::new(&pipe.fit_cameras, &pipe.masks),
                        d.pose,
                        pipe.masks.clone(),
                    ));
                }
                let options = CalibrationOptions {
                    fit: opts.clone(),
                    ..Default::default()
                };
                let t = Instant::now();
                let (cal, armed) = if arms.is_some() {
                    // One rig (checked above): the frames cut as `hand calibrate` cuts them.
                    let views: Vec<FrameViews> = obs_data
                        .iter()
                        .map(|(v, _, _, m)| FrameViews {
                            masks: m.clone(),
                            whole: v.clone(),
                        })
                        .collect();
                    let pipe = &mut pipes[0];
                    let c =
                        calibrate_cutting_arms(&start_model, &pipe.fit_cameras, &views, &options)?;
                    (c.calibration, Some((c.armed_frames, c.recuts)))
                } else {
                    let fields: Vec<CarvedField> =
                        obs_data.iter().map(|(v, ..)| CarvedField::new(v)).collect();
                    let obs: Vec<Observation> = fields
                        .iter()
                        .zip(&obs_data)
                        .map(|(f, (_, s, ..))| Observation {
                            field: f,
                            silhouettes: Some(s),
                        })
                        .collect();
                    (calibrate(&start_model, &obs, &options)?, None)
                };
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let frame_errors: Vec<f64> = cal
                    .frames
                    .iter()
                    .zip(&obs_data)
                    .map(|(f, (_, _, truth, _))| {
                        mean_error(&cal.spec, &f.pose, &true_spec, truth).0
                    })
                    .collect();
                Some((cal, ms, frame_errors, armed))
            }
            _ => None,
        };
        let cal_model = calibrated
            .as_ref()
            .map(|(c, ..)| start_model.with_spec(c.spec.clone()));
        let cal_fitter = cal_model
            .as_ref()
            .map(|m| Fitter::new(m, opts.clone()))
            .transpose()?;
        let exact_fitter = match mode {
            Calibrate::None => None,
            _ => Some(Fitter::new(&true_model, opts.clone())?),
        };
        let mut n = 0usize;
        for &kind in &kinds {
            for i in 0..a.count {
                let pipe = &mut pipes[n % rigs.len()];
                n += 1;
                let mut rng = Rng::fork(
                    a.seed ^ (h as u64 + 1) << 40,
                    (kind as u64) << 32 | i as u64,
                );
                let (drawn, _) = draw_in_view(&sampler, pipe, kind, &mut rng)?;
                let truth = drawn.pose;
                pipe.forearm = arms.map(|range| {
                    let mut arm = Rng::fork(
                        a.seed ^ (h as u64 + 1) << 40 ^ 0xF0AE,
                        (kind as u64) << 32 | i as u64,
                    );
                    draw_forearm(&true_model, range, &mut arm)
                });
                pipe.observe(&true_model, &truth)?;
                let (r, ms) = fit_scratch(pipe, &start_fitter)?;
                let e = mean_error(&base, &r.pose, &true_spec, &truth);
                cases.push(case_row(kind, i, h, "start", &r, e, ms));
                if let (Some(f), Some((c, ..))) = (&cal_fitter, &calibrated) {
                    let (r, ms) = fit_scratch(pipe, f)?;
                    let e = mean_error(&c.spec, &r.pose, &true_spec, &truth);
                    let mut row = case_row(kind, i, h, "calibrated", &r, e, ms);
                    row["keypoint_errors_mm"] =
                        json!(keypoint_errors(&c.spec, &r.pose, &true_spec, &truth));
                    cases.push(row);
                }
                if let Some(f) = &exact_fitter {
                    let (r, ms) = fit_scratch(pipe, f)?;
                    let e = mean_error(&true_spec, &r.pose, &true_spec, &truth);
                    let mut row = case_row(kind, i, h, "exact", &r, e, ms);
                    row["keypoint_errors_mm"] =
                        json!(keypoint_errors(&true_spec, &r.pose, &true_spec, &truth));
                    cases.push(row);
                }
            }
        }
        let of = |m: &str| -> Vec<&Value> {
            cases
                .iter()
                .filter(|c| c["hand"] == h && c["model"] == m)
                .collect()
        };
        let row = |m: &str| {
            let cs = of(m);
            if cs.is_empty() {
                return Value::Null;
            }
            let (md, p90) = med_p90(&cs);
            json!({"median_mm": md, "p90_mm": p90, "n": cs.len(),
                   "trusted": cs.iter().filter(|c| c["flagged"] == false).count()})
        };
        let mut hand = json!({
            "hand": h,
            "true_scale": shape::dimensions(&base, &true_spec)[SCALE],
            "start": row("start"),
            "calibrated": row("calibrated"),
            "exact": row("exact"),
            "start_dimensions": dimension_errors(&base, &base, &true_spec, None),
        });
        if let Some((c, ms, frame_errors, armed)) = &calibrated {
            let dims = dimensions(&c.base, &c.shape, &c.covariance, &c.constrained);
            let truth_dims = shape::dimensions(&base, &true_spec);
            hand["calibration"] = json!({
                "ms": ms,
                "frames": c.frames.len(),
                "frames_used": c.frames.iter().filter(|f| f.used).count(),
                "frames_disagreeing": c.frames.iter().filter(|f| f.used && f.disagrees).count(),
                "explained_frames": c.explained_frames(),
                "kept": c.is_explained(),
                "frame_errors_mm": frame_errors,
                "arm_cut_frames": armed.map(|a| a.0),
                "recuts": armed.map(|a| a.1),
                "errors": dimension_errors(&base, &c.spec, &true_spec, Some(&c.constrained)),
                "unconstrained": dims.iter().filter(|d| !d.constrained).map(|d| d.name).collect::<Vec<_>>(),
                "dimensions": dims.iter().zip(truth_dims).map(|(d, t)| json!({
                    "name": d.name, "value": d.value, "sigma": d.sigma, "truth": t,
                    "start": d.start, "constrained": d.constrained,
                })).collect::<Vec<_>>(),
            });
        }
        per_hand.push(hand);
    }
    let by_model =
        |m: &str| -> Vec<Value> { cases.iter().filter(|c| c["model"] == m).cloned().collect() };
    let summaries: BTreeMap<&str, Value> = ["start", "calibrated", "exact"]
        .into_iter()
        .filter(|m| !by_model(m).is_empty())
        .map(|m| {
            let (per_kind, all, confidence) = summarise(&by_model(m));
            (
                m,
                json!({"per_kind": per_kind, "all": all, "confidence": confidence}),
            )
        })
        .collect();
    let doc = json!({
        "seed": a.seed, "hands": hands, "count": a.count,
        "kinds": kinds.iter().map(|k| k.name()).collect::<Vec<_>>(),
        "rigs": rigs.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
        "level": a.fit.level,
        "calibrate": match mode { Calibrate::Frames(n) => json!(n), _ => Value::Null },
        "forearm_deg": arms.map(|((lo, hi), turn)| json!({"bend": [lo, hi], "turn": turn})),
        "per_hand": per_hand,
        "models": summaries,
        "cases": cases,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    print_hands(&doc);
    Ok(())
}

fn print_hands(doc: &Value) {
    let n = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "eval random --hands {}: seed {}, {} per kind, rigs {}, level {}{}",
        doc["hands"],
        doc["seed"],
        doc["count"],
        doc["rigs"],
        doc["level"],
        match doc["calibrate"].as_u64() {
            Some(k) => format!(", calibrated from {k} other frames of each hand"),
            None => String::new(),
        } + &match doc["forearm_deg"]["bend"].as_array() {
            Some(b) => format!(
                "; a forearm in view of every frame, bent {}..{}°",
                b[0], b[1]
            ),
            None => String::new(),
        }
    );
    println!(
        "{:>4} {:>6} | {:>16} | {:>16} | {:>16} | {:>8} {:>9} {:>9} {:>8}",
        "hand",
        "scale",
        "start p50/p90 mm",
        "calib. p50/p90",
        "exact p50/p90",
        "scale %",
        "bone mm",
        "palm w mm",
        "calib s"
    );
    for h in doc["per_hand"].as_array().into_iter().flatten() {
        let pair = |v: &Value| {
            if v.is_null() {
                "—".to_string()
            } else {
                format!(
                    "{:.2} / {:.2} ({}/{})",
                    n(&v["median_mm"]),
                    n(&v["p90_mm"]),
                    v["trusted"],
                    v["n"]
                )
            }
        };
        let c = &h["calibration"];
        println!(
            "{:>4} {:>6.3} | {:>16} | {:>16} | {:>16} | {:>8} {:>9} {:>9} {:>8}",
            h["hand"],
            n(&h["true_scale"]),
            pair(&h["start"]),
            pair(&h["calibrated"]),
            pair(&h["exact"]),
            if c.is_null() {
                "—".into()
            } else {
                format!("{:+.2}", n(&c["errors"]["scale_error_pct"]))
            },
            if c.is_null() {
                "—".into()
            } else {
                format!("{:.2}", n(&c["errors"]["max_constrained_bone_error_mm"]))
            },
            if c.is_null() {
                "—".into()
            } else {
                format!("{:+.2}", n(&c["errors"]["palm_width_error_mm"]))
            },
            if c.is_null() {
                "—".into()
            } else {
                format!("{:.1}", n(&c["ms"]) / 1e3)
            },
        );
        if !c.is_null() {
            let u: Vec<&str> = c["unconstrained"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            println!(
                "       all bones within {:.2} mm (worst {}); not constrained by the frames (kept the start's proportion): {}",
                n(&c["errors"]["max_bone_error_mm"]), c["errors"]["max_bone"].as_str().unwrap_or(""),
                if u.is_empty() { "none".into() } else { u.join(", ") }
            );
            println!(
                "       {} of {} frames explained: {}",
                c["explained_frames"],
                c["frames"],
                if c["kept"] == true {
                    "kept"
                } else {
                    "refused (hand calibrate writes no file)"
                }
            );
        }
    }
    for (m, s) in doc["models"].as_object().into_iter().flatten() {
        println!("\n{m} hand model:");
        let per_kind: BTreeMap<String, Value> = s["per_kind"]
            .as_object()
            .map(|o| o.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        print_summary(&per_kind, &s["all"], &s["confidence"]);
    }
}
