//! Export of the clay's surface (the subdivided quads) as OBJ, PLY (binary, quads, f64) and
//! binary STL (the quads split along their 0–2 diagonal, f32). All three share vertices by
//! index or by identical coordinates, so the result is watertight, and keep the outward
//! counter-clockwise orientation of the surface.

use crate::ClayError;
use handclay_geometry::mesh::QuadMesh;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Obj,
    Ply,
    Stl,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Ply => "ply",
            Format::Stl => "stl",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "obj" => Some(Format::Obj),
            "ply" => Some(Format::Ply),
            "stl" => Some(Format::Stl),
            _ => None,
        }
    }
}

pub fn to_bytes(mesh: &QuadMesh, format: Format) -> Vec<u8> {
    match format {
        Format::Obj => mesh
            .to_obj_string("handclay clay surface (Catmull–Clark data points), mm, z up")
            .into_bytes(),
        Format::Ply => ply_bytes(mesh),
        Format::Stl => stl_bytes(mesh),
    }
}

pub fn write(mesh: &QuadMesh, format: Format, path: &Path) -> Result<(), ClayError> {
    std::fs::write(path, to_bytes(mesh, format)).map_err(|e| ClayError::io(path, e))
}

fn ply_bytes(mesh: &QuadMesh) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment handclay clay surface, mm, z up\n\
         element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.faces.len()
    );
    let mut out = header.into_bytes();
    out.reserve(mesh.positions.len() * 24 + mesh.faces.len() * 17);
    for p in &mesh.positions {
        for c in p.iter() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in &mesh.faces {
        out.push(4);
        for &i in f {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}

fn stl_bytes(mesh: &QuadMesh) -> Vec<u8> {
    let tris: Vec<[u32; 3]> = mesh.triangles().collect();
    // A binary STL header must not start with "solid" (readers would take it for ASCII).
    let mut out = vec![0u8; 80];
    let title = b"handclay clay surface, binary STL, mm, z up";
    out[..title.len()].copy_from_slice(title);
    out.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    out.reserve(tris.len() * 50);
    let f32p = |i: u32| mesh.positions[i as usize].map(|c| c as f32);
    for t in &tris {
        let [a, b, c] = t.map(f32p);
        let n = (b - a).cross(&(c - a));
        let l = n.norm();
        let n = if l > 0.0 { n / l } else { n };
        for v in [n, a, b, c] {
            for k in 0..3 {
                out.extend_from_slice(&v[k].to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}
