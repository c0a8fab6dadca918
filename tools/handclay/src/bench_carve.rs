//! `handclay bench carve`: the thesis's Table 3.4 reproduced in one run, our summed-area
//! variants beside it, the dense look-up-table carve as the baseline a user would write, and
//! map, table and distance-field costs — on a rendered pose or on any scene's silhouettes.

use crate::inputs::{load_rig, HandArgs, PoseArgs};
use crate::timing::{median, time_ms};
use anyhow::{bail, Result};
use clap::Args as ClapArgs;
use handclay_carve::DenseCarver;
use handclay_carve::{CarveConfig, Carver, Octree, ProjectionTable, Variant, VoxelModel};
use handclay_geometry::sim::SimRig;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(ClapArgs)]
#[command(after_help = "\
JSON (--json): {\"rig\", \"pose\", \"cameras\", \"repeat\", \"map_build_ms\" (median, all views: bounding \
boxes + signed half distance maps), \"scan_prep_ms\" (bounding boxes + pixel copy, for the scan variants), \
\"rows\": [{\"level\", \"variant\", \"carve_ms\" (median, maps already built), \"carve_with_maps_ms\" \
(median, preparing the silhouettes included), \"two_threads_ms\", \"two_threads_with_maps_ms\" (ours only: \
Carver::carve_into_parallel on two threads), \"ratio\" (carve_ms / no speed-up's), \"thesis_ms\", \
\"thesis_ratio\", \"tested\", \"black\", \"gray\", \"table_bytes\" (lazily built pages after the runs), \
\"full_table_bytes\" (the thesis's complete table)}], \"dense\": [{\"level\", \"cell_mm\", \"voxels\", \
\"dense_ms\" (median carve, its table built beforehand), \"table_build_ms\", \"inside\", \"ours_ms\" \
(summed areas, preparing the silhouettes included), \"speedup\" (dense_ms / ours_ms), \"violations\" \
(voxels where the dense model is not between our inner and outer models: 0 expected)} or \
{\"level\", \"skipped\"}], \"field\": [{\"level\", \"build_ms\", \"band\", \"query_ns\" (outer_distance + \
inner_depth, per query), \"cells\"}]}. Times are wall-clock on one thread, warm, medians.

Any scene: --silhouettes DIR (<camera name>.png per camera of --rig) with --side and --centre for \
the root cube; e.g. a hand-sized scene at 1 mm cells in a 256 mm cube: --side 256 --centre X Y Z \
--level 8.")]
pub struct Args {
    /// Rig (the thesis's Table 3.4 used its 4 cameras).
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    #[command(flatten)]
    pub hand: HandArgs,
    #[command(flatten)]
    pub pose: PoseArgs,
    /// Octree levels, comma-separated.
    #[arg(
        long,
        alias = "level",
        default_value = "6,7,8,9",
        value_delimiter = ','
    )]
    pub levels: Vec<u8>,
    /// Folder with <camera name>.png per camera of the rig: carve these instead of rendering
    /// --pose.
    #[arg(long)]
    pub silhouettes: Option<PathBuf>,
    /// Root cube side (mm); with --level, the cell is side / 2^level.
    #[arg(long, default_value_t = 512.0)]
    pub side: f64,
    /// Root cube centre (mm).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], default_values_t = [0.0, 0.0, 0.0], allow_negative_numbers = true)]
    pub centre: Vec<f64>,
    /// Largest dense look-up table (MB) the baseline may build; levels needing more skip it.
    #[arg(long, default_value_t = 1200)]
    pub dense_max_mb: u64,
    /// Timed runs per case (after one warm-up run that also fills the lazy tables).
    #[arg(long, default_value_t = 31)]
    pub repeat: usize,
    /// Distance-field band (cells) measured.
    #[arg(long, default_value_t = 16)]
    pub band: u32,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Table 3.4 of the thesis (ms, 4 views, 2003 hardware): no speed-up, maps, tables, both.
