//! `eval random --hands K --calibrate online`: each random hand tracked along a random motion
//! from its first frame (no start: the tracker searches) with the online calibration on, beside
//! the same frames tracked with the hand's exact file and no shape test at all (today's tracker
//! given the right hand: the floor of the error), and — once the shape has settled — beside the
//! same frames tracked with the settled hand fixed and no shape test (what the refinement itself
//! costs the fit: the same model with and without it).

use super::hands::{dimension_errors, drawn_hand, mean_error};
use super::pipeline::Pipeline;
use super::random::{random_motion, RandomArgs};
use crate::timing::{median, percentile};
use anyhow::Result;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Observation};
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::{self, SCALE};
use serde_json::{json, Value};
use std::time::Instant;

/// Frames of the motion after which the error and the tracking rate are measured (10 s at
/// 30 Hz), and the motion's length.
pub const SETTLE_FRAMES: usize = 300;
pub const MOTION_FRAMES: usize = 450;

fn med(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    median(&s)
}

fn p90(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    percentile(&s, 0.9)
}

pub fn run(a: &RandomArgs, hands: usize) -> Result<()> {
    let start_model = a.hand.model()?;
    let base = start_model.spec.clone();
    let kinds = PoseKind::parse_list(&a.kinds).map_err(|e| anyhow::anyhow!("--kinds: {e}"))?;
    let rigs = super::random::rigs(a.seed, &a.rig, a.random_rigs, &a.cameras)?;
    let ws = Workspace {
        translation_mm: [a.workspace_mm; 3],
        rotation_deg: [a.workspace_deg; 3],
    };
    let method = a.fit.options()?.method;
    let mut per_hand = Vec::new();
    for h in 0..hands {
        let true_spec = shape::apply(&base, &drawn_hand(a.seed, h));
        let true_model = start_model.with_spec(true_spec.clone());
        let sampler = PoseSampler::new(&true_model, ws);
        let rig = &rigs[h % rigs.len()];
        let cams = rig.cameras.clone();
        let mut pipe = Pipeline::new(
            &true_model,
            cams.clone(),
            a.fit.level,
            a.fit.unknown_outside,
        )?;
        let step = 3.0;
        let (motion, _) = random_motion(
            &sampler,
            &mut pipe,
            &kinds,
            24,
            a.seed ^ (h as u64) << 20,
            step,
        )?;
        let frames: Vec<_> = motion
            .frames(step, 4.0)
            .into_iter()
            .take(MOTION_FRAMES)
            .collect();
        let mut tracker = Tracker::new(Fitter::new(&start_model, FitOptions::tracking(method))?);
        tracker.calibrate_online();
        let mut exact = Tracker::new(Fitter::new(
            &true_model,
            FitOptions {
                shape_check: false,
                ..FitOptions::tracking(method)
            },
        )?);
        let mut rows = Vec::new();
        let mut settled_frame = None;
        // The settled hand as a fixed file, no test, no calibration (started at the settle).
        let mut fixed: Option<Tracker> = None;
        for (i, (truth, _)) in frames.iter().enumerate() {
            pipe.observe(&true_model, truth)?;
            let field = CarvedField::new(&pipe.voxels);
            let sil = Silhouettes::new(&cams, &pipe.masks);
            let obs = Observation {
                field: &field,
                silhouettes: Some(&sil),
            };
            let t = Instant::now();
            let r = tracker.step(&obs)?;
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let spec = &tracker.fitter.ctx.model.spec;
            let e = mean_error(spec, &r.pose, &true_spec, truth).0;
            let t = Instant::now();
            let x = exact.step(&obs)?;
            let exact_ms = t.elapsed().as_secs_f64() * 1e3;
            let ex = mean_error(&true_spec, &x.pose, &true_spec, truth).0;
            let (fixed_ms, fixed_iterations) = match fixed.as_mut() {
                Some(f) => {
                    let t = Instant::now();
                    let y = f.step(&obs)?;
                    (Some(t.elapsed().as_secs_f64() * 1e3), Some(y.iterations))
                }
                None => (None, None),
            };
            let cal = tracker.calibration.as_ref().expect("on");
            if settled_frame.is_none() && cal.settled_at.is_some() {
                settled_frame = Some(i);
                let ctx = &tracker.fitter.ctx;
                let settled = ctx.with_shaped_model(ctx.model.clone().into_owned(), None);
                let mut f = Tracker::new(Fitter::from_context(
                    settled,
                    FitOptions {
                        shape_check: false,
                        ..FitOptions::tracking(method)
                    },
                )?);
                f.restore(tracker.start_state());
                fixed = Some(f);
            }
            rows.push(json!({
                "frame": i, "error_mm": e, "trusted": r.lost.is_none(),
                "lost": r.lost.as_ref().map(|l| l.to_string()),
                "fit_ms": ms, "iterations": r.iterations, "version": cal.version, "stage": tracker.last_stage,
                "exact_error_mm": ex, "exact_trusted": x.lost.is_none(), "exact_fit_ms": exact_ms,
                "exact_iterations": x.iterations,
                "fixed_fit_ms": fixed_ms, "fixed_iterations": fixed_iterations,
            }));
        }
        let after: Vec<&Value> = rows
            .iter()
            .filter(|r| r["frame"].as_u64().unwrap_or(0) as usize >= SETTLE_FRAMES)
            .collect();
        let col = |rs: &[&Value], k: &str| {
            rs.iter()
                .map(|r| r[k].as_f64().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        };
        let all: Vec<&Value> = rows.iter().collect();
        // After frame SETTLE_FRAMES, the frames the settled hand was also tracked fixed.
        let compared: Vec<&Value> = after
            .iter()
            .copied()
            .filter(|r| r["fixed_fit_ms"].is_number())
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let refinement = if compared.is_empty() {
            Value::Null
        } else {
            let (c, f) = (col(&compared, "fit_ms"), col(&compared, "fixed_fit_ms"));
            json!({
                "frames": compared.len(),
                "fit_ms_median": med(&c), "fixed_fit_ms_median": med(&f),
                "median_ms": med(&c) - med(&f), "mean_ms": mean(&c) - mean(&f),
                "iterations_mean": mean(&col(&compared, "iterations")),
                "fixed_iterations_mean": mean(&col(&compared, "fixed_iterations")),
            })
        };
        let trusted_after = after.iter().filter(|r| r["trusted"] == true).count();
        let trusted_wrong = |lo: f64, hi: f64| {
            rows.iter()
                .filter(|r| r["trusted"] == true)
                .filter(|r| (lo..hi).contains(&r["error_mm"].as_f64().unwrap_or(0.0)))
                .count()
        };
        let cal = tracker.calibration.as_ref().expect("on");
        let final_spec = cal.spec();
        let final_dims: Vec<Value> = {
            let cov = handclay_fit::shape::evidence::covariance(&cal.belief.info);
            let d = handclay_fit::shape::dimensions::dimensions(
                &base,
                &cal.belief.mean,
                &cov,
                &cal.constrained,
            );
            let t = shape::dimensions(&base, &true_spec);
            d.iter()
                .zip(t)
                .map(|(d, t)| json!({"name": d.name, "value": d.value, "sigma": d.sigma, "truth": t, "settled": d.constrained}))
                .collect()
        };
        per_hand.push(json!({
            "hand": h,
            "rig": rig.name,
            "true_scale": shape::dimensions(&base, &true_spec)[SCALE],
            "frames": rows.len(),
            "settled_after_frames": settled_frame,
            "keyframes_batches": cal.batches,
            "model_versions": cal.version,
            "error_after_mm": {"median": med(&col(&after, "error_mm")), "p90": p90(&col(&after, "error_mm"))},
            "tracking_after": trusted_after as f64 / after.len().max(1) as f64,
            "exact_error_after_mm": {"median": med(&col(&after, "exact_error_mm")), "p90": p90(&col(&after, "exact_error_mm"))},
            "exact_tracking_after": after.iter().filter(|r| r["exact_trusted"] == true).count() as f64 / after.len().max(1) as f64,
            "fit_ms_median": med(&col(&all, "fit_ms")),
            "exact_fit_ms_median": med(&col(&all, "exact_fit_ms")),
            "fit_ms_after_median": med(&col(&after, "fit_ms")),
            "exact_fit_ms_after_median": med(&col(&after, "exact_fit_ms")),
            "iterations_after_mean": mean(&col(&after, "iterations")),
            "exact_iterations_after_mean": mean(&col(&after, "exact_iterations")),
            "refinement_cost_after": refinement,
            "trusted_3_8_mm": trusted_wrong(3.0, 8.0),
            "trusted_over_8_mm": trusted_wrong(8.0, f64::INFINITY),
            "dimensions": dimension_errors(&base, &final_spec, &true_spec, None),
            "final_dimensions": final_dims,
            "per_frame": rows,
        }));
    }
    let rig_names: Vec<&str> = rigs.iter().map(|r| r.name.as_str()).collect();
    let doc = json!({"seed": a.seed, "hands": hands, "rigs": rig_names, "level": a.fit.level,
                     "calibrate": "online", "settle_frames": SETTLE_FRAMES, "per_hand": per_hand});
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let n = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "eval random --hands {hands} --calibrate online: seed {}, {}, level {}; a random motion of {MOTION_FRAMES} frames (3° / 4 mm a frame) per hand, tracked from its first frame; after frame {SETTLE_FRAMES}:",
        a.seed, rig_names.join(", "), a.fit.level
    );
    println!(
        "{:>4} {:>6} {:>8} | {:>16} {:>9} | {:>16} {:>9} | {:>11} {:>9} {:>10} | {:>8} {:>9}",
        "hand",
        "scale",
        "settled",
        "error p50/p90 mm",
        "tracking",
        "exact p50/p90",
        "tracking",
        "fit ms p50",
        "exact ms",
        "refine ms",
        "scale %",
        "bone mm"
    );
    for h in doc["per_hand"].as_array().into_iter().flatten() {
        println!(
            "{:>4} {:>6.3} {:>8} | {:>7.2} / {:>6.2} {:>8.0}% | {:>7.2} / {:>6.2} {:>8.0}% | {:>11.2} {:>9.2} {:>+10.2} | {:>+8.2} {:>9.2}",
            h["hand"], n(&h["true_scale"]),
            h["settled_after_frames"].as_u64().map(|f| f.to_string()).unwrap_or_else(|| "never".into()),
            n(&h["error_after_mm"]["median"]), n(&h["error_after_mm"]["p90"]), 100.0 * n(&h["tracking_after"]),
            n(&h["exact_error_after_mm"]["median"]), n(&h["exact_error_after_mm"]["p90"]), 100.0 * n(&h["exact_tracking_after"]),
            n(&h["fit_ms_median"]), n(&h["exact_fit_ms_median"]),
            n(&h["refinement_cost_after"]["mean_ms"]),
            n(&h["dimensions"]["scale_error_pct"]), n(&h["dimensions"]["max_bone_error_mm"]),
        );
    }
    Ok(())
}
