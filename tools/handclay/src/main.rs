//! `handclay`: the one command-line tool of the project.

mod bench_carve;
mod bench_fit;
mod bench_geometry;
mod bench_rig;
mod bench_shape;
mod calibrate;
mod cameras;
mod carve;
mod clay;
mod clay_replay;
mod clay_set;
mod eval;
mod fit;
mod grab;
mod hand_calibrate;
mod inputs;
mod meshes;
mod plot;
mod preview;
mod record;
mod relearn;
mod replay;
mod rig;
mod segment;
mod sim;
mod sim_target;
mod snapshot;
mod timing;
mod topics;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "handclay", version, about = "Multi-camera hand pose estimation and virtual clay", long_about = None)]
struct Cli {
    /// Log filter (tracing env-filter syntax), e.g. `debug` or `handclay=trace`; or set RUST_LOG.
    #[arg(long, global = true, default_value = "info")]
    log: String,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Catmull–Clark subdivision of a closed quad mesh (OBJ in, OBJ out).
    Subdivide(meshes::SubdivideArgs),
    /// The hand model: export a posed surface, list its joints.
    #[command(subcommand)]
    Hand(meshes::HandCmd),
    /// DLT calibration: every camera of a rig from images of a marker target (`calibrate
    /// render` makes such images), or one camera from 3-D ↔ 2-D correspondences (CSV).
    Calibrate(calibrate::CalibrateArgs),
    /// V4L2 cameras (/dev/video*): driver, card, bus, formats and frame sizes.
    Cameras(cameras::CamerasArgs),
    /// Colour frame sets from a rig config's cameras to PNG files: background frames, images
    /// of the calibration target.
    Grab(grab::GrabArgs),
    /// Render a pose through a simulated rig: silhouettes as PNG and a ground-truth file.
    Sim(sim::SimArgs),
    /// Silhouettes from colour camera images: a background model of empty frames (shadows
    /// stay background) or a chroma key, cleaned up; IoU against true silhouettes if given.
    Segment(segment::SegmentArgs),
    /// Shipped rig files: list them, or write them out.
    #[command(subcommand)]
    Rigs(sim::RigsCmd),
    /// Octree shape-from-silhouette from PNG silhouettes (thesis §3.3).
    Carve(carve::CarveArgs),
    /// One frame from files to a pose: silhouettes (or camera images) carved, fitted, judged.
    Fit(fit::FitArgs),
    /// Evaluations against the simulated rig's ground truth (the thesis's experiments).
    #[command(subcommand)]
    Eval(eval::EvalCmd),
    /// Virtual clay: scripted sculpting demo, session export.
    #[command(subcommand)]
    Clay(clay::ClayCmd),
    /// The rig: capture, carve, fit and clay as separate processes over iceoryx2, supervised
    /// as one group; with no CONFIG the embedded default (simulated thesis4, level 8, clay on).
    Rig(rig::RigArgs),
    /// Record a running rig to MCAP: its own messages (for replay) and Foxglove's schemas.
    Record(record::RecordArgs),
    /// Tell a running rig's capture to learn its background again from the next frame sets
    /// (keep the hand out of view for a moment).
    RelearnBackground(relearn::RelearnArgs),
    /// Serve a running rig to Foxglove live (WebSocket on 127.0.0.1).
    View(record::ViewArgs),
    /// Feed a recording's frame sets back through carve, fit and clay; every recorded pose
    /// must come out identical.
    Replay(replay::ReplayArgs),
    /// One recorded frame as a PNG: camera images with the fitted skeleton, voxels, hand, clay.
    Snapshot(snapshot::SnapshotArgs),
    /// The running rig's services: type names, publishers, subscribers, rates.
    Topics(topics::TopicsArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCmd),
}

#[derive(Subcommand)]
enum BenchCmd {
    /// One clay deformation step per lattice size, against the thesis's dense baseline.
    Clay(clay::BenchArgs),
    /// Carving: the thesis's Table 3.4 (four variants, levels 6-9), map, table and field costs.
    Carve(bench_carve::Args),
    /// One tracking fit, ours against the voxel fit and the thesis's method; fits from scratch on two cores and one.
    Fit(bench_fit::Args),
    /// Posing (sparse mat-vec vs rebuilding the subdivision) and silhouette rendering speed.
    Geometry(bench_geometry::Args),
    /// The rig's processes: throughput, latency per stage at set rates, drops, CPU, memory,
    /// against the same stages in one process; growth with cameras and levels.
    Rig(bench_rig::Args),
}

fn main() {
    // Die quietly on a closed pipe (`handclay … | head`) instead of panicking in println!.
    // SAFETY: restoring the default disposition of a signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let filter = std::env::var("RUST_LOG").unwrap_or(cli.log.clone());
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_new(&filter).unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = run(cli.cmd) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cmd: Cmd) -> Result<()> {
    match cmd {
        Cmd::Subdivide(a) => meshes::subdivide(a),
        Cmd::Hand(c) => meshes::hand(c),
        Cmd::Calibrate(a) => calibrate::run(a),
        Cmd::Cameras(a) => cameras::run(a),
        Cmd::Grab(a) => grab::run(a),
        Cmd::Sim(a) => sim::run(a),
        Cmd::Rigs(c) => sim::rigs(c),
        Cmd::Segment(a) => segment::run(a),
        Cmd::Eval(c) => eval::run(c),
        Cmd::Carve(a) => carve::run(a),
        Cmd::Fit(a) => fit::run(a),
        Cmd::Bench(BenchCmd::Carve(a)) => bench_carve::run(a),
        Cmd::Clay(c) => clay::run(c),
        Cmd::Bench(BenchCmd::Clay(a)) => clay::bench(a),
        Cmd::Bench(BenchCmd::Geometry(a)) => bench_geometry::run(a),
        Cmd::Bench(BenchCmd::Fit(a)) => bench_fit::run(a),
        Cmd::Rig(a) => rig::run(a),
        Cmd::Record(a) => record::run(a),
        Cmd::View(a) => record::view(a),
        Cmd::Replay(a) => replay::run(a),
        Cmd::Topics(a) => topics::run(a),
        Cmd::RelearnBackground(a) => relearn::run(a),
        Cmd::Snapshot(a) => snapshot::run(a),
        Cmd::Bench(BenchCmd::Rig(a)) => bench_rig::run(a),
    }
}
