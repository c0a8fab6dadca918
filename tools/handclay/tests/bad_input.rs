//! Bad input (issue 12), each case answered by a clear error or an explicit lost state — never
//! a panic, a hang or a trusted wrong pose: silhouettes of the wrong size or format given to
//! `handclay carve` and to the rig's PNG source, all-black and all-white silhouettes, a hand
//! leaving the workspace, and NaN, inf or a degenerate projection in a rig file.
//!
//! The rig cases need the stage binaries next to `handclay` (`cargo build -p handclay-rig-node`
//! in the same profile; `cargo test --workspace` builds them).

use handclay_carve::{CarveConfig, Carver, Octree, VoxelModel};
use handclay_config::rig::RigFile;
use handclay_fit::fitter::Fitter;
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Lost, Method, Observation};
use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_geometry::sim::SimRig;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;

const CAMERAS: [&str; 4] = ["front", "side", "top", "front45"];

/// One rig at a time: they pin their stages to the same two cores.
static RIGS: Mutex<()> = Mutex::new(());

fn handclay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handclay"))
        .args(args)
        .output()
        .expect("runs handclay")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handclay-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A refusal: exit code 1, no panic, and stderr holding every one of `want`.
fn refused(o: &Output, want: &[&str]) -> String {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for w in want {
        assert!(err.contains(w), "expected {w:?} in: {err}");
    }
    err
}

