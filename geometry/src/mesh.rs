//! Closed quad meshes: storage, validation (closed 2-manifold), OBJ input and output.

use nalgebra::Vector3;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

pub type Point = Vector3<f64>;

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("OBJ line {line}: {msg}")]
    Parse { line: usize, msg: String },
    #[error("face {face} has {n} vertices; only quads are supported")]
    NotQuad { face: usize, n: usize },
    #[error("face {face} refers to vertex {index}, but the mesh has {count} vertices")]
    BadIndex {
        face: usize,
        index: usize,
        count: usize,
    },
    #[error("face {face} repeats a vertex")]
    Degenerate { face: usize },
    #[error("edge {a}-{b} has {n} faces: the mesh is not closed (an edge needs exactly 2)")]
    NotClosed { a: u32, b: u32, n: usize },
    #[error(
        "edge {a}-{b} is used twice in the same direction: faces are not consistently oriented"
    )]
    NotOriented { a: u32, b: u32 },
    #[error("vertex {vertex} is not used by any face")]
    Unused { vertex: usize },
    #[error("vertex {vertex} is not finite")]
    NotFinite { vertex: usize },
    #[error("the mesh has no faces")]
    Empty,
}

/// A quad mesh. Faces list vertex indices counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuadMesh {
    pub positions: Vec<Point>,
    pub faces: Vec<[u32; 4]>,
}

