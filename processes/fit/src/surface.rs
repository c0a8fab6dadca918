//! The skin as the renderer draws it: each level's quads split into triangles along their 0–2
//! diagonal (exactly as `SimRig` renders), with every edge and the two triangles beside it, so
//! a view's outline edges (one triangle facing the camera, the other away) are found by a scan.

use handclay_geometry::hand::HandModel;
use std::collections::HashMap;

#[derive(Clone, Debug)]
pub struct Surface {
    pub triangles: Vec<[u32; 3]>,
    /// (a, b, triangle on one side, triangle on the other).
    pub edges: Vec<[u32; 4]>,
}

impl Surface {
    pub fn new(model: &HandModel, level: usize) -> Self {
        let triangles = handclay_geometry::raster::quads_to_triangles(model.faces(level));
        let mut by_edge: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                by_edge
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .push(t as u32);
            }
        }
        let mut edges: Vec<[u32; 4]> = by_edge
            .into_iter()
            .filter(|(_, ts)| ts.len() == 2)
            .map(|((a, b), ts)| [a, b, ts[0], ts[1]])
            .collect();
        edges.sort_unstable();
        Surface { triangles, edges }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_skin_is_closed_every_edge_between_two_triangles() {
        let model = handclay_geometry::hand::HandModel::default_adult();
        for level in 0..=2 {
            let s = super::Surface::new(&model, level);
            // Closed triangle mesh: E = 3T/2.
            assert_eq!(s.edges.len() * 2, s.triangles.len() * 3, "level {level}");
        }
    }
}
