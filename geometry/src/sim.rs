//! The simulated camera rig: renders every camera's exact silhouette of the posed hand surface.
//! It is how handclay is tested and measured on machines without cameras, and the synthetic
//! source of the pipeline.

use crate::camera::Camera;
use crate::hand::{HandModel, HandPose, PosedHand};
use crate::image::Mask;
use crate::raster::{quads_to_triangles, SilhouetteRenderer};

pub struct SimRig {
    pub cameras: Vec<Camera>,
    pub level: usize,
    triangles: Vec<[u32; 3]>,
    renderer: SilhouetteRenderer,
    posed: Option<PosedHand>,
}

impl SimRig {
    /// `level`: subdivision level of the rendered surface (2 = 1920 quads, the default).
    pub fn new(model: &HandModel, cameras: Vec<Camera>, level: usize) -> Self {
        SimRig {
            cameras,
            level,
            triangles: quads_to_triangles(model.faces(level)),
            renderer: SilhouetteRenderer::default(),
            posed: None,
        }
    }

    /// Renders all views into `masks` (resized to the camera count); returns the posed hand.
    pub fn render(
        &mut self,
        model: &HandModel,
        pose: &HandPose,
        masks: &mut Vec<Mask>,
    ) -> &PosedHand {
        if let Some(p) = &mut self.posed {
            model.pose_into(pose, self.level, p);
        } else {
            self.posed = Some(model.pose(pose, self.level));
        }
        let posed = self.posed.as_ref().expect("posed above");
        masks.resize_with(self.cameras.len(), || Mask::new(0, 0));
        for (cam, mask) in self.cameras.iter().zip(masks.iter_mut()) {
            self.renderer
                .render(cam, &posed.surface, &self.triangles, mask);
        }
        posed
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
}

/// Per camera, the share of `points` that project inside its image (in front of it): how much
/// of a hand's surface lies in each camera's field, occlusion aside.
pub fn image_shares(cameras: &[Camera], points: &[crate::Point]) -> Vec<f64> {
    cameras
        .iter()
        .map(|c| {
            let n = points
                .iter()
                .filter(|p| {
                    c.project(p).is_some_and(|(u, v, _)| {
                        u >= 0.0 && v >= 0.0 && u < c.width as f64 && v < c.height as f64
                    })
                })
                .count();
            n as f64 / points.len().max(1) as f64
        })
        .collect()
}

/// Whether every view sees the whole hand: each silhouette non-empty and at least `margin`
/// pixels from every image border (a hand cut by an image edge is outside the workspace).
pub fn fully_in_view(masks: &[Mask], margin: u32) -> bool {
    masks.iter().all(|m| match m.bounds() {
        Some((x0, y0, x1, y1)) => {
            x0 >= margin && y0 >= margin && x1 + margin < m.width && y1 + margin < m.height
        }
        None => false,
    })
}
