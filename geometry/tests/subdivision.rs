//! Catmull–Clark: counts, the cube's corner values, and agreement with an independent textbook
//! implementation written here without the sparse-matrix machinery.

use handclay_geometry::mesh::{Point, QuadMesh};
use handclay_geometry::subdivision::{subdivide, Subdivision};
use std::collections::HashMap;

/// Face points, edge points (keyed by their edge) and vertex points.
type Refined = (Vec<Point>, HashMap<(u32, u32), Point>, Vec<Point>);

/// Textbook Catmull–Clark (face points, edge points, vertex points computed directly), returning
/// the new points keyed by what they came from so the comparison does not depend on ordering.
fn textbook(mesh: &QuadMesh) -> Refined {
    let fp: Vec<Point> = mesh
        .faces
        .iter()
        .map(|f| f.iter().map(|&v| mesh.positions[v as usize]).sum::<Point>() / 4.0)
        .collect();
    let mut edge_faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (fi, f) in mesh.faces.iter().enumerate() {
        for i in 0..4 {
            let (a, b) = (f[i], f[(i + 1) % 4]);
            edge_faces.entry((a.min(b), a.max(b))).or_default().push(fi);
        }
    }
    let ep: HashMap<(u32, u32), Point> = edge_faces
        .iter()
        .map(|(&(a, b), fs)| {
            let mid = (mesh.positions[a as usize] + mesh.positions[b as usize]) / 2.0;
            let fmean = fs.iter().map(|&f| fp[f]).sum::<Point>() / fs.len() as f64;
            ((a, b), (mid + fmean) / 2.0)
        })
        .collect();
    let vp: Vec<Point> = (0..mesh.positions.len())
        .map(|v| {
            let vf: Vec<usize> = (0..mesh.faces.len())
                .filter(|&f| mesh.faces[f].contains(&(v as u32)))
                .collect();
            let ve: Vec<(u32, u32)> = edge_faces
                .keys()
                .filter(|e| e.0 == v as u32 || e.1 == v as u32)
                .copied()
                .collect();
            let n = ve.len() as f64;
            let f = vf.iter().map(|&f| fp[f]).sum::<Point>() / vf.len() as f64;
            let r = ve
                .iter()
                .map(|e| (mesh.positions[e.0 as usize] + mesh.positions[e.1 as usize]) / 2.0)
                .sum::<Point>()
                / n;
            (f + r * 2.0 + mesh.positions[v] * (n - 3.0)) / n
        })
        .collect();
    (fp, ep, vp)
}

#[test]
fn cube_counts_and_corner_values() {
    let cube = QuadMesh::cube(1.0, 1);
    cube.validate().unwrap();
    assert_eq!((cube.positions.len(), cube.faces.len()), (8, 6));
    let l1 = subdivide(&cube, 1).unwrap();
    let l2 = subdivide(&cube, 2).unwrap();
    assert_eq!((l1.positions.len(), l1.faces.len()), (26, 24));
    assert_eq!((l2.positions.len(), l2.faces.len()), (98, 96));
    l1.validate().unwrap();
    l2.validate().unwrap();
    // Vertex points come first, in input order: corner (1,1,1) is input vertex with all coords 1.
    let corner = cube
        .positions
        .iter()
        .position(|p| p.x > 0.0 && p.y > 0.0 && p.z > 0.0)
        .unwrap();
    for c in l1.positions[corner].iter() {
        assert!((c - 5.0 / 9.0).abs() < 1e-15, "level 1 corner {c}");
    }
    for c in l2.positions[corner].iter() {
        assert!((c - 55.0 / 108.0).abs() < 1e-15, "level 2 corner {c}");
    }
}

