//! Pictures for people: silhouettes side by side and a shaded view of the hand.

use handclay_config::rig::LookAt;
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, PosedHand};
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::raster::{quads_to_triangles, ShadedView};
use handclay_geometry::rigs::INTRINSICS;
use handclay_geometry::Point;
use nalgebra::Vector3;

/// Colour per link group: palm, thumb, index, middle, ring, little.
pub fn link_color(link: u8) -> [u8; 3] {
    match link {
        0 => [205, 170, 150],
        1..=3 => [230, 140, 90],
        4..=7 => [120, 170, 230],
        8..=11 => [130, 200, 130],
        12..=15 => [220, 200, 110],
        _ => [190, 140, 210],
    }
}

/// A viewing camera at azimuth/elevation (degrees) around `target`.
pub fn view_camera(target: Point, az: f64, el: f64, dist: f64) -> Camera {
    let (a, e) = (az.to_radians(), el.to_radians());
    let dir = Vector3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
    let eye = target + dir * dist;
    let up = if dir.z.abs() > 0.99 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    Camera::from_intrinsics_look_at(
        "view",
        640,
        480,
        &INTRINSICS,
        &LookAt {
            eye: [eye.x, eye.y, eye.z],
            target: [target.x, target.y, target.z],
            up,
        },
    )
    .expect("a valid view camera")
}

/// Skeleton bones as keypoint index pairs.
pub const BONES: [(usize, usize); 24] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (8, 9),
    (0, 10),
    (10, 11),
    (11, 12),
    (12, 13),
    (13, 14),
    (0, 15),
    (15, 16),
    (16, 17),
    (17, 18),
    (18, 19),
    (0, 20),
    (20, 21),
    (21, 22),
    (22, 23),
    (23, 24),
];

pub fn draw_hand(
    view: &mut ShadedView,
    cam: &Camera,
    model: &HandModel,
    posed: &PosedHand,
    tint: Option<[u8; 3]>,
) {
    let tris = quads_to_triangles(model.faces(posed.level));
    let links = &model.point_link[posed.level];
    view.draw(cam, &posed.surface, &tris, |t| {
        tint.unwrap_or_else(|| link_color(links[tris[t][0] as usize]))
    });
}

pub fn draw_skeleton(img: &mut Rgb, cam: &Camera, keypoints: &[Point], color: [u8; 3]) {
    for &(a, b) in &BONES {
        if let (Some(pa), Some(pb)) = (cam.project(&keypoints[a]), cam.project(&keypoints[b])) {
            img.line((pa.0, pa.1), (pb.0, pb.1), color, 2);
        }
    }
    for k in keypoints {
        if let Some(p) = cam.project(k) {
            img.dot((p.0, p.1), 3, color);
        }
    }
}

pub fn centroid(points: &[Point]) -> Point {
    points.iter().sum::<Point>() / points.len().max(1) as f64
}

/// Silhouettes (with each camera's name order) plus a shaded view with the skeleton.
pub fn sim_preview(model: &HandModel, posed: &PosedHand, masks: &[Mask], az: f64, el: f64) -> Rgb {
    let mut tiles: Vec<Rgb> = masks
        .iter()
        .map(|m| Rgb::from_mask(m, [255, 255, 255], [30, 30, 40]))
        .collect();
    let cam = view_camera(centroid(&posed.surface), az, el, 420.0);
    let mut view = ShadedView::new(&cam, [245, 245, 245]);
    draw_hand(&mut view, &cam, model, posed, None);
    draw_skeleton(
        &mut view.image,
        &cam,
        &posed.skeleton.keypoints,
        [40, 40, 40],
    );
    tiles.push(view.image);
    let per_row = if tiles.len() <= 4 {
        tiles.len()
    } else {
        tiles.len().div_ceil(2).min(6)
    };
    Rgb::tile(&tiles, per_row, 8, [90, 90, 90])
}
