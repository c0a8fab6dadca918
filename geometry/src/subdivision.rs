//! Catmull–Clark subdivision of closed quad meshes, as a sparse weight matrix.
//!
//! Vertex rule: the standard v' = (F + 2R + (n − 3)P) / n (SEED-NOTES §2: the thesis prints a
//! different one). Edge point = (mean of the two face points + edge midpoint) / 2; face point =
//! face centroid. These are OpenSubdiv's Catmull–Clark rules for closed meshes without creases.
//!
//! Ordering of the refined mesh (documented for the OBJ writer and for consumers):
//! - vertices: first the n_v vertex points (same order as the input vertices), then one edge
//!   point per input edge (edges numbered in order of first appearance walking faces f = 0, 1, …
//!   and their corners i = 0..3, edge i going from corner i to corner i + 1), then one face point
//!   per input face (same order as the faces);
//! - faces: face f yields children 4f + i, i = 0..3; child i is
//!   (vertex point of corner i, edge point of edge i, face point of f, edge point of edge i − 1),
//!   so orientation is kept and child i touches input corner i.

use crate::mesh::{MeshError, QuadMesh};
use crate::sparse::Csr;
use std::collections::HashMap;

/// One level of refinement: topology of the refined mesh and the weights producing its points.
#[derive(Clone, Debug)]
pub struct Refinement {
    pub faces: Vec<[u32; 4]>,
    pub weights: Csr,
}

/// Refines the topology of a closed quad mesh once.
pub fn refine(faces: &[[u32; 4]], n_vertices: usize) -> Result<Refinement, MeshError> {
    let mut edge_id: HashMap<(u32, u32), u32> = HashMap::new();
    let mut edges: Vec<(u32, u32)> = Vec::new();
    let mut edge_faces: Vec<Vec<u32>> = Vec::new();
    let mut face_edges: Vec<[u32; 4]> = Vec::with_capacity(faces.len());
    for (fi, f) in faces.iter().enumerate() {
        let mut fe = [0u32; 4];
        for i in 0..4 {
            let (a, b) = (f[i], f[(i + 1) % 4]);
            let key = (a.min(b), a.max(b));
            let id = *edge_id.entry(key).or_insert_with(|| {
                edges.push(key);
                edge_faces.push(Vec::new());
                (edges.len() - 1) as u32
            });
            edge_faces[id as usize].push(fi as u32);
            fe[i] = id;
        }
        face_edges.push(fe);
    }
    for (e, fs) in edge_faces.iter().enumerate() {
        if fs.len() != 2 {
            return Err(MeshError::NotClosed {
                a: edges[e].0,
                b: edges[e].1,
                n: fs.len(),
            });
        }
    }
    let nv = n_vertices;
    let ne = edges.len();
    let nf = faces.len();
    let mut vert_faces: Vec<Vec<u32>> = vec![Vec::new(); nv];
    let mut vert_edges: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            vert_faces[v as usize].push(fi as u32);
        }
    }
    for (e, &(a, b)) in edges.iter().enumerate() {
        vert_edges[a as usize].push(e as u32);
        vert_edges[b as usize].push(e as u32);
    }

    let face_point =
        |fi: usize| -> Vec<(u32, f64)> { faces[fi].iter().map(|&v| (v, 0.25)).collect() };
    let mut rows: Vec<Vec<(u32, f64)>> = Vec::with_capacity(nv + ne + nf);
    for v in 0..nv {
        let n = vert_edges[v].len();
        if n == 0 {
            return Err(MeshError::Unused { vertex: v });
        }
        let nf_v = vert_faces[v].len();
        let nn = n as f64;
        let mut row: Vec<(u32, f64)> = Vec::new();
        // F / n: mean of the adjacent face points.
        for &f in &vert_faces[v] {
            for (c, w) in face_point(f as usize) {
                row.push((c, w / nf_v as f64 / nn));
            }
        }
        // 2R / n: mean of the adjacent edge midpoints.
        for &e in &vert_edges[v] {
            let (a, b) = edges[e as usize];
            row.push((a, 2.0 * 0.5 / nn / nn));
            row.push((b, 2.0 * 0.5 / nn / nn));
        }
        row.push((v as u32, (nn - 3.0) / nn));
        rows.push(row);
    }
    for (e, &(a, b)) in edges.iter().enumerate() {
        let mut row = vec![(a, 0.25), (b, 0.25)];
        for &f in &edge_faces[e] {
            for (c, w) in face_point(f as usize) {
                row.push((c, w * 0.25));
            }
        }
        rows.push(row);
    }
    for fi in 0..nf {
        rows.push(face_point(fi));
    }
    let weights = Csr::from_rows(nv, &rows);

    let mut out_faces = Vec::with_capacity(4 * nf);
    for (fi, f) in faces.iter().enumerate() {
        let fe = face_edges[fi];
        let fp = (nv + ne + fi) as u32;
        for i in 0..4 {
            out_faces.push([f[i], (nv as u32) + fe[i], fp, (nv as u32) + fe[(i + 3) % 4]]);
        }
    }
    Ok(Refinement {
        faces: out_faces,
        weights,
    })
}

/// A subdivision surface of fixed topology: the composed matrix A (data points = A · control
/// points) and the faces of the finest level.
#[derive(Clone, Debug)]
pub struct Subdivision {
    pub levels: usize,
    pub control_faces: Vec<[u32; 4]>,
    pub n_control: usize,
    pub faces: Vec<[u32; 4]>,
    pub matrix: Csr,
}

impl Subdivision {
    pub fn new(control: &QuadMesh, levels: usize) -> Result<Self, MeshError> {
        control.validate()?;
        Self::from_topology(&control.faces, control.positions.len(), levels)
    }

    pub fn from_topology(
        faces: &[[u32; 4]],
        n_vertices: usize,
        levels: usize,
    ) -> Result<Self, MeshError> {
        let mut matrix = Csr::identity(n_vertices);
        let mut cur_faces = faces.to_vec();
        let mut cur_n = n_vertices;
        for _ in 0..levels {
            let r = refine(&cur_faces, cur_n)?;
            matrix = r.weights.matmul(&matrix);
            cur_n = r.weights.rows;
            cur_faces = r.faces;
        }
        Ok(Subdivision {
            levels,
            control_faces: faces.to_vec(),
            n_control: n_vertices,
            faces: cur_faces,
            matrix,
        })
    }

    pub fn n_points(&self) -> usize {
        self.matrix.rows
    }

    /// The refined mesh for these control points.
    pub fn apply(&self, control: &[crate::mesh::Point]) -> QuadMesh {
        QuadMesh {
            positions: self.matrix.apply(control),
            faces: self.faces.clone(),
        }
    }
}

/// Subdivides a closed quad mesh `levels` times.
pub fn subdivide(mesh: &QuadMesh, levels: usize) -> Result<QuadMesh, MeshError> {
    Ok(Subdivision::new(mesh, levels)?.apply(&mesh.positions))
}
