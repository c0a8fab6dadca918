//! The clay's surface: control lattice, the subdivision matrix A (data = A · control), its
//! transpose (which data rows a control point reaches), and the current data points.

use crate::config::{ClayConfig, LatticeShape};
use crate::ClayError;
use handclay_geometry::mesh::{Point, QuadMesh};
use handclay_geometry::sparse::Csr;
use handclay_geometry::subdivision::Subdivision;

#[derive(Clone, Debug)]
pub struct ClaySurface {
    pub control: Vec<Point>,
    pub subdivision: Subdivision,
    /// Aᵀ: row c lists the data points control point c influences.
    pub transpose: Csr,
    /// Data points, always equal to A · control bit for bit (rows are recomputed by the same
    /// gather as `Csr::apply_into`, never patched incrementally).
    pub data: Vec<Point>,
    /// Generation marks for the local update (avoids clearing a full-size array every step).
    mark: Vec<u32>,
    generation: u32,
    /// Every weight of A is ≥ 0: each data point a convex combination of control points
    /// (Catmull–Clark's are), so the control points' box holds the data's.
    convex: bool,
}

impl ClaySurface {
    /// From a lattice that must be a closed, oriented quad 2-manifold.
    pub fn new(lattice: &QuadMesh, levels: usize, origin: &str) -> Result<Self, ClayError> {
        let lat_err = |err| ClayError::Lattice {
            origin: origin.to_string(),
            err,
        };
        lattice.validate().map_err(lat_err)?;
        let subdivision = Subdivision::new(lattice, levels).map_err(lat_err)?;
        Ok(Self::from_parts(lattice.positions.clone(), subdivision))
    }

    pub fn from_parts(control: Vec<Point>, subdivision: Subdivision) -> Self {
        let transpose = subdivision.matrix.transpose();
        let data = subdivision.matrix.apply(&control);
        let n = data.len();
        let convex = subdivision.matrix.val.iter().all(|&w| w >= 0.0);
        ClaySurface {
            control,
            subdivision,
            transpose,
            data,
            mark: vec![0; n],
            generation: 0,
            convex,
        }
    }

    /// The lattice the config asks for, moved to its centre.
    pub fn lattice_from_config(cfg: &ClayConfig) -> Result<(QuadMesh, String), ClayError> {
        let l = &cfg.lattice;
        let (mut mesh, origin) = match l.shape {
            LatticeShape::Cube => (
                QuadMesh::cube(l.half_size, l.per_face),
                format!("cube {0}×{0} per face", l.per_face),
            ),
            LatticeShape::Obj => {
                let path = l.obj.as_ref().expect("validated: obj path present");
                let origin = path.display().to_string();
                let mesh = QuadMesh::read_obj(path).map_err(|err| ClayError::Lattice {
                    origin: origin.clone(),
                    err,
                })?;
                (mesh, origin)
            }
        };
        let c = Point::from(l.centre);
        for p in &mut mesh.positions {
            *p += c;
        }
        Ok((mesh, origin))
    }

    pub fn faces(&self) -> &[[u32; 4]] {
        &self.subdivision.faces
    }

    pub fn mesh(&self) -> QuadMesh {
        QuadMesh {
            positions: self.data.clone(),
            faces: self.subdivision.faces.clone(),
        }
    }

    pub fn control_mesh(&self) -> QuadMesh {
        QuadMesh {
            positions: self.control.clone(),
            faces: self.subdivision.control_faces.clone(),
        }
    }

    /// Recomputes every data point (after a wheel turn, an undo, a load).
    pub fn update_all(&mut self) {
        self.subdivision
            .matrix
            .apply_into(&self.control, &mut self.data);
    }

    /// Recomputes only the data rows that the given control points reach; returns how many.
    pub fn update_local(&mut self, changed_control: &[u32]) -> usize {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.mark.fill(0);
            self.generation = 1;
        }
        let g = self.generation;
        let a = &self.subdivision.matrix;
        let mut n = 0;
        for &c in changed_control {
            let (s, e) = (
                self.transpose.row_ptr[c as usize] as usize,
                self.transpose.row_ptr[c as usize + 1] as usize,
            );
            for &r in &self.transpose.col[s..e] {
                let r = r as usize;
                if self.mark[r] == g {
                    continue;
                }
                self.mark[r] = g;
                n += 1;
                // Same accumulation order as Csr::apply_into, so data == A · control exactly.
                let (a0, a1) = (a.row_ptr[r] as usize, a.row_ptr[r + 1] as usize);
                let mut acc = Point::zeros();
                for k in a0..a1 {
                    acc += self.control[a.col[k] as usize] * a.val[k];
                }
                self.data[r] = acc;
            }
        }
        n
    }

    /// Enclosed volume of the data surface (the exported polyhedron).
    pub fn volume(&self) -> f64 {
        let mut v = 0.0;
        for f in self.faces() {
            let p = f.map(|i| self.data[i as usize]);
            v += p[0].dot(&p[1].cross(&p[2])) + p[0].dot(&p[2].cross(&p[3]));
        }
        v / 6.0
    }

    pub fn area(&self) -> f64 {
        self.faces()
            .iter()
            .map(|f| {
                let p = f.map(|i| self.data[i as usize]);
                0.5 * ((p[1] - p[0]).cross(&(p[2] - p[0])).norm()
                    + (p[2] - p[0]).cross(&(p[3] - p[0])).norm())
            })
            .sum()
    }

    /// Axis-aligned bounds of the data points.
    pub fn bounds(&self) -> (Point, Point) {
        let mut lo = Point::repeat(f64::INFINITY);
        let mut hi = Point::repeat(f64::NEG_INFINITY);
        for p in &self.data {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// A box holding every data point, from the control points alone (a sixteenth as many at
    /// two levels), grown by a hair for rounding; None when A has a negative weight.
    pub fn outer_bounds(&self) -> Option<(Point, Point)> {
        if !self.convex || self.control.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = (self.control[0], self.control[0]);
        for p in &self.control {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let pad = 1e-9 * (hi - lo).max().max(1.0);
        Some((lo.add_scalar(-pad), hi.add_scalar(pad)))
    }

    /// Area-weighted outward normal per control point (from the control lattice's quads).
    pub fn control_normals(&self) -> Vec<Point> {
        let mut n = vec![Point::zeros(); self.control.len()];
        for f in &self.subdivision.control_faces {
            let p = f.map(|i| self.control[i as usize]);
            // Twice the vector area of the quad.
            let a = (p[2] - p[0]).cross(&(p[3] - p[1]));
            for &i in f {
                n[i as usize] += a;
            }
        }
        for v in &mut n {
            let l = v.norm();
            if l > 0.0 {
                *v /= l;
            }
        }
        n
    }
}
