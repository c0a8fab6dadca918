//! Catmull–Clark against OpenSubdiv: reference points produced by Blender's Subdivision Surface
//! modifier (OpenSubdiv inside) with `scripts/opensubdiv_reference.py`, stored in fixtures/.
//! Blender works in float32, so agreement is to float precision (~1e-7 relative).

use handclay_geometry::mesh::QuadMesh;
use handclay_geometry::subdivision::subdivide;
use handclay_tests::{fixture, match_point_sets, read_points};

fn check(obj: &str, levels: usize, reference: &str) {
    let mesh = QuadMesh::read_obj(&fixture(obj)).unwrap();
    let ours = subdivide(&mesh, levels).unwrap();
    let theirs = read_points(&fixture(reference));
    assert_eq!(ours.positions.len(), theirs.len(), "{obj}: vertex count");
    let scale = ours.positions.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let (worst, one_to_one) = match_point_sets(&ours.positions, &theirs, scale / 50.0);
    let (worst_back, _) = match_point_sets(&theirs, &ours.positions, scale / 50.0);
    let tol = 4.0 * f32::EPSILON as f64 * scale;
    assert!(one_to_one, "{obj}: points do not match one to one");
    assert!(
        worst <= tol && worst_back <= tol,
        "{obj} level {levels}: worst {worst:e} / {worst_back:e} > {tol:e}"
    );
}

#[test]
fn split_cube_8x8_agrees_with_opensubdiv() {
    check("cube8.obj", 1, "cube8.osd1.txt");
    check("cube8.obj", 2, "cube8.osd2.txt");
}

#[test]
fn hand_lattice_agrees_with_opensubdiv() {
    check("hand-lattice.obj", 2, "hand-lattice.osd2.txt");
}
