//! `handclay clay …` and `handclay bench clay`: the virtual clay driven by scripted hand motion.

use crate::preview::{draw_skeleton, view_camera};
use anyhow::{bail, Context, Result};
use handclay_clay::benchmark::{locality, median, DensePseudoInverse, Locality, Scenario};
use handclay_clay::export::{self, Format};
use handclay_clay::sequence::Sequence;
use handclay_clay::volume::VolumeClay;
use handclay_clay::{session, Clay, ClayConfig, Primitive};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Rgb;
use handclay_geometry::raster::{quads_to_triangles, ShadedView};
use handclay_geometry::Point;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Subcommand)]
pub enum ClayCmd {
    /// Scripted hand motion sculpting the clay: final mesh (OBJ/PLY/STL), session, PNG frames.
    Demo(DemoArgs),
    /// Export a saved clay session's surface.
    Export(ExportArgs),
    /// A PNG of a clay mesh (an exported OBJ, e.g. the rig's): two shaded views.
    Render(RenderArgs),
    /// Is a mesh (OBJ, PLY or STL, any exporter's) a solid: closed, 2-manifold, oriented, free
    /// of self-intersection? With its volume, folds and thinnest wall. Exits 1 when it is not.
    Check(CheckArgs),
    /// Change a running rig's clay tool or potter's wheel (`--tool palm --wheel 20`).
    Set(crate::clay_set::SetArgs),
}

