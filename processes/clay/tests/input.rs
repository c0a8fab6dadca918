//! Bad input gets a clear error: lattices that are not closed quad meshes, NaN poses, config
//! and sequence mistakes.

use handclay_clay::config::LatticeShape;
use handclay_clay::sequence::Sequence;
use handclay_clay::tools::{hand_tools, ToolKind};
use handclay_clay::{Clay, ClayConfig, ClayError};
use handclay_geometry::hand::HandModel;
use handclay_geometry::mesh::QuadMesh;

fn obj_clay(text: &str, name: &str) -> Result<Clay, ClayError> {
    let dir = std::env::temp_dir().join(format!("handclay-clay-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let mut cfg = ClayConfig::default();
    cfg.lattice.shape = LatticeShape::Obj;
    cfg.lattice.obj = Some(path);
    Clay::new(cfg)
}

#[test]
fn a_closed_quad_obj_lattice_works() {
    let text = QuadMesh::cube(30.0, 2).to_obj_string("");
    let c = obj_clay(&text, "ok.obj").unwrap();
    assert_eq!(c.surface.faces().len(), 24 * 16);
}

#[test]
fn non_quad_obj_lattice_is_refused() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n";
    let e = obj_clay(text, "tet.obj").unwrap_err().to_string();
    assert!(e.contains("tet.obj") && e.contains("only quads"), "{e}");
}

#[test]
fn open_obj_lattice_is_refused() {
    let mut cube = QuadMesh::cube(30.0, 1);
    cube.faces.pop();
    let e = obj_clay(&cube.to_obj_string(""), "open.obj")
        .unwrap_err()
        .to_string();
    assert!(e.contains("open.obj") && e.contains("not closed"), "{e}");
}

#[test]
fn nan_pose_is_refused_naming_the_joint() {
    let model = HandModel::default_adult();
    let mut pose = model.flat_pose();
    pose.dof[7] = f64::NAN;
    let e = hand_tools(
        &model,
        &pose,
        ToolKind::Fingers,
        &ClayConfig::default().tools,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("index_mp_flex") && e.contains("not a finite"),
        "{e}"
    );
}

#[test]
fn config_mistakes_name_file_and_key() {
    let bad = handclay_clay::config::DEFAULT_TOML.replace("per_face = 8", "per_fac = 8");
    let e = ClayConfig::parse(&bad, "my.toml").unwrap_err().to_string();
    assert!(e.contains("my.toml") && e.contains("per_fac"), "{e}");
    let bad = handclay_clay::config::DEFAULT_TOML.replace("levels = 2", "levels = 9");
    let e = ClayConfig::parse(&bad, "my.toml").unwrap_err().to_string();
    assert!(e.contains("lattice.levels"), "{e}");
}

#[test]
fn sequence_mistakes_name_the_key() {
    let text = "name = \"x\"\ntools = \"fingers\"\n[[key]]\nname = \"a\"\n[[key]]\nname = \"b\"\nsteps = 3\nindex_flex = 3.0\n";
    let e = Sequence::parse(text, "seq.toml").unwrap_err().to_string();
    assert!(e.contains("seq.toml") && e.contains("index_flex"), "{e}");
}

#[test]
fn shipped_sequences_reach_the_clay() {
    let model = HandModel::default_adult();
    for mode in ["fingers", "palm", "wheel"] {
        let seq = Sequence::shipped(mode).unwrap();
        let cfg = ClayConfig::default();
        let mut clay = Clay::new(cfg.clone()).unwrap();
        clay.wheel_deg_per_step = seq.wheel_deg_per_step;
        let poses = seq.poses(&model.spec, None).unwrap();
        let tools: Vec<_> = poses
            .iter()
            .map(|p| hand_tools(&model, p, seq.tools, &cfg.tools).unwrap())
            .collect();
        let first = clay.step(&tools[0], &tools[0]).unwrap();
        assert_eq!(
            first.moved, 0,
            "{mode}: the sequence starts clear of the clay"
        );
        let v0 = clay.volume();
        let moved: usize = tools
            .windows(2)
            .map(|w| clay.step(&w[0], &w[1]).unwrap().moved)
            .sum();
        assert!(moved > 20, "{mode}: only {moved} points touched");
        assert!(clay.volume() < v0, "{mode}: pushing removes volume");
    }
}
