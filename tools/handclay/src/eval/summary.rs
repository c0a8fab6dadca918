//! The summary of a set of fitted cases: per-kind medians, p90 and worst, and the confidence
//! table (how many good fits were flagged, how many wrong ones trusted) — what `eval random`,
//! `eval random --hands` and the online hands print and write.

use crate::timing::{median, percentile};
use handclay_fit::FitResult;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// Mean joint error bins of the confidence table (mm): good ≤ 3, wrong > 8.
pub const GOOD_MM: f64 = 3.0;
pub const WRONG_MM: f64 = 8.0;

/// The state of a fit as the confidence table counts it.
pub fn state_name(r: &FitResult) -> &'static str {
    if r.lost.is_some() {
        "lost"
    } else {
        "tracking"
    }
}

pub fn flagged(r: &FitResult) -> bool {
    r.lost.is_some()
}

fn stats(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    (
        median(&s),
        percentile(&s, 0.9),
        s.last().copied().unwrap_or(f64::NAN),
    )
}

/// Per-kind summary rows and the confidence table of a set of cases (each a JSON case row).
pub fn summarise(cases: &[Value]) -> (BTreeMap<String, Value>, Value, Value) {
    let mut by_kind: BTreeMap<String, Vec<&Value>> = BTreeMap::new();
    for c in cases {
        by_kind
            .entry(c["kind"].as_str().unwrap_or("?").to_string())
            .or_default()
            .push(c);
    }
    let row = |cs: &[&Value]| {
        let e: Vec<f64> = cs
            .iter()
            .map(|c| c["mean_joint_error_mm"].as_f64().unwrap_or(f64::NAN))
            .collect();
        let t: Vec<f64> = cs
            .iter()
            .map(|c| c["fit_ms"].as_f64().unwrap_or(f64::NAN))
            .collect();
        let (m, p90, worst) = stats(&e);
        let (tm, tp90, _) = stats(&t);
        json!({
            "n": cs.len(),
            "median_mm": m,
            "p90_mm": p90,
            "worst_mm": worst,
            "flagged": cs.iter().filter(|c| c["flagged"].as_bool() == Some(true)).count(),
            "fit_ms_median": tm,
            "fit_ms_p90": tp90,
        })
    };
    let per_kind = by_kind.iter().map(|(k, cs)| (k.clone(), row(cs))).collect();
    let all: Vec<&Value> = cases.iter().collect();
    let count = |lo: f64, hi: f64, flag: bool| {
        cases
            .iter()
            .filter(|c| {
                let e = c["mean_joint_error_mm"].as_f64().unwrap_or(f64::INFINITY);
                e > lo && e <= hi && (c["flagged"].as_bool() == Some(true)) == flag
            })
            .count()
    };
    let (gt, gf) = (
        count(f64::NEG_INFINITY, GOOD_MM, false),
        count(f64::NEG_INFINITY, GOOD_MM, true),
    );
    let (mt, mf) = (
        count(GOOD_MM, WRONG_MM, false),
        count(GOOD_MM, WRONG_MM, true),
    );
    let (wt, wf) = (
        count(WRONG_MM, f64::INFINITY, false),
        count(WRONG_MM, f64::INFINITY, true),
    );
    let ratio = |a: usize, b: usize| {
        if a + b == 0 {
            Value::Null
        } else {
            json!(a as f64 / (a + b) as f64)
        }
    };
    let confidence = json!({
        "good_mm": GOOD_MM,
        "wrong_mm": WRONG_MM,
        "good": gt + gf, "good_flagged": gf,
        "middle": mt + mf, "middle_flagged": mf,
        "wrong": wt + wf, "wrong_flagged": wf,
        "good_flagged_share": ratio(gf, gt),
        "wrong_flagged_share": ratio(wf, wt),
    });
    (per_kind, row(&all), confidence)
}

pub fn print_summary(per_kind: &BTreeMap<String, Value>, all: &Value, confidence: &Value) {
    println!(
        "{:8} {:>4} {:>9} {:>8} {:>9} {:>8} {:>10}",
        "kind", "n", "median mm", "p90 mm", "worst mm", "flagged", "fit ms p50"
    );
    let line = |name: &str, r: &Value| {
        println!(
            "{:8} {:>4} {:>9.2} {:>8.2} {:>9.2} {:>8} {:>10.1}",
            name,
            r["n"],
            r["median_mm"].as_f64().unwrap_or(f64::NAN),
            r["p90_mm"].as_f64().unwrap_or(f64::NAN),
            r["worst_mm"].as_f64().unwrap_or(f64::NAN),
            r["flagged"],
            r["fit_ms_median"].as_f64().unwrap_or(f64::NAN),
        )
    };
    for (k, r) in per_kind {
        line(k, r);
    }
    line("all", all);
    let c = confidence;
    let pct = |v: &Value| {
        v.as_f64()
            .map(|x| format!("{:.0} %", 100.0 * x))
            .unwrap_or_else(|| "—".into())
    };
    let n = |k: &str| c[k].as_u64().unwrap_or(0);
    println!("confidence (mean joint error against the state given):");
    println!("{:>14} {:>8} {:>8}", "", "trusted", "flagged");
    let (g, m) = (GOOD_MM, WRONG_MM);
    println!(
        "{:>14} {:>8} {:>8}   {} of good fits flagged",
        format!("≤ {g} mm"),
        n("good") - n("good_flagged"),
        n("good_flagged"),
        pct(&c["good_flagged_share"])
    );
    println!(
        "{:>14} {:>8} {:>8}",
        format!("{g}–{m} mm"),
        n("middle") - n("middle_flagged"),
        n("middle_flagged")
    );
    println!(
        "{:>14} {:>8} {:>8}   {} of wrong fits flagged",
        format!("> {m} mm"),
        n("wrong") - n("wrong_flagged"),
        n("wrong_flagged"),
        pct(&c["wrong_flagged_share"])
    );
}
