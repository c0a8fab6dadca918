//! `handclay bench fit`: one tracking fit (from the previous frame's true pose, 15° away) per
//! octree level, ours against the thesis's method in the same run, one thread.

use crate::eval::pipeline::Pipeline;
use crate::inputs::{load_rig, HandArgs};
use crate::timing::{median, percentile};
use anyhow::Result;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Method, Observation};
use handclay_geometry::hand::motion::Motion;
use serde_json::json;
use std::time::Instant;

#[derive(clap::Args)]
#[command(
    after_help = "JSON (--json): {\"rig\", \"step_deg\", \"frames\", \"levels\": [{\"level\", \"lm_ms\" {median, p90}, \
\"thesis_ms\" {median, p90}, \"speedup\", \"lm_error_mm\", \"thesis_error_mm\", \"carve_ms\", \"field_ms\"}]}"
)]
pub struct Args {
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    #[arg(long, value_delimiter = ',', default_values_t = [6u8, 7, 8, 9])]
    pub levels: Vec<u8>,
    /// Joint change between the start and the frame fitted (degrees).
    #[arg(long, default_value_t = 15.0)]
    pub step: f64,
    #[command(flatten)]
    pub hand: HandArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let model = a.hand.model()?;
    let frames = Motion::manipulation(&model).frames(a.step, a.step / 4.0);
    let (rig, cams) = load_rig(&a.rig)?;
    let mut rows = Vec::new();
    for &level in &a.levels {
        let mut pipe = Pipeline::new(&model, cams.clone(), level, false)?;
        // The tracking configuration of `eval track`: no search, no held-wrist stage.
        let ours = Fitter::new(
            &model,
            FitOptions {
                hold_wrist_first: false,
                ..FitOptions::default()
            },
        )?;
        let thesis = Fitter::new(
            &model,
            FitOptions {
                method: Method::Thesis,
                ..FitOptions::default()
            },
        )?;
        let (mut t_lm, mut t_th, mut e_lm, mut e_th, mut carve, mut field_ms) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        for w in frames.windows(2) {
            let (start, truth) = (&w[0].0, &w[1].0);
            let (_, c, f) = pipe.observe(&model, truth)?;
            carve.push(c);
            let t = Instant::now();
            let field = CarvedField::new(&pipe.voxels);
            let sil = Silhouettes::new(&cams, &pipe.masks);
            let prep = t.elapsed().as_secs_f64() * 1e3;
            field_ms.push(f + prep);
            let obs = Observation {
                field: &field,
                silhouettes: Some(&sil),
            };
            for (fitter, times, errs) in [
                (&ours, &mut t_lm, &mut e_lm),
                (&thesis, &mut t_th, &mut e_th),
            ] {
                let t = Instant::now();
                let r = fitter.fit(&obs, start)?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                errs.push(crate::eval::pipeline::errors(&model, &r.pose, truth).mean_mm);
            }
        }
        let st = |v: &mut Vec<f64>| {
            v.sort_by(|a, b| a.total_cmp(b));
            json!({"median": median(v), "p90": percentile(v, 0.9)})
        };
        let (lm, th) = (st(&mut t_lm), st(&mut t_th));
        let speedup = th["median"].as_f64().unwrap() / lm["median"].as_f64().unwrap();
        rows.push(json!({
            "level": level,
            "lm_ms": lm,
            "thesis_ms": th,
            "speedup": speedup,
            "lm_error_mm": st(&mut e_lm)["median"],
            "thesis_error_mm": st(&mut e_th)["median"],
            "carve_ms": st(&mut carve)["median"],
            "field_ms": st(&mut field_ms)["median"],
        }));
    }
    let doc =
        json!({"rig": rig.name, "step_deg": a.step, "frames": frames.len() - 1, "levels": rows});
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "one tracking fit from the previous frame ({}° away), {} frames of the scripted motion, rig {}, one thread, medians",
        a.step,
        frames.len() - 1,
        rig.name
    );
    println!(
        "{:>5} {:>10} {:>10} {:>12} {:>10} {:>11} {:>13} {:>9} {:>13}",
        "level",
        "lm ms",
        "lm p90",
        "thesis ms",
        "ratio",
        "lm err mm",
        "thesis err mm",
        "carve ms",
        "field+prep ms"
    );
    for r in doc["levels"].as_array().unwrap() {
        println!(
            "{:>5} {:>10.2} {:>10.2} {:>12.2} {:>9.2}x {:>11.2} {:>13.2} {:>9.2} {:>13.2}",
            r["level"],
            r["lm_ms"]["median"].as_f64().unwrap(),
            r["lm_ms"]["p90"].as_f64().unwrap(),
            r["thesis_ms"]["median"].as_f64().unwrap(),
            r["speedup"].as_f64().unwrap(),
            r["lm_error_mm"].as_f64().unwrap(),
            r["thesis_error_mm"].as_f64().unwrap(),
            r["carve_ms"].as_f64().unwrap(),
            r["field_ms"].as_f64().unwrap()
        );
    }
    println!("thesis (2003, level 7, 4 cameras): fitting 160 ms, voxel model 50 ms per frame (Table 3.5)");
    Ok(())
}
