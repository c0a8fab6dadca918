//! `handclay fit --png`: each camera's silhouette with the fitted hand's projection and
//! skeleton over it, and a shaded view of the fitted hand.

use crate::preview::{centroid, draw_hand, draw_skeleton, view_camera};
use handclay_fit::FitResult;
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::raster::ShadedView;
use handclay_geometry::sim::SimRig;

/// Pixel colours: silhouette and fitted hand, silhouette only (unexplained), hand only
/// (spurious), neither.
const BOTH: [u8; 3] = [215, 215, 220];
const SILHOUETTE_ONLY: [u8; 3] = [60, 110, 220];
const HAND_ONLY: [u8; 3] = [235, 130, 40];
const NEITHER: [u8; 3] = [30, 30, 40];
const TRUSTED: [u8; 3] = [40, 190, 80];
const LOST: [u8; 3] = [230, 50, 50];

pub fn fit_picture(model: &HandModel, cams: &[Camera], masks: &[Mask], fit: &FitResult) -> Rgb {
    let skeleton = if fit.lost.is_none() { TRUSTED } else { LOST };
    let finite = fit.pose.dof.iter().all(|v| v.is_finite());
    // The fitted hand's own silhouettes, drawn by the simulator's renderer (level 2, as the
    // judge draws it).
    let mut drawn = Vec::new();
    let mut sim = SimRig::new(model, cams.to_vec(), 2);
    let posed = if finite {
        Some(sim.render(model, &fit.pose, &mut drawn).clone())
    } else {
        None
    };
    let mut tiles: Vec<Rgb> = cams
        .iter()
        .zip(masks)
        .enumerate()
        .map(|(c, (cam, m))| {
            let mut t = Rgb::new(m.width, m.height, NEITHER);
            for (k, px) in t.data.chunks_exact_mut(3).enumerate() {
                let seen = m.data[k] != 0;
                let hand = drawn.get(c).is_some_and(|d: &Mask| d.data[k] != 0);
                let colour = match (seen, hand) {
                    (true, true) => BOTH,
                    (true, false) => SILHOUETTE_ONLY,
                    (false, true) => HAND_ONLY,
                    (false, false) => NEITHER,
                };
                px.copy_from_slice(&colour);
            }
            if let Some(p) = &posed {
                draw_skeleton(&mut t, cam, &p.skeleton.keypoints, skeleton);
            }
            t
        })
        .collect();
    if let Some(p) = &posed {
        let view = view_camera(centroid(&p.surface), 35.0, 40.0, 420.0);
        let mut v = ShadedView::new(&view, [245, 245, 245]);
        draw_hand(&mut v, &view, model, p, fit.lost.is_some().then_some(LOST));
        draw_skeleton(&mut v.image, &view, &p.skeleton.keypoints, [40, 40, 40]);
        tiles.push(v.image);
    }
    let per_row = if tiles.len() <= 5 {
        tiles.len()
    } else {
        tiles.len().div_ceil(2).min(6)
    };
    Rgb::tile(&tiles, per_row.max(1), 8, [90, 90, 90])
}
