//! Pictures of an evaluation case: what the rig saw and what was fitted.

use super::pipeline::Pipeline;
use crate::preview::{centroid, draw_hand, draw_skeleton, view_camera};
use handclay_carve::boundary_mesh;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Rgb;
use handclay_geometry::raster::{quads_to_triangles, ShadedView};

/// Silhouettes, then the outer voxel model with the fitted (red) and true (green) skeletons, then
/// the fitted hand's surface with the true skeleton.
pub fn case_picture(
    model: &HandModel,
    pipe: &Pipeline,
    fitted: &HandPose,
    truth: &HandPose,
) -> Rgb {
    let mut tiles: Vec<Rgb> = pipe
        .masks
        .iter()
        .map(|m| Rgb::from_mask(m, [255, 255, 255], [30, 30, 40]))
        .collect();
    let fit_posed = model.pose(fitted, 2);
    let true_kp = model.skeleton.pose(&truth.dof).keypoints;
    let cam = view_camera(centroid(&fit_posed.surface), 35.0, 40.0, 420.0);
    let vox = boundary_mesh(&pipe.voxels, false);
    let mut v1 = ShadedView::new(&cam, [245, 245, 245]);
    v1.draw(
        &cam,
        &vox.positions,
        &quads_to_triangles(&vox.faces),
        |_| [170, 170, 185],
    );
    draw_skeleton(&mut v1.image, &cam, &true_kp, [40, 160, 60]);
    draw_skeleton(
        &mut v1.image,
        &cam,
        &fit_posed.skeleton.keypoints,
        [210, 50, 40],
    );
    let mut v2 = ShadedView::new(&cam, [245, 245, 245]);
    draw_hand(&mut v2, &cam, model, &fit_posed, None);
    draw_skeleton(&mut v2.image, &cam, &true_kp, [40, 160, 60]);
    tiles.push(v1.image);
    tiles.push(v2.image);
    let per_row = tiles.len().div_ceil(2).clamp(3, 6);
    Rgb::tile(&tiles, per_row, 8, [90, 90, 90])
}