#[derive(clap::Args)]
pub struct CheckArgs {
    /// The mesh: .obj, .ply or .stl.
    mesh: PathBuf,
    /// One JSON document on stdout instead of the text report.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct RenderArgs {
    /// A mesh: .obj, .ply or .stl (`handclay rig --export F.obj`, `clay demo`'s clay.obj).
    mesh: PathBuf,
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Mode {
    /// Fingertip spheres and finger cylinders pressing and dragging on the top face.
    Fingers,
    /// The palm as a spatula chamfering two edges.
    Palm,
    /// Potter's wheel: the clay turns 2° a step while the fingers cut a round band.
    Wheel,
}

#[derive(clap::Args)]
pub struct DemoArgs {
    #[arg(long, value_enum, default_value = "fingers")]
    mode: Mode,
    /// Steps to resample the sequence to (default: the sequence's own count).
    #[arg(long)]
    steps: Option<usize>,
    #[arg(long)]
    out: PathBuf,
    /// One JSON document on stdout instead of the text report.
    #[arg(long)]
    json: bool,
    /// A pose sequence file instead of the mode's shipped one (config/sequences/clay-*.toml).
    #[arg(long)]
    sequence: Option<PathBuf>,
    /// A clay config file instead of the embedded config/clay/default.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Keep the clay's volume constant.
    #[arg(long)]
    constant_volume: bool,
    /// PNG frames to write (evenly spread, the last one is the final state).
    #[arg(long, default_value_t = 8)]
    frames: usize,
    /// Which clay: the thesis's Catmull–Clark surface deformed by direct FFD, or the
    /// volumetric clay (a signed distance grid: keeps its volume, cannot fold; its session is
    /// session.hcvol, binary).
    #[arg(long, value_enum, default_value = "surface")]
    kind: Kind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    Surface,
    Volume,
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// A session file written by `handclay clay demo`: session.json (the surface clay) or
    /// session.hcvol (the volumetric clay).
    session: PathBuf,
    #[arg(long, value_parser = ["obj", "ply", "stl"])]
    format: String,
    out: PathBuf,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    #[arg(long)]
    json: bool,
    /// Timed runs per size (medians are reported).
    #[arg(long, default_value_t = 41)]
    repeat: usize,
}

fn check(a: CheckArgs) -> Result<()> {
    let mesh = handclay_clay::import::read(&a.mesh)?;
    if mesh.faces.is_empty() {
        bail!("{}: no faces: not a mesh", a.mesh.display());
    }
    let c = handclay_geometry::solid::check(&mesh);
    if a.json {
        let mut v = serde_json::to_value(&c)?;
        v["solid"] = c.is_solid().into();
        println!("{v}");
    } else {
        let yes = |b: bool| if b { "yes" } else { "NO" };
        println!(
            "{}: {} vertices, {} faces ({} triangles)",
            a.mesh.display(),
            c.vertices,
            c.faces,
            c.triangles
        );
        if c.invalid > 0 {
            println!(
                "  {} vertices or faces are not valid (non-finite, or an index out of range)",
                c.invalid
            );
        } else {
            println!(
                "  closed {} ({} boundary, {} non-manifold edges) | 2-manifold vertices {} ({} not) | oriented {}",
                yes(c.closed),
                c.boundary_edges,
                c.non_manifold_edges,
                yes(c.non_manifold_vertices == 0),
                c.non_manifold_vertices,
                yes(c.oriented)
            );
            println!(
                "  self-intersecting triangles {} | folded edges (> {:.0}°) {}, largest turn {:.0}°",
                c.self_intersecting_triangles,
                handclay_geometry::solid::FOLD_DEG,
                c.folded_edges,
                c.max_fold_deg
            );
            let wall = c
                .thinnest_wall
                .map_or("—".to_string(), |w| format!("{w:.2}"));
            println!(
                "  volume {:.1} cm³ | thinnest wall {wall} mm | shortest edge {:.3} mm",
                c.volume / 1000.0,
                c.shortest_edge
            );
        }
    }
    if !c.is_solid() {
        bail!("{}: not a valid solid", a.mesh.display());
    }
    Ok(())
}

pub fn run(cmd: ClayCmd) -> Result<()> {
    match cmd {
        ClayCmd::Demo(a) => demo(a),
        ClayCmd::Export(a) => {
            let clay = handclay_clay::Workpiece::load(&a.session)?;
            let format = Format::parse(&a.format).expect("clap checked the format");
            clay.export(format, &a.out)?;
            eprintln!(
                "{}: the {} clay, volume {:.1} mm³",
                a.out.display(),
                clay.kind().name(),
                clay.volume()
            );
            Ok(())
        }
        ClayCmd::Check(a) => check(a),
        ClayCmd::Set(a) => crate::clay_set::run(a),
        ClayCmd::Render(a) => {
            let mesh = handclay_clay::import::read(&a.mesh)?;
            if mesh.positions.is_empty() || mesh.faces.is_empty() {
                bail!("{}: no faces to render", a.mesh.display());
            }
            let (lo, hi) = mesh.positions.iter().fold(
                (
                    Point::repeat(f64::INFINITY),
                    Point::repeat(f64::NEG_INFINITY),
                ),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            );
            let size = (hi - lo).norm();
            if !size.is_finite() {
                bail!("{}: a vertex is not finite", a.mesh.display());
            }
            // Any polygons, fanned from their first corner.
            let tris: Vec<[u32; 3]> = mesh
                .faces
                .iter()
                .flat_map(|f| (1..f.len().saturating_sub(1)).map(move |k| [f[0], f[k], f[k + 1]]))
                .collect();
            let centre = (lo + hi) * 0.5;
            let tiles: Vec<Rgb> = [(-55.0, 28.0), (-90.0, 70.0)]
                .iter()
                .map(|&(az, el)| {
                    let cam = view_camera(centre, az, el, 2.0 * size.max(1.0));
                    let mut view = ShadedView::new(&cam, [240, 240, 236]);
                    view.draw(&cam, &mesh.positions, &tris, |_| CLAY);
                    view.image
                })
                .collect();
            Rgb::tile(&tiles, 2, 6, [90, 90, 90]).write_png(&a.out)?;
            eprintln!("{}: {} faces, two views", a.out.display(), mesh.faces.len());
            Ok(())
        }
    }
}

#[derive(Serialize)]
struct DemoReport {
    kind: &'static str,
    mode: String,
    sequence: String,
    steps: usize,
    quads: usize,
    control_points: usize,
    wheel_deg_per_step: f64,
    constant_volume: bool,
    step_ms: Vec<f64>,
    moved: Vec<usize>,
    median_ms: f64,
    max_ms: f64,
    strokes: usize,
    volume_initial: f64,
    volume_final: f64,
    volume_drift: f64,
    files: Vec<String>,
}

fn demo(a: DemoArgs) -> Result<()> {
    let model = HandModel::default_adult();
    let mut cfg = match &a.config {
        Some(p) => ClayConfig::load(p)?,
        None => ClayConfig::default(),
    };
    if a.constant_volume {
        cfg.volume.constant = true;
    }
    let mode_name = format!("{:?}", a.mode).to_lowercase();
    let (seq, seq_name) = match &a.sequence {
        Some(p) => (Sequence::load(p)?, p.display().to_string()),
        None => (
            Sequence::shipped(&mode_name).expect("every mode ships a sequence"),
            format!("embedded:sequences/clay-{mode_name}.toml"),
        ),
    };
    let (poses, tools) = seq.tool_poses(&model, a.steps, &cfg.tools)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if a.kind == Kind::Volume {
        if a.constant_volume {
            bail!("--constant-volume is the surface clay's: the volumetric clay keeps its volume anyway");
        }
        return demo_volume(
            &a,
            cfg,
            &model,
            &poses,
            &tools,
            seq.wheel_deg_per_step,
            mode_name,
            seq_name,
        );
    }
    let mut clay = Clay::new(cfg.clone())?;
    clay.wheel_deg_per_step = seq.wheel_deg_per_step;

    let n = tools.len() - 1;
    let frame_at: Vec<usize> = (1..=a.frames.max(1))
        .map(|k| (k * n).div_ceil(a.frames.max(1)))
        .collect();
    let v0 = clay.volume();
    let mut files = Vec::new();
    let mut step_ms = Vec::with_capacity(n);
    let mut moved = Vec::with_capacity(n);
    let mut strokes = 0;
    let mut touched = false;
    for i in 1..=n {
        // A stroke runs until the first step without contact after some contact.
        if !clay.history.is_open() {
            clay.begin_stroke();
            touched = false;
        }
        let t = Instant::now();
        let rep = clay.step(&tools[i - 1], &tools[i])?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        touched |= rep.moved > 0;
        if rep.moved == 0 && touched && clay.end_stroke() {
            strokes += 1;
        }
        if !a.json {
            println!(
                "step {i:4}: {ms:7.3} ms  moved {:5}  control {:4}  rows {:5}  passes {}",
                rep.moved, rep.columns, rep.rows_updated, rep.passes
            );
        }
        step_ms.push(ms);
        moved.push(rep.moved);
        if frame_at.contains(&i) {
            let path = a.out.join(format!("frame-{i:04}.png"));
            render(&clay, &model, &poses[i], &tools[i]).write_png(&path)?;
            files.push(path.display().to_string());
        }
    }
    if clay.history.is_open() && touched && clay.end_stroke() {
        strokes += 1;
    }
    for f in [Format::Obj, Format::Ply, Format::Stl] {
        let path = a.out.join(format!("clay.{}", f.extension()));
        export::write(&clay.mesh(), f, &path)?;
        files.push(path.display().to_string());
    }
    let sp = a.out.join("session.json");
    session::save(&clay, &sp)?;
    files.push(sp.display().to_string());

    let mut sorted = step_ms.clone();
    let med = median(&mut sorted);
    let report = DemoReport {
        kind: "surface",
        mode: mode_name,
        sequence: seq_name,
        steps: n,
        quads: clay.surface.faces().len(),
        control_points: clay.surface.control.len(),
        wheel_deg_per_step: clay.wheel_deg_per_step,
        constant_volume: cfg.volume.constant,
        max_ms: sorted.last().copied().unwrap_or(0.0),
        median_ms: med,
        step_ms,
        moved,
        strokes,
        volume_initial: v0,
        volume_final: clay.volume(),
        volume_drift: (clay.volume() - v0) / v0,
        files,
    };
    print_report(&report, a.json)
}

fn print_report(report: &DemoReport, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        println!(
            "{} clay, {} steps at {} faces: median {:.3} ms, max {:.3} ms; {} strokes; volume {:.0} → {:.0} mm³ ({:+.3e})",
            report.kind,
            report.steps,
            report.quads,
            report.median_ms,
            report.max_ms,
            report.strokes,
            report.volume_initial,
            report.volume_final,
            report.volume_drift
        );
        for f in &report.files {
            println!("wrote {f}");
        }
    }
    Ok(())
}

