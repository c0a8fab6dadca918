//! `handclay bench fit`'s shape section: what the hand's shape costs a tracking fit, on the
//! same frames of a random motion in the same run, one thread, interleaved per frame:
//! the tracker with no shape test (today's before issue 19), with the model-mismatch test, and
//! with the test and the online calibration (as the rig runs it: the local fits on the frame,
//! the calibration's batches on a worker — here timed apart, off the frame).

use crate::eval::pipeline::Pipeline;
use crate::timing::{median, percentile};
use anyhow::Result;
use handclay_fit::fitter::Fitter;
use handclay_fit::shape::online::run_batch;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Method, Observation};
use handclay_geometry::hand::motion::Motion;
use handclay_geometry::hand::HandModel;
use serde_json::{json, Value};
use std::time::Instant;

fn stats(mut v: Vec<f64>) -> Value {
    v.sort_by(|a, b| a.total_cmp(b));
    json!({"median": median(&v), "p90": percentile(&v, 0.9), "n": v.len()})
}

/// Tracks `motion`'s frames (3° a frame) with the three trackers; returns the section's JSON.
pub fn run(model: &HandModel, pipe: &mut Pipeline, motion: &Motion) -> Result<Value> {
    let frames = motion.frames(3.0, 4.0);
    let opts = |check: bool| FitOptions {
        shape_check: check,
        ..FitOptions::tracking(Method::Lm)
    };
    let mut plain = Tracker::new(Fitter::new(model, opts(false))?);
    let mut tested = Tracker::new(Fitter::new(model, opts(true))?);
    let mut calibrated = Tracker::new(Fitter::new(model, opts(true))?);
    calibrated.calibrate_online();
    for t in [&mut plain, &mut tested, &mut calibrated] {
        t.seed(frames[0].0);
    }
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (mut a, mut b, mut c, mut batch_ms) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut trusted = [0usize; 3];
    for (truth, _) in frames.iter().skip(1) {
        pipe.observe(model, truth)?;
        let sil = Silhouettes::new(&pipe.fit_cameras, &pipe.masks);
        let field = CarvedField::new(&pipe.voxels);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        for (k, (t, out)) in [
            (&mut plain, &mut a),
            (&mut tested, &mut b),
            (&mut calibrated, &mut c),
        ]
        .into_iter()
        .enumerate()
        {
            let t0 = Instant::now();
            let r = one.install(|| t.step_local(&obs))?;
            out.push(t0.elapsed().as_secs_f64() * 1e3);
            trusted[k] += r.lost.is_none() as usize;
        }
        if let Some(job) = calibrated.take_batch_job() {
            let t0 = Instant::now();
            let r = run_batch(&calibrated.fitter.ctx, &job)?;
            batch_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            calibrated.adopt_batch(r);
        }
    }
    let m = |v: &Vec<f64>| {
        let mut s = v.clone();
        s.sort_by(|x, y| x.total_cmp(y));
        median(&s)
    };
    let base = m(&a);
    let cal = calibrated
        .calibration
        .as_ref()
        .map(|c| (c.batches, c.settled_at, c.keyframes()));
    Ok(json!({
        "frames": a.len(),
        "no_test_ms": stats(a.clone()),
        "test_ms": stats(b.clone()),
        "calibrating_ms": stats(c.clone()),
        "test_extra_ms": m(&b) - base,
        "calibrating_extra_ms": m(&c) - base,
        "test_ratio": m(&b) / base,
        "calibrating_ratio": m(&c) / base,
        "trusted": {"no_test": trusted[0], "test": trusted[1], "calibrating": trusted[2]},
        "batches": cal.map(|c| c.0),
        "settled_after_frames": cal.and_then(|c| c.1),
        "batch_ms": stats(batch_ms),
    }))
}

pub fn print(s: &Value) {
    let n = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "the hand's shape in tracking ({} frames of the motion, 3° a frame, one thread; the shipped hand in front of the cameras):",
        s["frames"]
    );
    println!(
        "  fit per frame, median: no shape test {:.2} ms; with the model-mismatch test {:.2} ms (+{:.2}, {:.2}x); with the test and online calibration {:.2} ms (+{:.2}, {:.2}x)",
        n(&s["no_test_ms"]["median"]),
        n(&s["test_ms"]["median"]),
        n(&s["test_extra_ms"]),
        n(&s["test_ratio"]),
        n(&s["calibrating_ms"]["median"]),
        n(&s["calibrating_extra_ms"]),
        n(&s["calibrating_ratio"]),
    );
    println!(
        "  calibration batches (a worker's, off the frame): {} of median {:.0} ms; trusted frames {} / {} / {}",
        s["batches"],
        n(&s["batch_ms"]["median"]),
        s["trusted"]["no_test"],
        s["trusted"]["test"],
        s["trusted"]["calibrating"],
    );
}
