//! Exports re-read by independent readers (tobj, ply-rs, stl_io): same vertex count, a closed
//! consistently oriented 2-manifold, the same volume.

use handclay_clay::export::{self, Format};
use handclay_clay::{Clay, ClayConfig, Primitive};
use handclay_geometry::mesh::Point;
use std::collections::HashMap;
use std::path::PathBuf;

fn sculpted() -> Clay {
    let mut c = Clay::new(ClayConfig::cube(4, 2)).unwrap();
    let t = c.surface.bounds().1.z;
    let s = |x: f64, z: f64| {
        [Primitive::Sphere {
            c: Point::new(x, 3.0, z),
            r: 8.0,
        }]
    };
    c.step(&s(5.0, t + 10.0), &s(5.0, t + 3.0)).unwrap();
    c.step(&s(-12.0, t + 10.0), &s(-12.0, t + 2.0)).unwrap();
    c
}

fn out_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("handclay-clay-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Every directed edge once, and its reverse once: closed, oriented, manifold along edges.
fn check_closed_oriented(tris: &[[usize; 3]]) {
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for t in tris {
        for i in 0..3 {
            *directed.entry((t[i], t[(i + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} has no twin");
    }
}

fn volume(pos: &[[f64; 3]], tris: &[[usize; 3]]) -> f64 {
    let p = |i: usize| Point::from(pos[i]);
    tris.iter()
        .map(|t| p(t[0]).dot(&p(t[1]).cross(&p(t[2]))))
        .sum::<f64>()
        / 6.0
}

#[test]
fn obj_reread_by_tobj() {
    let c = sculpted();
    let path = out_path("clay.obj");
    export::write(&c.mesh(), Format::Obj, &path).unwrap();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(&path, &opts).unwrap();
    assert_eq!(models.len(), 1);
    let m = &models[0].mesh;
    let pos: Vec<[f64; 3]> = m
        .positions
        .chunks(3)
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let tris: Vec<[usize; 3]> = m
        .indices
        .chunks(3)
        .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
        .collect();
    assert_eq!(pos.len(), c.surface.data.len());
    assert_eq!(tris.len(), 2 * c.surface.faces().len());
    check_closed_oriented(&tris);
    let (v, v0) = (volume(&pos, &tris), c.volume());
    assert!(((v - v0) / v0).abs() < 1e-6, "{v} vs {v0}");
}

#[test]
fn ply_reread_by_ply_rs() {
    use ply_rs::ply::Property;
    let c = sculpted();
    let path = out_path("clay.ply");
    export::write(&c.mesh(), Format::Ply, &path).unwrap();
    let mut f = std::fs::File::open(&path).unwrap();
    let parser = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new();
    let ply = parser.read_ply(&mut f).unwrap();
    let get = |e: &ply_rs::ply::DefaultElement, k: &str| match e[k] {
        Property::Double(v) => v,
        ref p => panic!("{k}: {p:?}"),
    };
    let pos: Vec<[f64; 3]> = ply.payload["vertex"]
        .iter()
        .map(|e| [get(e, "x"), get(e, "y"), get(e, "z")])
        .collect();
    let mut tris = Vec::new();
    for e in &ply.payload["face"] {
        let Property::ListInt(ref q) = e["vertex_indices"] else {
            panic!("face list type")
        };
        assert_eq!(q.len(), 4);
        let q: Vec<usize> = q.iter().map(|&i| i as usize).collect();
        tris.push([q[0], q[1], q[2]]);
        tris.push([q[0], q[2], q[3]]);
    }
    assert_eq!(pos.len(), c.surface.data.len());
    // Doubles: the positions come back bit for bit.
    for (a, b) in pos.iter().zip(&c.surface.data) {
        assert_eq!(Point::from(*a), *b);
    }
    check_closed_oriented(&tris);
    let (v, v0) = (volume(&pos, &tris), c.volume());
    assert!(((v - v0) / v0).abs() < 1e-12, "{v} vs {v0}");
}

#[test]
fn stl_reread_by_stl_io() {
    let c = sculpted();
    let path = out_path("clay.stl");
    export::write(&c.mesh(), Format::Stl, &path).unwrap();
    let mut f = std::fs::File::open(&path).unwrap();
    let mesh = stl_io::read_stl(&mut f).unwrap();
    mesh.validate().unwrap();
    // stl_io merges identical coordinates: watertight means every vertex comes back once.
    assert_eq!(mesh.vertices.len(), c.surface.data.len());
    let pos: Vec<[f64; 3]> = mesh
        .vertices
        .iter()
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let tris: Vec<[usize; 3]> = mesh.faces.iter().map(|t| t.vertices).collect();
    check_closed_oriented(&tris);
    // Stored normals point outwards, agreeing with the winding.
    for t in &mesh.faces {
        let p = t.vertices.map(|i| Point::from(pos[i]));
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let s = Point::new(t.normal[0] as f64, t.normal[1] as f64, t.normal[2] as f64);
        assert!(n.dot(&s) >= 0.0);
    }
    let (v, v0) = (volume(&pos, &tris), c.volume());
    assert!(
        ((v - v0) / v0).abs() < 1e-5,
        "{v} vs {v0} (f32 coordinates)"
    );
}
