//! `handclay bench geometry`: posing the skin and rendering silhouettes, each against the
//! baseline it replaces, measured in the same run.
//! - posing: FK + control points + the precomputed sparse d = A·p, against the thesis's way of
//!   re-running the subdivision from the posed lattice every time (§5.5);
//! - rendering: the span rasteriser against a textbook per-pixel test over each triangle's box.

use crate::inputs::{load_rig, HandArgs};
use crate::timing::{median, time_ms};
use anyhow::Result;
use handclay_config::pose::PoseFile;
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::raster::{project_all, quads_to_triangles};
use handclay_geometry::sim::SimRig;
use handclay_geometry::subdivision::subdivide;
use serde_json::json;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    #[command(flatten)]
    pub hand: HandArgs,
    /// Timed runs per figure (medians are reported).
    #[arg(long, default_value_t = 200)]
    pub repeat: usize,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The textbook rasteriser: every pixel centre of a triangle's bounding box tested by edge functions.
fn render_naive(
    cam: &Camera,
    pts: &[handclay_geometry::Point],
    tris: &[[u32; 3]],
    proj: &mut Vec<[f64; 3]>,
    mask: &mut Mask,
) {
    project_all(cam, pts, proj);
    mask.data.iter_mut().for_each(|v| *v = 0);
    let (w, h) = (cam.width as i64, cam.height as i64);
    for t in tris {
        let p = t.map(|i| {
            let q = proj[i as usize];
            (q[0] / q[2], q[1] / q[2])
        });
        let area = (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[1].1 - p[0].1) * (p[2].0 - p[0].0);
        if area == 0.0 {
            continue;
        }
        let x0 = (p.iter().map(|q| q.0).fold(f64::MAX, f64::min).floor() as i64).max(0);
        let x1 = (p.iter().map(|q| q.0).fold(f64::MIN, f64::max).ceil() as i64).min(w - 1);
        let y0 = (p.iter().map(|q| q.1).fold(f64::MAX, f64::min).floor() as i64).max(0);
        let y1 = (p.iter().map(|q| q.1).fold(f64::MIN, f64::max).ceil() as i64).min(h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let c = (x as f64 + 0.5, y as f64 + 0.5);
                let e = |a: (f64, f64), b: (f64, f64)| {
                    ((b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)) * area.signum()
                };
                if e(p[0], p[1]) >= 0.0 && e(p[1], p[2]) >= 0.0 && e(p[2], p[0]) >= 0.0 {
                    mask.data[(y * w + x) as usize] = 255;
                }
            }
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let model: HandModel = a.hand.model()?;
    let poses: Vec<HandPose> = PoseFile::thesis()
        .pose
        .iter()
        .map(|e| HandPose::from_entry(&model.spec, e, model.coupled))
        .collect();
    let mut posing = Vec::new();
    for level in [1usize, 2] {
        let mut out = model.pose(&poses[0], level);
        let mut k = 0;
        let ours = median(&time_ms(a.repeat, || {
            k = (k + 1) % poses.len();
            model.pose_into(&poses[k], level, &mut out);
        }));
        let rebuild = median(&time_ms(a.repeat.min(50), || {
            k = (k + 1) % poses.len();
            model.pose_into(&poses[k], 0, &mut out);
            let lattice = model.lattice_mesh(&out);
            std::hint::black_box(subdivide(&lattice, level).expect("closed lattice"));
        }));
        posing.push(json!({
            "level": level,
            "quads": model.faces(level).len(),
            "points": model.subdivisions[level].n_points(),
            "sparse_ms": ours,
            "rebuild_ms": rebuild,
            "speedup": rebuild / ours,
        }));
    }
    let (rig, cams) = load_rig(&a.rig)?;
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let mut masks = Vec::new();
    let mut k = 0;
    let frame = median(&time_ms(a.repeat, || {
        k = (k + 1) % poses.len();
        sim.render(&model, &poses[k], &mut masks);
    }));
    let tris = quads_to_triangles(model.faces(2));
    let mut proj = Vec::new();
    let mut naive_masks: Vec<Mask> = cams.iter().map(|c| Mask::new(c.width, c.height)).collect();
    let mut out = model.pose(&poses[0], 2);
    let naive = median(&time_ms(a.repeat.min(50), || {
        k = (k + 1) % poses.len();
        model.pose_into(&poses[k], 2, &mut out);
        for (c, m) in cams.iter().zip(naive_masks.iter_mut()) {
            render_naive(c, &out.surface, &tris, &mut proj, m);
        }
    }));
    // Both renderers must agree, or the comparison means nothing.
    sim.render(&model, &poses[k], &mut masks);
    let differ: usize = masks
        .iter()
        .zip(&naive_masks)
        .map(|(m, n)| m.data.iter().zip(&n.data).filter(|(x, y)| x != y).count())
        .sum();
    let pixels = cams
        .iter()
        .map(|c| format!("{}x{}", c.width, c.height))
        .collect::<Vec<_>>()
        .join(", ");
    let render = json!({
        "rig": rig.name,
        "cameras": cams.len(),
        "images": pixels,
        "surface_quads": model.faces(2).len(),
        "frame_ms": frame,
        "frames_per_s": 1e3 / frame,
        "naive_frame_ms": naive,
        "speedup": naive / frame,
        "pixels_differing_from_naive": differ,
    });
    let doc = json!({"repeat": a.repeat, "threads": 1, "posing": posing, "render": render});
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "posing the hand (FK + lattice + d = A·p), median of {} runs, one thread",
        a.repeat
    );
    println!(
        "{:>6} {:>6} {:>7} {:>12} {:>16} {:>8}",
        "level", "quads", "points", "sparse ms", "rebuild ms (§5.5)", "ratio"
    );
    for p in &posing {
        println!(
            "{:>6} {:>6} {:>7} {:>12.4} {:>16.4} {:>7.0}x",
            p["level"],
            p["quads"],
            p["points"],
            crate::eval::num(&p["sparse_ms"]),
            crate::eval::num(&p["rebuild_ms"]),
            crate::eval::num(&p["speedup"])
        );
    }
    println!(
        "\nsilhouettes: rig {} ({} cameras, {}), surface {} quads, one thread",
        rig.name,
        cams.len(),
        render["images"].as_str().unwrap(),
        render["surface_quads"]
    );
    println!(
        "  span rasteriser  {:.3} ms/frame = {:.0} frames/s\n  per-pixel boxes  {:.3} ms/frame ({:.1}x slower); masks differ in {} pixels",
        frame,
        1e3 / frame,
        naive,
        naive / frame,
        differ
    );
    Ok(())
}