#[test]
fn matches_textbook_on_split_cube_and_hand_lattice() {
    let hand = handclay_geometry::hand::HandModel::default_adult();
    for mesh in [
        QuadMesh::cube(1.0, 8),
        QuadMesh::cube(3.0, 3),
        hand.lattice.mesh.clone(),
    ] {
        let nv = mesh.positions.len();
        let out = subdivide(&mesh, 1).unwrap();
        let (fp, ep, vp) = textbook(&mesh);
        assert_eq!(out.positions.len(), nv + ep.len() + fp.len());
        for (v, p) in vp.iter().enumerate() {
            assert!((out.positions[v] - p).norm() < 1e-12, "vertex point {v}");
        }
        for (f, p) in fp.iter().enumerate() {
            assert!(
                (out.positions[nv + ep.len() + f] - p).norm() < 1e-12,
                "face point {f}"
            );
        }
        // Edge points: child faces 4f+i hold (vertex i, edge point of edge i, face point, edge point of edge i-1).
        for (fi, f) in mesh.faces.iter().enumerate() {
            for i in 0..4 {
                let child = out.faces[4 * fi + i];
                assert_eq!(child[0] as usize, f[i] as usize);
                assert_eq!(child[2] as usize, nv + ep.len() + fi);
                let (a, b) = (f[i], f[(i + 1) % 4]);
                let want = ep[&(a.min(b), a.max(b))];
                assert!(
                    (out.positions[child[1] as usize] - want).norm() < 1e-12,
                    "edge point"
                );
            }
        }
        out.validate().unwrap();
    }
}

#[test]
fn split_cube_8x8_two_levels() {
    let mesh = QuadMesh::cube(1.0, 8);
    assert_eq!((mesh.positions.len(), mesh.faces.len()), (386, 384));
    let out = subdivide(&mesh, 2).unwrap();
    assert_eq!(out.faces.len(), 384 * 16);
    // Euler characteristic of a sphere: V − E + F = 2, with E = 2F for quads.
    assert_eq!(
        out.positions.len() as i64 - 2 * out.faces.len() as i64 + out.faces.len() as i64,
        2
    );
    out.validate().unwrap();
    // The cube's symmetry survives: the point set is invariant under x -> -x.
    let key = |p: &Point| {
        (
            (p.x * 1e9).round() as i64,
            (p.y * 1e9).round() as i64,
            (p.z * 1e9).round() as i64,
        )
    };
    let set: std::collections::HashSet<_> = out.positions.iter().map(key).collect();
    for p in &out.positions {
        assert!(set.contains(&key(&Point::new(-p.x, p.y, p.z))));
    }
    // Away from the cube's edges the faces are flat, so points stay on the face planes.
    for p in &out.positions {
        let m = p.x.abs().max(p.y.abs()).max(p.z.abs());
        let inner = [p.x, p.y, p.z].iter().filter(|c| c.abs() < 0.5).count();
        if inner == 2 {
            assert!(
                (m - 1.0).abs() < 1e-12,
                "a point in a face's middle left its plane: {p:?}"
            );
        }
    }
    // The volume shrinks but stays close for a finely split cube.
    let v = out.volume();
    assert!(v < 8.0 && v > 7.5, "volume {v}");
}

#[test]
fn matrix_composition_equals_repeated_refinement() {
    let mesh = QuadMesh::cube(2.0, 2);
    let twice = subdivide(&subdivide(&mesh, 1).unwrap(), 1).unwrap();
    let direct = Subdivision::new(&mesh, 2).unwrap().apply(&mesh.positions);
    assert_eq!(twice.faces, direct.faces);
    for (a, b) in twice.positions.iter().zip(&direct.positions) {
        assert!((a - b).norm() < 1e-12);
    }
    // Rows of A are affine combinations.
    let s = Subdivision::new(&mesh, 2).unwrap();
    for r in 0..s.n_points() {
        let sum: f64 = s.matrix.row(r).map(|(_, w)| w).sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }
}

#[test]
fn open_or_non_quad_meshes_are_refused() {
    let mut open = QuadMesh::cube(1.0, 1);
    open.faces.pop();
    assert!(open.validate().is_err());
    assert!(subdivide(&open, 1).is_err());
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let e = QuadMesh::from_obj_str(tri).unwrap_err();
    assert!(e.to_string().contains("only quads"), "{e}");
    let bad = "v 0 0 0\nv 1 0 nan_or_garbage\n";
    assert!(QuadMesh::from_obj_str(bad).is_err());
    let mut flipped = QuadMesh::cube(1.0, 1);
    flipped.faces[0].reverse();
    assert!(flipped
        .validate()
        .unwrap_err()
        .to_string()
        .contains("oriented"));
}
