//! `handclay bench fit`: what one fit costs, each method on the same frames in the same run.
//!
//! - Tracking: each frame of a random motion fitted from the previous frame's true pose (a
//!   step of `--step` degrees), one thread: ours (`lm`, the tracking options), the previous
//!   voxel fit (`lm-voxels`) and the thesis's method, with the per-frame preparation each needs
//!   (silhouettes for ours; carving and the distance field for the voxel methods).
//! - From scratch: random poses fitted with no start, on both cores and on one (a rayon pool
//!   of one thread) — the ratio is what the second core buys.

use crate::eval::pipeline::{errors, Pipeline};
use crate::eval::random::{draw_in_view, random_motion};
use crate::inputs::{load_rig, HandArgs};
use crate::timing::{median, percentile};
use anyhow::Result;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Method, Observation};
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::rng::Rng;
use serde_json::{json, Value};
use std::time::Instant;

#[derive(clap::Args)]
#[command(
    after_help = "JSON (--json): {\"rig\", \"level\", \"step_deg\", \"frames\", \"tracking\": [{\"method\", \
\"fit_ms\" {median, p90}, \"prep_ms\" {median}, \"error_mm\" {median, p90}, \"ratio_to_lm\"}], \"tracking_two_threads\": {\"fit_ms\", \"error_mm\", \"speedup\"} (ours, views in parallel), \"scratch\": \
{\"poses\", \"two_threads_ms\" {median, p90}, \"one_thread_ms\" {median, p90}, \"speedup\", \"error_mm\" {median, p90}}}"
)]
pub struct Args {
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Octree level (the voxel methods fit it; ours uses it only to place its search).
    #[arg(long, default_value_t = 8)]
    pub level: u8,
    /// Joint change between the start and the frame fitted (degrees).
    #[arg(long, default_value_t = 15.0)]
    pub step: f64,
    /// Seed of the random motion and poses.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Random poses fitted from scratch (0: skip that part).
    #[arg(long, default_value_t = 12)]
    pub scratch: usize,
    #[command(flatten)]
    pub hand: HandArgs,
    #[arg(long)]
    pub json: bool,
}

fn stats(mut v: Vec<f64>) -> Value {
    v.sort_by(|a, b| a.total_cmp(b));
    json!({"median": median(&v), "p90": percentile(&v, 0.9)})
}