/// `clay demo --kind volume`: the same tools through the volumetric clay.
#[allow(clippy::too_many_arguments)]
fn demo_volume(
    a: &DemoArgs,
    cfg: ClayConfig,
    model: &HandModel,
    poses: &[handclay_geometry::hand::HandPose],
    tools: &[Vec<Primitive>],
    wheel_deg_per_step: f64,
    mode: String,
    sequence: String,
) -> Result<()> {
    let mut clay = VolumeClay::new(cfg)?;
    clay.wheel_deg_per_step = wheel_deg_per_step;
    let n = tools.len() - 1;
    let frames = a.frames.max(1);
    let frame_at: Vec<usize> = (1..=frames).map(|k| (k * n).div_ceil(frames)).collect();
    let v0 = clay.start_volume;
    let (mut files, mut step_ms, mut moved) = (Vec::new(), Vec::new(), Vec::new());
    let (mut strokes, mut touched) = (0, false);
    for i in 1..=n {
        let t = Instant::now();
        let rep = clay.step(&tools[i - 1], &tools[i])?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if rep.cuts == 0 && touched {
            strokes += 1;
        }
        touched = rep.cuts > 0;
        if !a.json {
            println!(
                "step {i:4}: {ms:7.3} ms  sub-steps {:2}  cuts {:3}  points {:6}  cut {:7.1}  put back {:7.1}  owed {:6.1} mm³",
                rep.substeps, rep.cuts, rep.points_cut, rep.removed_mm3, rep.added_mm3, rep.owed_mm3
            );
        }
        step_ms.push(ms);
        moved.push(rep.points_cut);
        if frame_at.contains(&i) {
            let path = a.out.join(format!("frame-{i:04}.png"));
            let mesh = clay.mesh();
            let c = Point::from(clay.config.lattice.centre) + Point::new(0.0, 0.0, 25.0);
            let sk = model.skeleton.pose(&poses[i].dof);
            let tiles: Vec<Rgb> = [(-55.0, 28.0), (-90.0, 70.0)]
                .iter()
                .map(|&(az, el)| {
                    let cam = view_camera(c, az, el, 380.0);
                    let view = ShadedView::new(&cam, [240, 240, 236]);
                    draw_tools(
                        &cam,
                        view,
                        &mesh.positions,
                        &mesh.triangles,
                        &tools[i],
                        &sk.keypoints,
                    )
                })
                .collect();
            Rgb::tile(&tiles, 2, 6, [90, 90, 90]).write_png(&path)?;
            files.push(path.display().to_string());
        }
    }
    strokes += touched as usize;
    let mesh = clay.mesh();
    for f in [Format::Obj, Format::Ply, Format::Stl] {
        let path = a.out.join(format!("clay.{}", f.extension()));
        export::write_triangles(&mesh, f, &path)?;
        files.push(path.display().to_string());
    }
    let sp = a.out.join("session.hcvol");
    handclay_clay::volume::session::save(&clay, &sp)?;
    files.push(sp.display().to_string());
    let mut sorted = step_ms.clone();
    let med = median(&mut sorted);
    let v1 = mesh.volume();
    print_report(
        &DemoReport {
            kind: "volume",
            mode,
            sequence,
            steps: n,
            quads: mesh.triangles.len(),
            control_points: clay.grid().phi.len(),
            wheel_deg_per_step,
            constant_volume: false,
            max_ms: sorted.last().copied().unwrap_or(0.0),
            median_ms: med,
            step_ms,
            moved,
            strokes,
            volume_initial: v0,
            volume_final: v1,
            volume_drift: (v1 - v0) / v0,
            files,
        },
        a.json,
    )
}

