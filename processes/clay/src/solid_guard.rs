//! Keeps the surface clay a solid. Pushing data points onto a tool moves each on its own, and
//! the lattice's fit spreads the motion round the contact: where a fingertip sweeps along the
//! surface, points overtake their neighbours and a lip folds over the dent, through the surface
//! (the default rig's clay after 10 s: 305 of 12 288 triangles self-intersecting, 43 edges
//! folded up to 175°, `handclay clay check`). A step is kept only if the faces it moved neither
//! cross another face nor fold against a neighbour more than before it; otherwise it is scaled
//! back (halved, up to [`HALVINGS`] times, then dropped). The clay then yields less where it
//! would fold — the finger sinks into it there — but never passes through itself.

use handclay_geometry::mesh::Point;
use handclay_geometry::solid::{crossings_near_with, newell, CrossingCandidates, Fans, FOLD_DEG};
use nalgebra::Vector3;

/// Scale-backs of a step that would fold or cross before it is dropped.
pub const HALVINGS: usize = 4;

/// The surface's topology as the guard needs it: each quad's edge neighbours and each data
/// point's quads.
#[derive(Clone, Debug)]
pub struct SolidGuard {
    faces: Vec<[u32; 4]>,
    tris: Vec<[u32; 3]>,
    neighbours: Vec<[u32; 4]>,
    faces_of: Vec<Vec<u32>>,
    fans: Fans,
    /// Scratch: the moved quads' normals, each computed once per count (as it was, a quad's
    /// normal was computed again for each neighbour it was counted against).
    normals: Vec<Vector3<f64>>,
}

/// What the guard found on the faces a step moved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Damage {
    pub crossing: usize,
    pub folded: usize,
}

impl Damage {
    /// No more of either than `before`.
    pub fn within(&self, before: &Damage) -> bool {
        self.crossing <= before.crossing && self.folded <= before.folded
    }
}

impl SolidGuard {
    pub fn new(faces: &[[u32; 4]], vertices: usize) -> Self {
        let mut faces_of = vec![Vec::new(); vertices];
        let mut by_edge = std::collections::HashMap::new();
        for (f, q) in faces.iter().enumerate() {
            for k in 0..4 {
                faces_of[q[k] as usize].push(f as u32);
                let (a, b) = (q[k], q[(k + 1) % 4]);
                by_edge
                    .entry((a.min(b), a.max(b)))
                    .or_insert_with(Vec::new)
                    .push(f as u32);
            }
        }
        let neighbours = faces
            .iter()
            .enumerate()
            .map(|(f, q)| {
                [0, 1, 2, 3].map(|k| {
                    let (a, b) = (q[k], q[(k + 1) % 4]);
                    by_edge[&(a.min(b), a.max(b))]
                        .iter()
                        .copied()
                        .find(|&g| g != f as u32)
                        .unwrap_or(f as u32)
                })
            })
            .collect();
        let tris: Vec<[u32; 3]> = faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        SolidGuard {
            faces: faces.to_vec(),
            fans: Fans::new(&tris, vertices),
            normals: vec![Vector3::zeros(); faces.len()],
            tris,
            neighbours,
            faces_of,
        }
    }

    /// The quads with a corner that moved at all between `before` and `after`: every one is
    /// tested (crossings ignored for points that moved less than 1 µm once let a wall squeezed
    /// thin creep through another, found by 300-step random sequences).
    pub fn moved_faces(&self, before: &[Point], after: &[Point]) -> Vec<bool> {
        let mut moved = vec![false; self.faces.len()];
        for (v, (a, b)) in before.iter().zip(after).enumerate() {
            if a != b {
                for &f in &self.faces_of[v] {
                    moved[f as usize] = true;
                }
            }
        }
        moved
    }

    /// The triangle pairs that could cross anywhere on the way from surface `from` to `to`
    /// (with [`moved_faces`](Self::moved_faces) `moved`): found once for a step and every
    /// share of it the guard tries.
    pub fn candidates(&self, from: &[Point], to: &[Point], moved: &[bool]) -> CrossingCandidates {
        let probe: Vec<bool> = moved.iter().flat_map(|&m| [m, m]).collect();
        CrossingCandidates::new(from, to, &self.tris, &probe)
    }

    /// Triangles of surface `data` crossing another, of those near the `moved` quads (the step
    /// kept whole, as most are: no line to scale back along).
    pub fn crossing_at(&self, data: &[Point], moved: &[bool]) -> usize {
        let probe: Vec<bool> = moved.iter().flat_map(|&m| [m, m]).collect();
        crossings_near_with(data, &self.tris, &probe, &self.fans)
    }

    /// Folded edges at the `moved` quads of surface `data`.
    pub fn folded(&mut self, data: &[Point], moved: &[bool]) -> usize {
        for (f, _) in moved.iter().enumerate().filter(|(_, &m)| m) {
            self.normals[f] = newell(data, &self.faces[f]);
        }
        let normal = |f: usize| {
            if moved[f] {
                self.normals[f]
            } else {
                newell(data, &self.faces[f])
            }
        };
        let fold_cos = FOLD_DEG.to_radians().cos();
        let mut folded = 0;
        for (f, _) in moved.iter().enumerate().filter(|(_, &m)| m) {
            let n = normal(f);
            for &g in &self.neighbours[f] {
                // Each edge once: from its lower face, or from the moved one.
                if (g as usize) < f && moved[g as usize] {
                    continue;
                }
                let m = normal(g as usize);
                if n.norm() > 0.0 && m.norm() > 0.0 && n.dot(&m) < fold_cos * n.norm() * m.norm() {
                    folded += 1;
                }
            }
        }
        folded
    }

    /// Triangles of surface `data` crossing another, of `pairs` (the candidates of a line
    /// `data` is on).
    pub fn crossing(&self, data: &[Point], pairs: &CrossingCandidates) -> usize {
        pairs.crossings(data, &self.tris, &self.fans)
    }

    /// Both, on the line `pairs` were found for.
    pub fn damage(&mut self, data: &[Point], moved: &[bool], pairs: &CrossingCandidates) -> Damage {
        Damage {
            crossing: self.crossing(data, pairs),
            folded: self.folded(data, moved),
        }
    }

    /// Whether surface `data` folds and crosses no more than `before`: the folds first, as
    /// they are cheap and refuse most shares a press would fold.
    pub fn no_worse(
        &mut self,
        data: &[Point],
        moved: &[bool],
        pairs: &CrossingCandidates,
        before: &Damage,
    ) -> bool {
        self.folded(data, moved) <= before.folded && self.crossing(data, pairs) <= before.crossing
    }
}
