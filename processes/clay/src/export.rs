//! Export of the clay's surface (the subdivided quads, or the volumetric clay's triangles) as
//! OBJ, PLY (binary, f64) and binary STL (quads split along their 0–2 diagonal, f32). All three share vertices by
//! index or by identical coordinates, so the result is watertight, and keep the outward
//! counter-clockwise orientation of the surface.

use crate::volume::TriMesh;
use crate::ClayError;
use handclay_geometry::mesh::{Point, QuadMesh};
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
        Format::Ply => ply_bytes(&mesh.positions, &mesh.faces),
        Format::Stl => stl_bytes(&mesh.positions, mesh.triangles()),
    }
}

pub fn write(mesh: &QuadMesh, format: Format, path: &Path) -> Result<(), ClayError> {
    std::fs::write(path, to_bytes(mesh, format)).map_err(|e| ClayError::io(path, e))
}

/// The volumetric clay's surface (triangles) in the same three formats.
pub fn triangles_to_bytes(mesh: &TriMesh, format: Format) -> Vec<u8> {
    match format {
        Format::Obj => {
            use std::fmt::Write;
            let mut s =
                String::with_capacity(mesh.positions.len() * 40 + mesh.triangles.len() * 24);
            s.push_str("# handclay volumetric clay surface (marching tetrahedra), mm, z up\n");
            for p in &mesh.positions {
                let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
            }
            for t in &mesh.triangles {
                let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
            }
            s.into_bytes()
        }
        Format::Ply => ply_bytes(&mesh.positions, &mesh.triangles),
        Format::Stl => stl_bytes(&mesh.positions, mesh.triangles.iter().copied()),
    }
}

pub fn write_triangles(mesh: &TriMesh, format: Format, path: &Path) -> Result<(), ClayError> {
    std::fs::write(path, triangles_to_bytes(mesh, format)).map_err(|e| ClayError::io(path, e))
}

fn ply_bytes<const N: usize>(positions: &[Point], faces: &[[u32; N]]) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment handclay clay surface, mm, z up\n\
         element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        positions.len(),
        faces.len()
    );
    let mut out = header.into_bytes();
    out.reserve(positions.len() * 24 + faces.len() * (1 + 4 * N));
    for p in positions {
        for c in p.iter() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in faces {
        out.push(N as u8);
        for &i in f {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}

fn stl_bytes(positions: &[Point], tris: impl Iterator<Item = [u32; 3]>) -> Vec<u8> {
    let tris: Vec<[u32; 3]> = tris.collect();
    // A binary STL header must not start with "solid" (readers would take it for ASCII).
    let mut out = vec![0u8; 80];
    let title = b"handclay clay surface, binary STL, mm, z up";
    out[..title.len()].copy_from_slice(title);
    out.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    out.reserve(tris.len() * 50);
    let f32p = |i: u32| positions[i as usize].map(|c| c as f32);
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