/// `handclay sim` of Pose-C through thesis4 into `dir` (<camera>.png each).
fn sim(dir: &Path) {
    let o = handclay(&["sim", "--pose", "Pose-C", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

fn carve(dir: &Path, out: &Path) -> Output {
    handclay(&[
        "carve",
        "--silhouettes",
        dir.to_str().unwrap(),
        "--level",
        "7",
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A PNG of `mask` in another colour type or bit depth, the same silhouette by the documented
/// threshold (luminance ≥ 128 composited over black).
fn write_as(mask: &Mask, path: &Path, how: &str) {
    use png::{BitDepth, ColorType};
    let on = |v: &u8| *v != 0;
    let (ct, depth, data, palette, trns): (_, _, Vec<u8>, Option<Vec<u8>>, Option<Vec<u8>>) =
        match how {
            "rgb" => (
                ColorType::Rgb,
                BitDepth::Eight,
                mask.data
                    .iter()
                    .flat_map(|v| if on(v) { [230, 200, 180] } else { [40, 90, 20] })
                    .collect(),
                None,
                None,
            ),
            "grey16" => (
                ColorType::Grayscale,
                BitDepth::Sixteen,
                mask.data
                    .iter()
                    .flat_map(|v| if on(v) { [0x80, 0x00] } else { [0x7f, 0xff] })
                    .collect(),
                None,
                None,
            ),
            "palette" => (
                ColorType::Indexed,
                BitDepth::Eight,
                mask.data.iter().map(|v| on(v) as u8).collect(),
                Some(vec![0, 0, 60, 255, 255, 200]),
                None,
            ),
            // White everywhere, transparent outside (how image editors save a cut-out).
            "rgba" => (
                ColorType::Rgba,
                BitDepth::Eight,
                mask.data
                    .iter()
                    .flat_map(|v| [255, 255, 255, if on(v) { 255 } else { 0 }])
                    .collect(),
                None,
                None,
            ),
            _ => panic!("{how}"),
        };
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), mask.width, mask.height);
    enc.set_color(ct);
    enc.set_depth(depth);
    if let Some(p) = palette {
        enc.set_palette(p);
    }
    if let Some(t) = trns {
        enc.set_trns(t);
    }
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

#[test]
fn carve_refuses_silhouettes_of_the_wrong_size_or_not_png_naming_the_file() {
    let d = tmp("carve-refuses");
    sim(&d);
    let side = d.join("side.png");
    let good = std::fs::read(&side).unwrap();
    let out = d.join("o.oct");
    let prefix = format!("camera 'side' of rig thesis4: {}: ", side.display());
    Mask::new(320, 240).write_png(&side).unwrap();
    refused(
        &carve(&d, &out),
        &[&format!(
            "{prefix}the image is 320x240 pixels, expected 640x480"
        )],
    );
    std::fs::write(&side, b"").unwrap();
    refused(
        &carve(&d, &out),
        &[&format!("{prefix}empty file (0 bytes), not a PNG")],
    );
    std::fs::write(
        &side,
        b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01",
    )
    .unwrap();
    refused(
        &carve(&d, &out),
        &[&format!("{prefix}not a PNG but a JPEG file")],
    );
    std::fs::write(&side, &good[..good.len() / 2]).unwrap();
    refused(
        &carve(&d, &out),
        &[&format!(
            "{prefix}not a readable PNG: truncated: the file ends after {} bytes",
            good.len() / 2
        )],
    );
    assert!(!out.exists(), "nothing is written for a refused input");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn carve_reads_rgb_16_bit_palette_and_alpha_pngs_as_the_same_silhouettes() {
    let d = tmp("carve-formats");
    sim(&d);
    let reference = d.join("ref.oct");
    let o = carve(&d, &reference);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let want = std::fs::read(&reference).unwrap();
    let masks: Vec<Mask> = CAMERAS
        .iter()
        .map(|c| Mask::read_png(&d.join(format!("{c}.png"))).unwrap())
        .collect();
    for how in ["rgb", "grey16", "palette", "rgba"] {
        for (c, m) in CAMERAS.iter().zip(&masks) {
            write_as(m, &d.join(format!("{c}.png")), how);
        }
        let out = d.join(format!("{how}.oct"));
        let o = carve(&d, &out);
        assert!(o.status.success(), "{how}: {}", text(&o.stderr));
        assert!(
            std::fs::read(&out).unwrap() == want,
            "{how}: a different octree"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn carve_all_black_is_an_empty_model_and_all_white_is_refused() {
    let d = tmp("carve-black-white");
    sim(&d);
    let out = d.join("o.oct");
    let black = Mask::new(640, 480);
    let mut white = Mask::new(640, 480);
    white.data.fill(255);
    // One camera black: no space is inside every silhouette.
    black.write_png(&d.join("side.png")).unwrap();
    let o = carve(&d, &out);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stdout);
    assert!(said.contains("0 BLACK + 0 GRAY leaves"), "{said}");
    assert!(
        said.contains("empty model: camera 'side' sees nothing (all-black silhouette)"),
        "{said}"
    );
    // The file says the same: no leaves (n at byte 48).
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(u64::from_le_bytes(bytes[48..56].try_into().unwrap()), 0);
    for c in CAMERAS {
        black.write_png(&d.join(format!("{c}.png"))).unwrap();
    }
    let said = text(&carve(&d, &out).stdout);
    assert!(
        said.contains("empty model: cameras 'front', 'side', 'top', 'front45' see nothing"),
        "{said}"
    );
    // All white, in one camera or every one: the view's frustum is no hand.
    white.write_png(&d.join("top.png")).unwrap();
    let why = "every pixel is inside the silhouette (all white)";
    refused(&carve(&d, &out), &["camera 'top'", why]);
    for c in CAMERAS {
        white.write_png(&d.join(format!("{c}.png"))).unwrap();
    }
    refused(&carve(&d, &out), &["camera 'front'", why]);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A rig config playing `folder` (one sub-folder per camera), no clay.
fn png_rig(dir: &Path, folder: &Path) -> PathBuf {
    let cfg = dir.join("rig.toml");
    std::fs::write(
        &cfg,
        format!(
            "[capture]\nsource = \"png\"\nfolder = {:?}\n[clay]\nenabled = false\n",
            folder.display().to_string()
        ),
    )
    .unwrap();
    cfg
}

/// `frames` frame sets of `base` (<camera>.png) as the rig's folder, every camera's the same.
fn png_folder(base: &Path, folder: &Path, frames: usize) {
    for c in CAMERAS {
        std::fs::create_dir_all(folder.join(c)).unwrap();
        for f in 0..frames {
            std::fs::copy(
                base.join(format!("{c}.png")),
                folder.join(c).join(format!("{f:04}.png")),
            )
            .unwrap();
        }
    }
}

#[test]
fn rig_refuses_a_png_folder_with_a_wrong_size_or_format_before_starting() {
    let (d, folder, cfg) = png_setup("rig-refuses");
    let check = || handclay(&["rig", cfg.to_str().unwrap(), "--check"]);
    assert!(check().status.success(), "{}", text(&check().stderr));
    let bad = folder.join("top").join("0001.png");
    let head = format!("capture.folder: camera 'top': {}: ", bad.display());
    Mask::new(640, 479).write_png(&bad).unwrap();
    refused(
        &check(),
        &[&format!(
            "{head}the image is 640x479 pixels, expected 640x480"
        )],
    );
    std::fs::write(&bad, b"\xff\xd8\xff\xdb\x00\x43\x00").unwrap();
    refused(&check(), &[&format!("{head}not a PNG but a JPEG file")]);
    std::fs::write(&bad, b"").unwrap();
    refused(
        &check(),
        &[&format!("{head}empty file (0 bytes), not a PNG")],
    );
    // Starting is refused the same way, before any process runs.
    let o = handclay(&["rig", cfg.to_str().unwrap(), "--frames", "5"]);
    refused(&o, &[&format!("{head}empty file")]);
    std::fs::remove_dir_all(&d).unwrap();
}

/// Runs the rig on `cfg` for 40 poses; its JSON summary.
fn run_rig(cfg: &Path) -> serde_json::Value {
    let _one = RIGS.lock().unwrap_or_else(|e| e.into_inner());
    let o = handclay(&["rig", cfg.to_str().unwrap(), "--frames", "40", "--json"]);
    let err = text(&o.stderr);
    assert!(
        !err.contains("is missing from"),
        "build the stage binaries first (cargo build -p handclay-rig-node): {err}"
    );
    assert!(o.status.success(), "{err}");
    serde_json::from_slice(&o.stdout).expect("the summary is JSON")
}

/// The poses' trust and lost reasons: (share tracking, reason → count).
fn poses(j: &serde_json::Value) -> (f64, Vec<(String, u64)>) {
    let by = j["losses"]["by_reason"].as_object().unwrap();
    let reasons = by
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    (j["tracking_fraction"].as_f64().unwrap(), reasons)
}

/// A folder of 3 frame sets of Pose-C and its rig config: (temp dir, folder, config).
fn png_setup(tag: &str) -> (PathBuf, PathBuf, PathBuf) {
    let d = tmp(tag);
    sim(&d);
    let folder = d.join("frames");
    png_folder(&d, &folder, 3);
    let cfg = png_rig(&d, &folder);
    (d, folder, cfg)
}

/// Every frame of `cameras` in `folder` replaced by `mask`.
fn paint(folder: &Path, cameras: &[&str], mask: &Mask) {
    for c in cameras {
        for f in 0..3 {
            mask.write_png(&folder.join(c).join(format!("{f:04}.png")))
                .unwrap();
        }
    }
}

#[test]
fn rig_png_source_one_black_camera_is_lost_as_an_empty_model() {
    let (d, folder, cfg) = png_setup("rig-black-one");
    // The control: the same folder tracks.
    let (tracking, reasons) = poses(&run_rig(&cfg));
    assert!(tracking > 0.9, "{tracking} {reasons:?}");
    // One camera black: nothing is inside every view, and nothing can be searched for.
    paint(&folder, &["side"], &Mask::new(640, 480));
    let (tracking, reasons) = poses(&run_rig(&cfg));
    assert_eq!(tracking, 0.0, "{reasons:?}");
    let empty = reasons
        .iter()
        .find(|(k, _)| k == "empty_model")
        .map_or(0, |r| r.1);
    let all: u64 = reasons.iter().map(|r| r.1).sum();
    // Only the first loss may say "searching" (until its octree shows there is nothing to
    // search); before the fix every pose did.
    assert!(empty + 1 >= all && all > 10, "{reasons:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn rig_png_source_all_black_is_lost_as_an_empty_model() {
    let (d, folder, cfg) = png_setup("rig-black-all");
    paint(&folder, &CAMERAS, &Mask::new(640, 480));
    let (tracking, reasons) = poses(&run_rig(&cfg));
    assert_eq!(tracking, 0.0);
    assert!(
        reasons.len() == 1 && reasons[0].0 == "empty_model" && reasons[0].1 > 10,
        "{reasons:?}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn rig_png_source_all_white_is_lost_never_a_fit() {
    let (d, folder, cfg) = png_setup("rig-white");
    let mut white = Mask::new(640, 480);
    white.data.fill(255);
    for (cameras, what) in [
        (&CAMERAS[2..3], "one camera"),
        (&CAMERAS[..], "every camera"),
    ] {
        paint(&folder, cameras, &white);
        let (tracking, reasons) = poses(&run_rig(&cfg));
        assert_eq!(tracking, 0.0, "{what}: {reasons:?}");
        // Refused before any fit: no hand matches a view that is silhouette edge to edge.
        assert!(
            reasons.len() == 1 && reasons[0].0 == "whole_view",
            "{what}: {reasons:?}"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn rig_png_source_truncated_frame_stops_the_rig_naming_the_file() {
    let (d, folder, cfg) = png_setup("rig-truncated");
    // The header is whole, so the folder passes the start's checks; its pixels are not.
    let bad = folder.join("side").join("0001.png");
    let good = std::fs::read(&bad).unwrap();
    std::fs::write(&bad, &good[..good.len() - 100]).unwrap();
    let _one = RIGS.lock().unwrap_or_else(|e| e.into_inner());
    let o = handclay(&["rig", cfg.to_str().unwrap(), "--frames", "200"]);
    let err = refused(
        &o,
        &["the rig stopped on a failure: capture exited (exit code 1)"],
    );
    let run = err
        .split("logs kept in ")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("no logs named: {err}"));
    let said = std::fs::read_to_string(run.join("capture.log")).unwrap();
    assert!(
        said.contains(&format!(
            "camera 'side': {}: not a readable PNG: truncated",
            bad.display()
        )),
        "{said}"
    );
    // The run's folder, kept for its failure.
    let _ = std::fs::remove_dir_all(&run);
    std::fs::remove_dir_all(&d).unwrap();
}

/// Mean keypoint distance (mm) between two poses.
fn keypoint_error(model: &HandModel, a: &[f64; 31], b: &[f64; 31]) -> f64 {
    let (p, q) = (model.skeleton.pose(a), model.skeleton.pose(b));
    let n = p.keypoints.len() as f64;
    p.keypoints
        .iter()
        .zip(q.keypoints.iter())
        .map(|(x, y)| (x - y).norm())
        .sum::<f64>()
        / n
}

/// The open hand tracked from home along `axis` (0 x, 1 y, 2 z) by `sign`, 15 mm a frame, to
/// 450 mm: rendered, carved (level 7) and tracked as `eval track` does (`Tracker::step`,
/// searches included). Returns per frame (offset mm, lost, mean keypoint error mm).
fn leave(axis: usize, sign: f64) -> Vec<(f64, Option<Lost>, f64)> {
    let model = HandModel::default_adult();
    let cams = rig_cameras(&RigFile::load_or_named("thesis4").unwrap()).unwrap();
    let mut sim = SimRig::new(&model, cams.clone(), 2);
    let cfg = CarveConfig {
        level: 7,
        ..CarveConfig::default()
    };
    let mut carver = Carver::new(&cams, cfg).unwrap();
    let mut tracker = Tracker::new(Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap());
    let home = model.flat_pose();
    tracker.seed(home);
    let (mut masks, mut out) = (Vec::new(), Vec::new());
    for k in 0..=30 {
        let mut truth = home;
        let off = 15.0 * k as f64;
        truth.dof[28 + axis] += sign * off;
        sim.render(&model, &truth, &mut masks);
        carver.set_silhouettes(&masks).unwrap();
        let mut octree = Octree::default();
        carver.carve_into(&mut octree).unwrap();
        let mut voxels = VoxelModel::default();
        voxels
            .update(octree, handclay_carve::DEFAULT_MAX_GRID_CELLS)
            .unwrap();
        voxels.build_field(16);
        let field = CarvedField::new(&voxels);
        let sil = Silhouettes::new(&cams, &masks);
        let obs = Observation {
            field: &field,
            silhouettes: Some(&sil),
        };
        let r = tracker.step(&obs).unwrap();
        out.push((
            off,
            r.lost.clone(),
            keypoint_error(&model, &r.pose.dof, &truth.dof),
        ));
    }
    out
}

/// Every trusted pose within `BOUND_MM` of the truth, and the hand lost by the end.
fn assert_lost_never_wrong(axis: usize, sign: f64) {
    // The judge's own line (judge.rs): fits over 8 mm are meant to be caught.
    const BOUND_MM: f64 = 8.0;
    let frames = leave(axis, sign);
    let dir = format!("axis {axis} sign {sign}");
    for (off, lost, err) in &frames {
        assert!(
            lost.is_some() || *err < BOUND_MM,
            "{dir}: trusted {err:.1} mm off at {off} mm: {frames:?}"
        );
    }
    let (off, lost, _) = frames.last().unwrap();
    assert!(lost.is_some(), "{dir}: still trusted at {off} mm");
    // It is lost for its leaving, not for a bad fit on the way.
    let first = frames.iter().find_map(|f| f.1.clone()).unwrap();
    assert!(
        matches!(
            first,
            Lost::OutOfView { .. } | Lost::OutsideWorkspace { .. } | Lost::Mismatch { .. }
        ),
        "{dir}: {first:?}"
    );
    assert!(
        frames[..5].iter().all(|f| f.1.is_none() && f.2 < 2.0),
        "{dir}: not tracked near home: {frames:?}"
    );
}

#[test]
fn a_hand_leaving_along_x_and_y_is_lost_not_placed_wrong() {
    // Away from the front camera (seen by front alone at the end: fitted 37–100 mm off, trusted,
    // before the fix), away from the side camera (by side alone: 16 mm off), and towards it.
    for (axis, sign) in [(0, -1.0), (1, -1.0), (1, 1.0)] {
        assert_lost_never_wrong(axis, sign);
    }
}

#[test]
fn a_hand_leaving_along_z_and_towards_the_front_is_lost_not_placed_wrong() {
    // Below the carving cube (seen by top and front45 only), up towards the top camera, and
    // towards the front camera.
    for (axis, sign) in [(2, -1.0), (2, 1.0), (0, 1.0)] {
        assert_lost_never_wrong(axis, sign);
    }
}

#[test]
fn eval_poses_outside_the_workspace_are_lost_even_from_the_truth() {
    // From the truth the fit starts right: what is checked is that the judge does not trust a
    // pose it cannot place. In view and inside the cube the same fit is trusted.
    let d = tmp("eval-outside");
    let poses = d.join("outside.toml");
    std::fs::write(
        &poses,
        "[[pose]]\nname = \"home\"\n\n\
         [[pose]]\nname = \"beside\"\nnote = \"in the side camera's view only\"\nwrist_ty = 330.0\n\n\
         [[pose]]\nname = \"below\"\nnote = \"under the cube, seen by two cameras\"\nwrist_tz = -300.0\n\n\
         [[pose]]\nname = \"behind\"\nnote = \"its centre 14 mm beyond the cube\"\nwrist_tx = -360.0\n",
    )
    .unwrap();
    let o = handclay(&[
        "eval",
        "poses",
        "--poses",
        poses.to_str().unwrap(),
        "--start",
        "truth",
        "--level",
        "7",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = j["poses"].as_array().unwrap();
    let lost = |name: &str| {
        let r = rows.iter().find(|r| r["pose"] == name).unwrap();
        (
            r["lost"].as_str().map(String::from),
            r["mean_joint_error_mm"].as_f64().unwrap(),
        )
    };
    let (home, err) = lost("home");
    assert!(home.is_none() && err < 1.0, "{home:?} {err}");
    let (out, workspace) = ("lost: out of view", "lost: the hand has left the workspace");
    for (name, why) in [
        ("beside", &[out][..]),
        // Under the cube the second view is leaving too: either reason is the answer.
        ("below", &[out, workspace][..]),
        ("behind", &[workspace][..]),
    ] {
        let (l, _) = lost(name);
        assert!(
            why.iter()
                .any(|w| l.as_deref().is_some_and(|l| l.starts_with(w))),
            "{name}: {l:?}"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn rig_files_with_nan_inf_or_a_zero_projection_name_the_camera_and_key() {
    let d = tmp("rig-numbers");
    sim(&d);
    let t = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/rigs/thesis4.toml"),
    )
    .unwrap();
    // The second camera ('side') given by a projection matrix.
    let side = t.match_indices("[[camera]]").nth(1).unwrap().0;
    let (a, b) = (
        side + t[side..].find("[camera.intrinsics]").unwrap(),
        side + t[side..].find("\n[[camera]]").unwrap(),
    );
    let projection = |p: &str| format!("{}projection = {p}\n{}", &t[..a], &t[b..]);
    let zero = "[[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]";
    let nan_p = "[[700.0, 0.0, 320.0, 0.0], [0.0, 700.0, 240.0, nan], [0.0, 0.0, 1.0, 400.0]]";
    let rig = d.join("my-rig.toml");
    let cases = [
        (
            t.replacen("fx = 700.0", "fx = nan", 1),
            "camera[0] 'front'.intrinsics.fx: NaN: expected a finite number",
        ),
        (
            t.replacen("cy = 240.0", "cy = inf", 1),
            "camera[0] 'front'.intrinsics.cy: inf: expected a finite number",
        ),
        (
            t.replacen("up = [0.0, 0.0, 1.0]", "up = [0.0, -inf, 1.0]", 1),
            "camera[0] 'front'.look_at.up[1]: -inf: expected a finite number",
        ),
        (
            projection(zero),
            "camera[1] 'side'.projection: all zero: expected a camera's 3×4 matrix",
        ),
        (
            projection(nan_p),
            "camera[1] 'side'.projection[1][3]: NaN: expected a finite number",
        ),
    ];
    let cfg = d.join("rig-config.toml");
    std::fs::write(
        &cfg,
        format!("[rig]\ncameras = {:?}\n", rig.display().to_string()),
    )
    .unwrap();
    for (text, why) in cases {
        std::fs::write(&rig, text).unwrap();
        let file = rig.display().to_string();
        let want = format!("{file}: {why}");
        for o in [
            handclay(&[
                "carve",
                "--rig",
                &file,
                "--silhouettes",
                d.to_str().unwrap(),
                "--out",
                d.join("o.oct").to_str().unwrap(),
            ]),
            handclay(&[
                "sim",
                "--rig",
                &file,
                "--out",
                d.join("s").to_str().unwrap(),
            ]),
            handclay(&["rig", cfg.to_str().unwrap(), "--check"]),
        ] {
            refused(&o, &[&want]);
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}