pub fn run(a: Args) -> Result<()> {
    let model = a.hand.model()?;
    let (rig, cams) = load_rig(&a.rig)?;
    let mut pipe = Pipeline::new(&model, cams.clone(), a.level, false)?;
    let sampler = PoseSampler::new(&model, Workspace::default());
    let kinds = PoseKind::DEFAULT;
    let (motion, _) = random_motion(&sampler, &mut pipe, &kinds, 5, a.seed, a.step)?;
    let frames = motion.frames(a.step, a.step / 4.0);
    let methods = [Method::Lm, Method::LmVoxels, Method::Thesis];
    let fitters = methods
        .iter()
        .map(|&m| {
            Fitter::new(
                &model,
                FitOptions {
                    fit_wrist: true,
                    // The fit itself; the shape test's cost is the shape section's.
                    shape_check: false,
                    ..FitOptions::tracking(m)
                },
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = methods.len();
    let (mut times, mut errs) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    let (mut sil_ms, mut voxel_ms) = (Vec::new(), Vec::new());
    // One thread for the tracking fits, as the rig's fit process has.
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    // And ours on two threads (its views evaluated in parallel), as the rig can run it.
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let (mut two_ms, mut two_err) = (Vec::new(), Vec::new());
    for w in frames.windows(2) {
        let (start, truth) = (&w[0].0, &w[1].0);
        let (_, carve, field) = pipe.observe(&model, truth)?;
        voxel_ms.push(carve + field);
        let t = Instant::now();
        let sil = Silhouettes::new(&pipe.fit_cameras, &pipe.masks);
        sil_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let field = CarvedField::new(&pipe.voxels);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        for (k, f) in fitters.iter().enumerate() {
            let t = Instant::now();
            let r = one.install(|| f.fit(&obs, start))?;
            times[k].push(t.elapsed().as_secs_f64() * 1e3);
            errs[k].push(errors(&model, &r.pose, truth).mean_mm);
            if k == 0 {
                let t = Instant::now();
                let r = two.install(|| f.fit(&obs, start))?;
                two_ms.push(t.elapsed().as_secs_f64() * 1e3);
                two_err.push(errors(&model, &r.pose, truth).mean_mm);
            }
        }
    }
    let lm_median = {
        let mut v = times[0].clone();
        v.sort_by(|a, b| a.total_cmp(b));
        median(&v)
    };
    let tracking: Vec<Value> = methods
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let fit = stats(times[k].clone());
            let prep = if *m == Method::Lm {
                stats(sil_ms.clone())
            } else {
                stats(voxel_ms.clone())
            };
            json!({
                "method": m.name(),
                "fit_ms": fit,
                "prep_ms": prep,
                "error_mm": stats(errs[k].clone()),
                "ratio_to_lm": crate::eval::num(&fit["median"]) / lm_median,
            })
        })
        .collect();
    // From scratch: the same poses on both cores and on one.
    let scratch = if a.scratch > 0 {
        let fitter = Fitter::new(&model, FitOptions::default())?;
        let (mut two, mut single, mut e) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..a.scratch {
            let kind = kinds[i % kinds.len()];
            let mut rng = Rng::fork(a.seed ^ 0x5343, i as u64);
            let (d, _) = draw_in_view(&sampler, &mut pipe, kind, &mut rng)?;
            pipe.observe(&model, &d.pose)?;
            let sil = Silhouettes::new(&pipe.fit_cameras, &pipe.masks);
            let field = CarvedField::new(&pipe.voxels);
            let obs = Observation {
                field: &field,
                silhouettes: Some(&sil),
            };
            let t = Instant::now();
            let r = fitter.fit_from_scratch(&obs)?;
            two.push(t.elapsed().as_secs_f64() * 1e3);
            e.push(errors(&model, &r.pose, &d.pose).mean_mm);
            let t = Instant::now();
            one.install(|| fitter.fit_from_scratch(&obs))?;
            single.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (t2, t1) = (stats(two), stats(single));
        let speedup = crate::eval::num(&t1["median"]) / crate::eval::num(&t2["median"]);
        json!({"poses": a.scratch, "two_threads_ms": t2, "one_thread_ms": t1, "speedup": speedup,
               "error_mm": stats(e)})
    } else {
        Value::Null
    };
    // The hand's shape in tracking: a slower motion (3° a frame, as the rig's), its own keys.
    let (slow, _) = random_motion(&sampler, &mut pipe, &kinds, 6, a.seed ^ 0x5348, 3.0)?;
    let shape = crate::bench_shape::run(&model, &mut pipe, &slow)?;
    let doc = json!({
        "rig": rig.name, "level": a.level, "step_deg": a.step, "frames": frames.len() - 1,
        "tracking": tracking, "scratch": scratch, "shape": shape,
        "tracking_two_threads": {
            "fit_ms": stats(two_ms.clone()),
            "error_mm": stats(two_err.clone()),
            "speedup": lm_median / median(&{ let mut v = two_ms.clone(); v.sort_by(|a, b| a.total_cmp(b)); v }),
        },
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "tracking fit from the previous frame's pose ({}° away), {} frames of a random motion (seed {}), rig {}, level {}, one thread, medians",
        a.step, frames.len() - 1, a.seed, rig.name, a.level
    );
    println!(
        "{:>10} {:>9} {:>9} {:>9} {:>11} {:>11} {:>9}",
        "method", "fit ms", "fit p90", "× ours", "error mm", "error p90", "prep ms"
    );
    for r in &tracking {
        println!(
            "{:>10} {:>9.2} {:>9.2} {:>8.1}x {:>11.2} {:>11.2} {:>9.2}",
            r["method"].as_str().unwrap_or(""),
            r["fit_ms"]["median"].as_f64().unwrap_or(f64::NAN),
            r["fit_ms"]["p90"].as_f64().unwrap_or(f64::NAN),
            r["ratio_to_lm"].as_f64().unwrap_or(f64::NAN),
            r["error_mm"]["median"].as_f64().unwrap_or(f64::NAN),
            r["error_mm"]["p90"].as_f64().unwrap_or(f64::NAN),
            r["prep_ms"]["median"].as_f64().unwrap_or(f64::NAN),
        );
    }
    println!("  prep: silhouettes for lm; carve + distance field for the voxel methods");
    let t2 = &doc["tracking_two_threads"];
    println!(
        "lm on two threads (views in parallel): {:.2} ms (p90 {:.2}) → {:.2}x one thread; error median {:.2} mm",
        t2["fit_ms"]["median"].as_f64().unwrap_or(f64::NAN),
        t2["fit_ms"]["p90"].as_f64().unwrap_or(f64::NAN),
        t2["speedup"].as_f64().unwrap_or(f64::NAN),
        t2["error_mm"]["median"].as_f64().unwrap_or(f64::NAN),
    );
    if !scratch.is_null() {
        let s = &scratch;
        println!(
            "from scratch, {} random poses: two threads {:.1} ms (p90 {:.1}), one thread {:.1} ms → {:.2}x; error median {:.2} mm, p90 {:.2} mm",
            s["poses"],
            crate::eval::num(&s["two_threads_ms"]["median"]),
            crate::eval::num(&s["two_threads_ms"]["p90"]),
            crate::eval::num(&s["one_thread_ms"]["median"]),
            crate::eval::num(&s["speedup"]),
            crate::eval::num(&s["error_mm"]["median"]),
            crate::eval::num(&s["error_mm"]["p90"]),
        );
    }
    crate::bench_shape::print(&doc["shape"]);
    println!("thesis (2003, level 7, 4 cameras): fitting 160 ms, voxel model 50 ms per frame (Table 3.5)");
    Ok(())
}