const CLAY: [u8; 3] = [205, 140, 95];
const TOOL: [u8; 3] = [120, 150, 200];

/// Two views (front-left, and from above) of the clay with the hand's tools and skeleton.
fn render(
    clay: &Clay,
    model: &HandModel,
    pose: &handclay_geometry::hand::HandPose,
    tools: &[Primitive],
) -> Rgb {
    let c = Point::from(clay.config.lattice.centre) + Point::new(0.0, 0.0, 25.0);
    let views = [(-55.0, 28.0), (-90.0, 70.0)];
    let sk = model.skeleton.pose(&pose.dof);
    let tiles: Vec<Rgb> = views
        .iter()
        .map(|&(az, el)| {
            let cam = view_camera(c, az, el, 380.0);
            draw_scene(&cam, clay, tools, &sk.keypoints)
        })
        .collect();
    Rgb::tile(&tiles, 2, 6, [90, 90, 90])
}

fn draw_scene(cam: &Camera, clay: &Clay, tools: &[Primitive], keypoints: &[Point]) -> Rgb {
    let view = ShadedView::new(cam, [240, 240, 236]);
    let tris = quads_to_triangles(clay.surface.faces());
    draw_tools(cam, view, &clay.surface.data, &tris, tools, keypoints)
}

fn draw_tools(
    cam: &Camera,
    mut view: ShadedView,
    positions: &[Point],
    tris: &[[u32; 3]],
    tools: &[Primitive],
    keypoints: &[Point],
) -> Rgb {
    view.draw(cam, positions, tris, |_| CLAY);
    for t in tools {
        let m = t.mesh(4);
        let tt = quads_to_triangles(&m.faces);
        view.draw(cam, &m.positions, &tt, |_| TOOL);
    }
    draw_skeleton(&mut view.image, cam, keypoints, [50, 50, 60]);
    view.image
}