impl QuadMesh {
    /// Checks that the mesh is a closed, consistently oriented 2-manifold with finite vertices.
    pub fn validate(&self) -> Result<(), MeshError> {
        if self.faces.is_empty() {
            return Err(MeshError::Empty);
        }
        let n = self.positions.len();
        for (i, p) in self.positions.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NotFinite { vertex: i });
            }
        }
        let mut used = vec![false; n];
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for (fi, f) in self.faces.iter().enumerate() {
            for &v in f {
                if v as usize >= n {
                    return Err(MeshError::BadIndex {
                        face: fi,
                        index: v as usize,
                        count: n,
                    });
                }
                used[v as usize] = true;
            }
            for i in 0..4 {
                for j in i + 1..4 {
                    if f[i] == f[j] {
                        return Err(MeshError::Degenerate { face: fi });
                    }
                }
            }
            for i in 0..4 {
                let e = (f[i], f[(i + 1) % 4]);
                if directed.insert(e, fi).is_some() {
                    return Err(MeshError::NotOriented { a: e.0, b: e.1 });
                }
            }
        }
        for &(a, b) in directed.keys() {
            if !directed.contains_key(&(b, a)) {
                return Err(MeshError::NotClosed { a, b, n: 1 });
            }
        }
        if let Some(v) = used.iter().position(|u| !u) {
            return Err(MeshError::Unused { vertex: v });
        }
        Ok(())
    }

    /// Enclosed volume (divergence theorem over the quads split into triangles).
    pub fn volume(&self) -> f64 {
        let mut v = 0.0;
        for f in &self.faces {
            let p = f.map(|i| self.positions[i as usize]);
            v += p[0].dot(&p[1].cross(&p[2])) + p[0].dot(&p[2].cross(&p[3]));
        }
        v / 6.0
    }

    /// Surface area (quads split along their 0-2 diagonal).
    pub fn area(&self) -> f64 {
        self.faces
            .iter()
            .map(|f| {
                let p = f.map(|i| self.positions[i as usize]);
                0.5 * ((p[1] - p[0]).cross(&(p[2] - p[0])).norm()
                    + (p[2] - p[0]).cross(&(p[3] - p[0])).norm())
            })
            .sum()
    }

    /// Triangles (two per quad, split along the 0-2 diagonal), as index triples.
    pub fn triangles(&self) -> impl Iterator<Item = [u32; 3]> + '_ {
        self.faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
    }

    pub fn from_obj_str(text: &str) -> Result<Self, MeshError> {
        let mut mesh = QuadMesh::default();
        for (ln, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            let mut it = line.split_whitespace();
            match it.next() {
                Some("v") => {
                    let c: Vec<f64> = it
                        .take(3)
                        .map(|s| s.parse::<f64>())
                        .collect::<Result<_, _>>()
                        .map_err(|e| MeshError::Parse {
                            line: ln + 1,
                            msg: format!("bad vertex coordinate: {e}"),
                        })?;
                    if c.len() != 3 {
                        return Err(MeshError::Parse {
                            line: ln + 1,
                            msg: "a vertex needs 3 coordinates".into(),
                        });
                    }
                    mesh.positions.push(Point::new(c[0], c[1], c[2]));
                }
                Some("f") => {
                    let idx: Vec<i64> = it
                        .map(|s| s.split('/').next().unwrap_or("").parse::<i64>())
                        .collect::<Result<_, _>>()
                        .map_err(|e| MeshError::Parse {
                            line: ln + 1,
                            msg: format!("bad face index: {e}"),
                        })?;
                    let face = mesh.faces.len();
                    if idx.len() != 4 {
                        return Err(MeshError::NotQuad { face, n: idx.len() });
                    }
                    let count = mesh.positions.len() as i64;
                    let mut f = [0u32; 4];
                    for (k, &i) in idx.iter().enumerate() {
                        // OBJ indices are 1-based; negative ones count back from the last vertex.
                        let abs = if i < 0 { count + i } else { i - 1 };
                        if abs < 0 || abs >= count {
                            return Err(MeshError::BadIndex {
                                face,
                                index: i.unsigned_abs() as usize,
                                count: count as usize,
                            });
                        }
                        f[k] = abs as u32;
                    }
                    mesh.faces.push(f);
                }
                _ => {}
            }
        }
        Ok(mesh)
    }

    pub fn read_obj(path: &Path) -> Result<Self, MeshError> {
        let text = std::fs::read_to_string(path).map_err(|err| MeshError::Io {
            path: path.display().to_string(),
            err,
        })?;
        Self::from_obj_str(&text)
    }

    pub fn to_obj_string(&self, header: &str) -> String {
        let mut s = String::with_capacity(self.positions.len() * 40 + self.faces.len() * 24);
        for line in header.lines() {
            let _ = writeln!(s, "# {line}");
        }
        for p in &self.positions {
            // 17 significant digits: f64 round-trips exactly.
            let _ = writeln!(s, "v {:.17e} {:.17e} {:.17e}", p.x, p.y, p.z);
        }
        for f in &self.faces {
            let _ = writeln!(s, "f {} {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1, f[3] + 1);
        }
        s
    }

    pub fn write_obj(&self, path: &Path, header: &str) -> Result<(), MeshError> {
        std::fs::write(path, self.to_obj_string(header)).map_err(|err| MeshError::Io {
            path: path.display().to_string(),
            err,
        })
    }

    /// The cube [-s, s]^3 with each face split into n x n quads, outward oriented.
    pub fn cube(half: f64, n: usize) -> Self {
        assert!(n >= 1);
        let mut mesh = QuadMesh::default();
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let ni = n as i64;
        // Each face: a fixed axis and sign, plus two in-plane axes ordered so u x v points outwards.
        let faces: [(usize, i64, usize, usize); 6] = [
            (0, 1, 1, 2),
            (0, -1, 2, 1),
            (1, 1, 2, 0),
            (1, -1, 0, 2),
            (2, 1, 0, 1),
            (2, -1, 1, 0),
        ];
        let mut vid = |g: [i64; 3], mesh: &mut QuadMesh| -> u32 {
            *index.entry(g).or_insert_with(|| {
                mesh.positions.push(Point::new(
                    half * (2 * g[0] - ni) as f64 / ni as f64,
                    half * (2 * g[1] - ni) as f64 / ni as f64,
                    half * (2 * g[2] - ni) as f64 / ni as f64,
                ));
                (mesh.positions.len() - 1) as u32
            })
        };
        for &(ax, sign, u, v) in &faces {
            for j in 0..ni {
                for i in 0..ni {
                    let corner = |di: i64, dj: i64| {
                        let mut g = [0i64; 3];
                        g[ax] = if sign > 0 { ni } else { 0 };
                        g[u] = i + di;
                        g[v] = j + dj;
                        g
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                    let f = q.map(|g| vid(g, &mut mesh));
                    mesh.faces.push(f);
                }
            }
        }
        mesh
    }
}