fn thesis_ms(level: u8) -> Option<[f64; 4]> {
    match level {
        6 => Some([112.0, 101.0, 54.0, 36.0]),
        7 => Some([473.0, 366.0, 207.0, 185.0]),
        _ => None,
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut a = a;
    if a.pose.pose == "flat" && a.pose.poses.is_none() {
        // A posed hand is a fairer load than the flat one; Pose-H flexes every finger.
        a.pose.pose = "Pose-H".into();
    }
    let (rig, cams) = load_rig(&a.rig)?;
    let (pose_name, masks) = match &a.silhouettes {
        Some(dir) => (
            format!("silhouettes {}", dir.display()),
            crate::carve::read_silhouettes(dir, &rig.name, &cams)?,
        ),
        None => {
            let model = a.hand.model()?;
            let (pose_name, pose) = a.pose.resolve(&model)?;
            let mut sim = SimRig::new(&model, cams.clone(), 2);
            let mut masks = Vec::new();
            sim.render(&model, &pose, &mut masks);
            (format!("pose {pose_name}"), masks)
        }
    };
    let root = CarveConfig {
        centre: [a.centre[0], a.centre[1], a.centre[2]],
        side: a.side,
        ..Default::default()
    };
    // The root cube and the silhouettes are checked once here, with a clear error.
    Carver::new(&cams, root.clone())?.set_silhouettes(&masks)?;
    for &l in &a.levels {
        if l > handclay_carve::MAX_LEVEL {
            bail!("--levels: {l} is above {}", handclay_carve::MAX_LEVEL);
        }
    }
    let rep = a.repeat.max(1);
    // Silhouette preparation: maps (map variants) and pixel copies (scan variants).
    let prep = |v: Variant| -> Result<f64> {
        let mut c = Carver::new(
            &cams,
            CarveConfig {
                variant: v,
                ..root.clone()
            },
        )?;
        Ok(median(&time_ms(rep, || {
            c.set_silhouettes(&masks).expect("checked masks")
        })))
    };
    let map_ms = prep(Variant::Maps)?;
    let sums_ms = prep(Variant::Sums)?;
    let scan_ms = prep(Variant::Plain)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let mut rows = Vec::new();
    for &level in &a.levels {
        let mut base = f64::NAN;
        let mut first: Option<Octree> = None;
        for (vi, v) in Variant::ALL.into_iter().enumerate() {
            let cfg = CarveConfig {
                level,
                variant: v,
                ..root.clone()
            };
            let mut c = Carver::new(&cams, cfg)?;
            c.set_silhouettes(&masks)?;
            let mut o = Octree::default();
            let t = time_ms(rep, || {
                c.carve_into(&mut o).expect("prepared");
            });
            let tw = time_ms(rep.div_ceil(3), || {
                c.set_silhouettes(&masks).expect("checked masks");
                c.carve_into(&mut o).expect("prepared");
            });
            let s = c.last_stats();
            // Ours also on both cores (a parallel carve; the maps stay sequential).
            let (two, two_maps) = if v.is_thesis() {
                (None, None)
            } else {
                let mut p = Octree::default();
                let t2 = time_ms(rep, || {
                    pool.install(|| c.carve_into_parallel(&mut p))
                        .expect("prepared");
                });
                let t2w = time_ms(rep.div_ceil(3), || {
                    c.set_silhouettes(&masks).expect("checked masks");
                    pool.install(|| c.carve_into_parallel(&mut p))
                        .expect("prepared");
                });
                if p != o {
                    bail!("level {level}: {} on two threads differs", v.name());
                }
                (Some(median(&t2)), Some(median(&t2w)))
            };
            match &first {
                None => first = Some(o.clone()),
                Some(f) if *f != o => bail!("level {level}: {} differs from no speed-up", v.name()),
                _ => {}
            }
            let ms = median(&t);
            if vi == 0 {
                base = ms;
            }
            let th = thesis_ms(level).filter(|_| v.is_thesis());
            rows.push(json!({
                "level": level,
                "variant": v.name(),
                "carve_ms": ms,
                "carve_with_maps_ms": median(&tw),
                "two_threads_ms": two,
                "two_threads_with_maps_ms": two_maps,
                "ratio": ms / base,
                "thesis_ms": th.map(|t| t[vi]),
                "thesis_ratio": th.map(|t| t[vi] / t[0]),
                "tested": s.tested,
                "black": s.black,
                "gray": s.gray,
                "table_bytes": if v.uses_tables() { c.table().bytes() } else { 0 },
                "full_table_bytes": ProjectionTable::full_bytes(cams.len(), level as u32),
            }));
        }
    }
    // The dense look-up-table carve at each level, against ours (summed areas, maps included).
    let mut dense = Vec::new();
    for &level in &a.levels {
        let cfg = CarveConfig {
            level,
            ..root.clone()
        };
        let bytes = DenseCarver::table_bytes(cams.len(), level);
        if bytes > a.dense_max_mb << 20 {
            dense.push(json!({
                "level": level,
                "skipped": format!("its table would take {} MB (--dense-max-mb {})", bytes >> 20, a.dense_max_mb),
            }));
            continue;
        }
        let t = Instant::now();
        let d = DenseCarver::new(&cams, &cfg, u64::MAX)?;
        let table_build_ms = t.elapsed().as_secs_f64() * 1e3;
        let mut grid = Vec::new();
        let mut inside = 0;
        let dt = time_ms(rep.div_ceil(6).max(3), || {
            inside = d.carve(&masks, &mut grid).expect("checked masks");
        });
        let mut c = Carver::new(&cams, cfg)?;
        let octree = c.carve(&masks)?;
        let violations = d.check_between(&grid, &octree);
        let ours = rows
            .iter()
            .find(|r| r["level"] == level && r["variant"] == Variant::Sums.name())
            .and_then(|r| r["carve_with_maps_ms"].as_f64())
            .unwrap_or(f64::NAN);
        let dense_ms = median(&dt);
        dense.push(json!({
            "level": level,
            "cell_mm": a.side / (1u64 << level) as f64,
            "voxels": (d.n as u64).pow(3),
            "dense_ms": dense_ms,
            "table_build_ms": table_build_ms,
            "table_bytes": bytes,
            "inside": inside,
            "ours_ms": ours,
            "speedup": dense_ms / ours,
            "violations": violations,
        }));
    }
    // Distance field: grids + both transforms, and query cost.
    let mut field = Vec::new();
    for &level in &a.levels {
        let cfg = CarveConfig {
            level,
            ..root.clone()
        };
        let mut c = Carver::new(&cams, cfg)?;
        let octree = c.carve(&masks)?;
        let mut vm = VoxelModel::new(octree.clone())?;
        let grid_ms = median(&time_ms(rep.div_ceil(3), || {
            vm.update(octree.clone(), handclay_carve::DEFAULT_MAX_GRID_CELLS)
                .expect("fits");
        }));
        let build_ms = median(&time_ms(rep.div_ceil(3), || vm.build_field(a.band)));
        // Query points: a lattice around the model's box, as a fit would probe near the surface.
        let s = vm.cell_size();
        let o = vm.cell_min(vm.lo.map(|v| v as i64));
        let d = vm.dims.map(|v| v as f64 * s);
        let pts: Vec<_> = (0..4000)
            .map(|k| {
                let h = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                let f = |sh: u32| ((h >> sh) & 0xffff) as f64 / 65535.0 * 1.2 - 0.1;
                o + nalgebra::Vector3::new(f(0) * d[0], f(16) * d[1], f(32) * d[2])
            })
            .collect();
        let mut acc = 0.0;
        let t = Instant::now();
        let n_rep = 20;
        for _ in 0..n_rep {
            for p in &pts {
                acc += vm.outer_distance(p).map_or(0.0, |n| n.distance);
                acc += vm.inner_depth(p).distance;
            }
        }
        let q_ns = t.elapsed().as_secs_f64() * 1e9 / (n_rep * pts.len()) as f64;
        let (fo, fi) = vm.field().map(|f| f.cells()).unwrap_or((0, 0));
        field.push(json!({
            "level": level, "grid_ms": grid_ms, "build_ms": build_ms, "band": a.band,
            "query_ns": q_ns, "cells": [fo, fi], "check": acc,
        }));
    }
    let doc = json!({
        "rig": rig.name, "pose": pose_name, "cameras": cams.len(), "repeat": rep,
        "map_build_ms": map_ms, "sums_build_ms": sums_ms, "scan_prep_ms": scan_ms, "rows": rows,
        "dense": dense, "field": field, "side_mm": a.side, "centre_mm": a.centre,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "Table 3.4 reproduced: rig {} ({} cameras {}x{}), {pose_name}, root cube {} mm at {:?}, median of {rep} runs, one thread",
        rig.name,
        cams.len(),
        cams[0].width,
        cams[0].height,
        a.side,
        a.centre
    );
    println!(
        "silhouette preparation per frame: half distance maps {map_ms:.3} ms, summed-area tables {sums_ms:.3} ms, pixel copies (scan variants) {scan_ms:.3} ms"
    );
    println!(
        "{:>5} {:>14} {:>10} {:>7} {:>10} {:>10} {:>8} {:>9} {:>10} {:>10} {:>10}",
        "level",
        "variant",
        "carve ms",
        "ratio",
        "+maps ms",
        "2 threads",
        "thesis",
        "th.ratio",
        "tested",
        "table MB",
        "full MB"
    );
    for r in &rows {
        println!(
            "{:>5} {:>14} {:>10.3} {:>7.2} {:>10.3} {:>10} {:>8} {:>9} {:>10} {:>10.1} {:>10.0}",
            r["level"],
            r["variant"].as_str().unwrap_or(""),
            r["carve_ms"].as_f64().unwrap_or(f64::NAN),
            r["ratio"].as_f64().unwrap_or(f64::NAN),
            r["carve_with_maps_ms"].as_f64().unwrap_or(f64::NAN),
            r["two_threads_with_maps_ms"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.3}")),
            r["thesis_ms"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.0}")),
            r["thesis_ratio"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.2}")),
            r["tested"],
            r["table_bytes"].as_f64().unwrap_or(0.0) / 1048576.0,
            r["full_table_bytes"].as_f64().unwrap_or(0.0) / 1048576.0,
        );
    }
    println!(
        "against the dense look-up-table carve (a voxel's centre in every view, its pixel per view precomputed: the numpy way, in Rust):"
    );
    for d in &dense {
        if let Some(why) = d["skipped"].as_str() {
            println!("  level {}: skipped, {why}", d["level"]);
            continue;
        }
        println!(
            "  level {} ({:.2} mm cells, {}³ voxels): dense {:.2} ms (table {:.0} MB, built in {:.0} ms), ours {:.3} ms with maps -> {:.0}x; {} voxels inside, {} outside our inner..outer models",
            d["level"],
            d["cell_mm"].as_f64().unwrap_or(f64::NAN),
            1u64 << d["level"].as_u64().unwrap_or(0),
            d["dense_ms"].as_f64().unwrap_or(f64::NAN),
            d["table_bytes"].as_f64().unwrap_or(0.0) / 1048576.0,
            d["table_build_ms"].as_f64().unwrap_or(f64::NAN),
            d["ours_ms"].as_f64().unwrap_or(f64::NAN),
            d["speedup"].as_f64().unwrap_or(f64::NAN),
            d["inside"],
            d["violations"],
        );
    }
    println!("distance field (band {} cells): grid fill, both transforms, query (outer_distance + inner_depth)", a.band);
    for f in &field {
        println!(
            "  level {}: grid {:.3} ms, field {:.3} ms over {} + {} cells, {:.0} ns per query pair",
            f["level"],
            f["grid_ms"].as_f64().unwrap_or(0.0),
            f["build_ms"].as_f64().unwrap_or(0.0),
            f["cells"][0],
            f["cells"][1],
            f["query_ns"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}