#[derive(Serialize)]
struct BenchRow {
    per_face: usize,
    levels: usize,
    quads: usize,
    control_points: usize,
    moved: usize,
    /// The default step (config solver.passes passes, kept a solid).
    step_ms: f64,
    /// The same step without the solid guard (`solver.keep_solid = false`), and step / it.
    unguarded_ms: f64,
    guard_ratio: f64,
    passes: usize,
    /// One pass, local update: what the baselines are compared with.
    local_ms: f64,
    full_update_ms: f64,
    dense_pinv_ms: Option<f64>,
    dense_build_ms: Option<f64>,
    full_update_ratio: f64,
    dense_ratio: Option<f64>,
}

#[derive(Serialize)]
struct BenchReport {
    repeat: usize,
    rows: Vec<BenchRow>,
    locality: Vec<Locality>,
}

/// Median time (ms) of `f` on a fresh copy of the scenario each run (the copy is not timed).
fn time_on_copies(sc: &Scenario, repeat: usize, mut f: impl FnMut(&mut Scenario)) -> f64 {
    let mut t = Vec::with_capacity(repeat);
    for k in 0..=repeat {
        let mut s = sc.clone();
        let start = Instant::now();
        f(&mut s);
        if k > 0 {
            t.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    median(&mut t)
}

pub fn bench(a: BenchArgs) -> Result<()> {
    let model = HandModel::default_adult();
    let mut rows = Vec::new();
    for per_face in [4, 8, 16] {
        for levels in [1, 2] {
            let sc = Scenario::press(&model, per_face, levels)?;
            let mut probe = sc.clone();
            let moved = probe.clay.step(&sc.prev, &sc.cur)?.moved;
            if moved == 0 {
                bail!("{per_face}×{per_face}/{levels}: the benchmark press touches nothing");
            }
            let step = time_on_copies(&sc, a.repeat, |s| s.run().expect("step"));
            let mut raw = sc.clone();
            raw.clay.config.solver.keep_solid = false;
            let unguarded = time_on_copies(&raw, a.repeat, |s| s.run().expect("step"));
            let one = raw.with_passes(1);
            let local = time_on_copies(&one, a.repeat, |s| s.run().expect("step"));
            let full = time_on_copies(&one, a.repeat, |s| s.run_full_update().expect("step"));
            let t = Instant::now();
            let dense = DensePseudoInverse::new(&sc.clay.surface.subdivision.matrix);
            let build = t.elapsed().as_secs_f64() * 1e3;
            let (dense_ms, dense_build) = match &dense {
                Some(d) => (
                    Some(time_on_copies(&one, a.repeat.min(15), |s| d.step(s))),
                    Some(build),
                ),
                None => (None, None),
            };
            rows.push(BenchRow {
                per_face,
                levels,
                quads: sc.clay.surface.faces().len(),
                control_points: sc.clay.surface.control.len(),
                moved,
                step_ms: step,
                unguarded_ms: unguarded,
                guard_ratio: step / unguarded,
                passes: sc.clay.passes,
                local_ms: local,
                full_update_ms: full,
                dense_pinv_ms: dense_ms,
                dense_build_ms: dense_build,
                full_update_ratio: full / local,
                dense_ratio: dense_ms.map(|d| d / local),
            });
        }
    }
    let locality = [(1, 4), (2, 3), (4, 2), (8, 2)]
        .iter()
        .map(|&(n, l)| locality(n, l, 10.0, 5.0))
        .collect::<Result<Vec<_>, _>>()?;
    let report = BenchReport {
        repeat: a.repeat,
        rows,
        locality,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "One deformation step (fingertip press: contact + direct FFD + surface update), one core,\n\
         median of {} runs. `step` is the default step ({} contact + FFD passes, then the check\n\
         that it neither folds nor crosses the surface), `no guard` the same without that check;\n\
         the baselines, in the same run, are compared with one local pass: the same solve with\n\
         the whole surface recomputed, and the thesis's dense global pseudo-inverse p = A⁺d.",
        a.repeat,
        report.rows.first().map(|r| r.passes).unwrap_or(1)
    );
    println!(
        "{:>8} {:>6} {:>6} {:>7} {:>6} {:>8} {:>9} {:>6} {:>9} {:>11} {:>6} {:>11} {:>7}",
        "lattice",
        "levels",
        "quads",
        "control",
        "moved",
        "step ms",
        "no guard",
        "ratio",
        "1-pass ms",
        "full-upd ms",
        "ratio",
        "dense A⁺ ms",
        "ratio"
    );
    for r in &report.rows {
        let (d, dr) = match (r.dense_pinv_ms, r.dense_ratio) {
            (Some(d), Some(x)) => (format!("{d:.3}"), format!("{x:.1}×")),
            _ => ("—".into(), "—".into()),
        };
        println!(
            "{:>8} {:>6} {:>6} {:>7} {:>6} {:>8.3} {:>9.3} {:>5.1}× {:>9.3} {:>11.3} {:>5.1}× {:>11} {:>7}",
            format!("{0}×{0}", r.per_face),
            r.levels,
            r.quads,
            r.control_points,
            r.moved,
            r.step_ms,
            r.unguarded_ms,
            r.guard_ratio,
            r.local_ms,
            r.full_update_ms,
            r.full_update_ratio,
            d,
            dr
        );
    }
    println!("(dense A⁺ is not built beyond 3 M entries: 16×16 would take 75–300 MB and seconds)");
    println!(
        "\nLocality (§6.3.3): sphere r = 10 mm pushed 5 mm into the top face's centre; area of the\n\
         surface that moved by more than 0.1 mm."
    );
    println!(
        "{:>8} {:>6} {:>6} {:>12} {:>12} {:>8}",
        "lattice", "levels", "quads", "moved mm²", "total mm²", "share"
    );
    for l in &report.locality {
        println!(
            "{:>8} {:>6} {:>6} {:>12.0} {:>12.0} {:>7.1}%",
            format!("{0}×{0}", l.per_face),
            l.levels,
            l.quads,
            l.moved_area,
            l.total_area,
            100.0 * l.moved_area / l.total_area
        );
    }
    Ok(())
}
