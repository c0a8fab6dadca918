//! Boundary faces of the voxel model as a quad mesh, for shaded views.

use crate::grid::VoxelModel;
use handclay_geometry::{Point, QuadMesh};
use std::collections::HashMap;

/// Quads on every face between a model cell and a non-model cell, counter-clockwise seen from
/// outside; `inner` selects the inner model (BLACK) instead of the outer (BLACK + GRAY).
/// Vertices are shared between quads.
pub fn boundary_mesh(model: &VoxelModel, inner: bool) -> QuadMesh {
    let mut mesh = QuadMesh::default();
    if model.is_empty() {
        return mesh;
    }
    let occ = |c: [i64; 3]| {
        if inner {
            model.cell_inner(c)
        } else {
            model.cell_outer(c)
        }
    };
    let mut ids: HashMap<[i64; 3], u32> = HashMap::new();
    let mut vid = |mesh: &mut QuadMesh, v: [i64; 3]| -> u32 {
        *ids.entry(v).or_insert_with(|| {
            mesh.positions.push(model.cell_min(v));
            mesh.positions.len() as u32 - 1
        })
    };
    let lo = model.lo.map(|v| v as i64);
    let d = model.dims.map(|v| v as i64);
    // For each axis and side: the face's 4 corners (offsets), ordered CCW seen from outside.
    const FACES: [([i64; 3], [[i64; 3]; 4]); 6] = [
        ([-1, 0, 0], [[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0]]),
        ([1, 0, 0], [[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1]]),
        ([0, -1, 0], [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]]),
        ([0, 1, 0], [[0, 1, 0], [0, 1, 1], [1, 1, 1], [1, 1, 0]]),
        ([0, 0, -1], [[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]]),
        ([0, 0, 1], [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]),
    ];
    for z in lo[2]..lo[2] + d[2] {
        for y in lo[1]..lo[1] + d[1] {
            for x in lo[0]..lo[0] + d[0] {
                let c = [x, y, z];
                if !occ(c) {
                    continue;
                }
                for (n, corners) in FACES {
                    if occ([x + n[0], y + n[1], z + n[2]]) {
                        continue;
                    }
                    let f = corners.map(|o| vid(&mut mesh, [x + o[0], y + o[1], z + o[2]]));
                    mesh.faces.push(f);
                }
            }
        }
    }
    mesh
}

/// Centre of a mesh's bounding box (for framing views).
pub fn mesh_centre(mesh: &QuadMesh) -> Option<Point> {
    let first = *mesh.positions.first()?;
    let (mut lo, mut hi) = (first, first);
    for p in &mesh.positions {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    Some((lo + hi) / 2.0)
}
