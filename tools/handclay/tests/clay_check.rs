//! `handclay clay check` against an independent mesh library: MeshLab's self-intersection test
//! (pymeshlab) and trimesh's watertightness and volume, in .venv-tests, on the clay `clay demo`
//! sculpts (which folds through itself today: issue 22) and on one it barely touches.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn handclay() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_handclay"))
}

fn python() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv-tests/bin/python");
    assert!(
        p.is_file(),
        "{} is missing: `bash scripts/setup.sh` creates it (pymeshlab, trimesh)",
        p.display()
    );
    p
}

fn demo(mode: &str, steps: Option<&str>, dir: &Path) -> Value {
    demo_kind("surface", mode, steps, dir)
}

/// `clay demo --kind KIND --json`: its report.
fn demo_kind(kind: &str, mode: &str, steps: Option<&str>, dir: &Path) -> Value {
    let _ = std::fs::remove_dir_all(dir);
    let mut c = Command::new(handclay());
    c.args([
        "clay", "demo", "--json", "--kind", kind, "--mode", mode, "--frames", "1", "--out",
    ])
    .arg(dir);
    if let Some(s) = steps {
        c.args(["--steps", s]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Ours (`--json`) and the exit status; MeshLab's and trimesh's view of the same file.
fn both(file: &Path) -> (Value, bool, Value) {
    let o = Command::new(handclay())
        .args(["clay", "check", "--json"])
        .arg(file)
        .output()
        .unwrap();
    let ours: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {} / {}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check/mesh_check.py");
    let m = Command::new(python())
        .arg(script)
        .arg(file)
        .output()
        .unwrap();
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    let theirs: Value = serde_json::from_slice(&m.stdout).unwrap();
    eprintln!(
        "{}: ours {ours}\n  meshlab/trimesh {theirs}",
        file.display()
    );
    (ours, o.status.success(), theirs)
}

#[test]
fn the_volumetric_clay_is_a_solid_to_meshlab_and_trimesh() {
    // The scripted fingers pressing and dragging, and the wheel turning under them, through
    // the volumetric clay; each export read by MeshLab and trimesh. MeshLab's float test also
    // flags coplanar neighbours that only touch (108 of the untouched clay's 190 420 triangles
    // in its PLY): every triangle it flags is tested again exactly (scripts/check/
    // exact_intersections.py, which confirms all 12 of two boxes through each other below).
    let dir = std::env::temp_dir().join(format!("hc-clay-volume-{}", std::process::id()));
    for mode in ["fingers", "wheel"] {
        let report = demo_kind("volume", mode, Some("120"), &dir);
        let v0 = report["volume_initial"].as_f64().unwrap();
        let (ours, ok, theirs) = both(&dir.join("clay.stl"));
        assert!(ok && ours["solid"] == true, "{mode}: {ours}");
        assert_eq!(ours["self_intersecting_triangles"], 0, "{mode}: {ours}");
        assert_eq!(theirs["self_intersecting_exact"], 0, "{mode}: {theirs}");
        assert_eq!(theirs["watertight"], true, "{mode}: {theirs}");
        assert_eq!(theirs["winding_consistent"], true, "{mode}: {theirs}");
        let w = theirs["volume"].as_f64().unwrap();
        // The surface clay's drift on the same 120 steps is printed beside (today's clay).
        let surface = demo_kind("surface", mode, Some("120"), &dir.join("surface"));
        eprintln!(
            "{mode}: volumetric clay {:.1} → {:.1} cm³ ({:+.3} %) by trimesh, MeshLab flags {} (exactly: {}); surface clay {:+.2} %",
            v0 / 1e3,
            w / 1e3,
            (w / v0 - 1.0) * 100.0,
            theirs["self_intersecting"],
            theirs["self_intersecting_exact"],
            surface["volume_drift"].as_f64().unwrap() * 100.0
        );
        assert!((w / v0 - 1.0).abs() <= 0.02, "{mode}: volume {v0} → {w}");
        // Its session (session.hcvol) holds the same clay: exported again, the same bytes;
        // damaged, refused with the reason.
        let export = |session: &Path, out: &Path| {
            Command::new(handclay())
                .args(["clay", "export"])
                .arg(session)
                .args(["--format", "ply"])
                .arg(out)
                .output()
                .unwrap()
        };
        let again = dir.join("again.ply");
        let o = export(&dir.join("session.hcvol"), &again);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            std::fs::read(&again).unwrap() == std::fs::read(dir.join("clay.ply")).unwrap(),
            "{mode}: the session's clay differs from the demo's"
        );
        let mut bytes = std::fs::read(dir.join("session.hcvol")).unwrap();
        let at = bytes.len() / 2;
        bytes[at] ^= 0x10;
        let damaged = dir.join("damaged.hcvol");
        std::fs::write(&damaged, bytes).unwrap();
        let o = export(&damaged, &again);
        let said = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && said.contains("checksum"),
            "a damaged session: {said}"
        );
    }
}

#[test]
fn the_check_agrees_with_meshlab_and_trimesh() {
    let dir = std::env::temp_dir().join(format!("hc-clay-check-{}", std::process::id()));
    // Sculpted by the scripted fingers: the surface folds through itself (the lips).
    demo("fingers", None, &dir);
    // STL: the same triangles for every reader (OBJ and PLY quads are split by each its own way).
    let (ours, ok, theirs) = both(&dir.join("clay.stl"));
    // Measured here: 57 of 12 288 (MeshLab: the same 57). A fold-free clay makes it 0; the
    // counts must agree either way.
    let n = ours["self_intersecting_triangles"].as_u64().unwrap();
    assert_eq!(
        Some(n),
        theirs["self_intersecting"].as_u64(),
        "{ours} / {theirs}"
    );
    assert_eq!(ok, n == 0 && ours["solid"] == true, "{ours}");
    assert_eq!(ours["closed"], theirs["watertight"]);
    assert_eq!(ours["oriented"], theirs["winding_consistent"]);
    let (v, w) = (
        ours["volume"].as_f64().unwrap(),
        theirs["volume"].as_f64().unwrap(),
    );
    assert!(((v - w) / w).abs() < 1e-6, "volume {v} vs {w}");
    // OBJ and PLY of the same clay: the same closedness and volume by our reader.
    for f in ["clay.obj", "clay.ply"] {
        let (o, _, _) = both(&dir.join(f));
        assert_eq!(o["closed"], true, "{f}: {o}");
        let vf = o["volume"].as_f64().unwrap();
        assert!(((vf - v) / v).abs() < 1e-6, "{f}: volume {vf} vs {v}");
    }

    // Two palm steps: hardly touched, a valid solid by both.
    demo("palm", Some("2"), &dir);
    let (ours, ok, theirs) = both(&dir.join("clay.stl"));
    assert!(ok && ours["solid"] == true, "{ours}");
    assert_eq!(theirs["self_intersecting"], 0, "{theirs}");
    assert_eq!(theirs["watertight"], true);
    assert!(ours["thinnest_wall"].as_f64().unwrap() > 50.0, "{ours}");

    // Two boxes through each other (triangles, so that both readers test the same ones).
    let boxes = dir.join("two-boxes.obj");
    let mut obj = String::new();
    for (k, o) in [[0.0, 0.0, 0.0], [5.0, 4.0, 3.0]].iter().enumerate() {
        for i in 0..8 {
            let c = [i & 1, i >> 1 & 1, i >> 2 & 1];
            obj += &format!(
                "v {} {} {}\n",
                o[0] + 10.0 * c[0] as f64,
                o[1] + 10.0 * c[1] as f64,
                o[2] + 10.0 * c[2] as f64
            );
        }
        let b = 8 * k + 1;
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            obj += &format!("f {} {} {}\n", b + q[0], b + q[1], b + q[2]);
            obj += &format!("f {} {} {}\n", b + q[0], b + q[2], b + q[3]);
        }
    }
    std::fs::write(&boxes, obj).unwrap();
    let (ours, ok, theirs) = both(&boxes);
    let n = ours["self_intersecting_triangles"].as_u64().unwrap();
    assert!(n > 0 && !ok, "{ours}");
    assert_eq!(
        theirs["self_intersecting_exact"],
        theirs["self_intersecting"]
    );
    assert_eq!(
        Some(n),
        theirs["self_intersecting"].as_u64(),
        "{ours} / {theirs}"
    );
    assert_eq!(ours["closed"], true);

    // Not a mesh: a clear error, no report.
    let bad = dir.join("not-a-mesh.stl");
    std::fs::write(&bad, b"solid nothing\nfacet oops\n").unwrap();
    let o = Command::new(handclay())
        .args(["clay", "check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not-a-mesh.stl"), "{err}");
    let empty = dir.join("empty.obj");
    std::fs::write(&empty, b"").unwrap();
    let o = Command::new(handclay())
        .args(["clay", "check"])
        .arg(&empty)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no faces"));
    let o = Command::new(handclay())
        .args(["clay", "check", "mesh.txt"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a .obj, .ply or .stl"));
    let _ = std::fs::remove_dir_all(&dir);
}
