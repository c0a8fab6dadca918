//! The volumetric clay under a rig's pose noise, reproducibly: a shipped sequence run several
//! passes over the same clay with every step's tools shifted by Gaussian noise (as a fitted
//! pose jitters from frame to frame), then the solid check of its surface. The rig's 60 s leave
//! terraced furrow walls that the noise-free demo does not; this shows them without a rig.
//! `cargo run --release -p handclay-clay --example volume_jitter [PASSES [SIGMA_MM [OUT.obj]]]`
//! (`MODE=fingers|palm|wheel`, default 3 passes of fingers, σ 1 mm).
use handclay_clay::export::{write_triangles, Format};
use handclay_clay::sequence::Sequence;
use handclay_clay::tools::Primitive;
use handclay_clay::volume::VolumeClay;
use handclay_clay::ClayConfig;
use handclay_geometry::hand::HandModel;
use handclay_geometry::mesh::Point;
use handclay_geometry::solid;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let passes: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let sigma: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let mode = std::env::var("MODE").unwrap_or_else(|_| "fingers".into());
    let model = HandModel::default_adult();
    let cfg = ClayConfig::default();
    let seq = Sequence::shipped(&mode).expect("MODE: fingers, palm or wheel");
    let (_, tools) = seq.tool_poses(&model, Some(150), &cfg.tools).unwrap();
    let mut clay = VolumeClay::new(cfg).unwrap();
    clay.wheel_deg_per_step = seq.wheel_deg_per_step;
    // xorshift64 and Box–Muller: the same noise every run.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (a, b) = (uniform(), uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let shift = |p: &Primitive, d: Point| match *p {
        Primitive::Sphere { c, r } => Primitive::Sphere { c: c + d, r },
        Primitive::Capsule { a, b, r } => Primitive::Capsule {
            a: a + d,
            b: b + d,
            r,
        },
        Primitive::Spatula { c, u, n, ea, eb, h } => Primitive::Spatula {
            c: c + d,
            u,
            n,
            ea,
            eb,
            h,
        },
    };
    let mut prev: Option<Vec<Primitive>> = None;
    for _ in 0..passes {
        for t in &tools {
            let d = Point::new(gauss(), gauss(), gauss()) * sigma;
            let cur: Vec<Primitive> = t.iter().map(|p| shift(p, d)).collect();
            if let Some(p) = &prev {
                clay.step(p, &cur).unwrap();
            }
            prev = Some(cur);
        }
    }
    let mesh = clay.mesh();
    let c = solid::check(&mesh.polygons());
    println!(
        "{mode}, {passes} passes, tools jittered by σ {sigma} mm: volume {:+.3} %, {} folded edges (largest {:.0}°), {} self-intersecting of {} triangles",
        (clay.volume() / clay.start_volume - 1.0) * 100.0,
        c.folded_edges,
        c.max_fold_deg,
        c.self_intersecting_triangles,
        mesh.triangles.len()
    );
    if let Some(out) = args.get(3) {
        write_triangles(&mesh, Format::Obj, std::path::Path::new(out)).unwrap();
        println!("wrote {out} (`handclay clay render {out} --out P.png`)");
    }
}
