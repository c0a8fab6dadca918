//! The forearm cut in the rig (handclay_carve::forearm). A real camera sees the arm too, and
//! the hand model ends at the wrist: carve cuts a seen forearm off before anything is fitted.
//! A frame whose silhouettes all lie inside their images is not touched (a seen forearm must
//! leave the image somewhere).
//!
//! The plane is the wrist of the newest trusted pose carve has received (two or three frames
//! old, carried forward to the frame's time; see [`TrustedPoses`]), or with none, one found
//! from the hull alone. Carve carves the whole views, cuts them at the plane, sends fit the
//! whole silhouettes with the arm's pixels marked unknown, and the whole views' octree clipped
//! at the plane (the search after a loss places the hand on that). The plane travels with the
//! silhouettes, the octree and the pose, so a replay cuts alike.

use crate::views::{self, Carvers};
use anyhow::Result;
use handclay_carve::forearm::{cut, seen_arm, WristPlane, POSE_MARGIN_MM};
use handclay_carve::{Carver, Octree};
use handclay_fit::silhouette::Silhouettes;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::Point;
use handclay_ipc_types::{silhouette_flags::UNKNOWN_PX, WristCut};
use nalgebra::Vector3;

/// A trusted pose older than this (by capture time) is not used for the plane: after a loss
/// the last one is kept this long (the hand has moved little, and the hull's plane is worse:
/// a curled hand keeps some arm).
pub const POSE_MAX_AGE_NS: u64 = 1_000_000_000;

/// The newest two trusted poses carve has received, to place the next frame's wrist: fit's
/// pose is two or three frames behind the frame carve cuts (the stages overlap), and at 4 mm a
/// frame the wrist would be a centimetre behind the cut's 12 mm margin. Extrapolated to the
/// frame's capture time at the poses' own speed.
#[derive(Clone, Debug, Default)]
pub struct TrustedPoses {
    last: Option<(u64, HandPose)>,
    previous: Option<(u64, HandPose)>,
}

impl TrustedPoses {
    pub fn push(&mut self, capture_ns: u64, pose: HandPose) {
        if self.last.is_some_and(|(t, _)| capture_ns <= t) {
            return;
        }
        self.previous = self.last.replace((capture_ns, pose));
    }

    /// The pose at `capture_ns` (None: no trusted pose within [`POSE_MAX_AGE_NS`]).
    pub fn predict(&self, capture_ns: u64) -> Option<HandPose> {
        let (t1, p1) = self.last?;
        let ahead = capture_ns.saturating_sub(t1);
        if ahead >= POSE_MAX_AGE_NS {
            return None;
        }
        let Some((t0, p0)) = self.previous.filter(|(t0, _)| t1 - t0 < 100_000_000) else {
            return Some(p1);
        };
        // At most three of the poses' own intervals ahead: further is a guess.
        let k = (ahead as f64 / (t1 - t0).max(1) as f64).min(3.0);
        let mut p = p1;
        for (d, (a, b)) in p.dof.iter_mut().zip(p0.dof.iter().zip(&p1.dof)) {
            *d = b + k * (b - a);
        }
        Some(p)
    }
}

pub use handclay_carve::forearm::{ARM_MIN_MM3, ARM_PROBE_MM};

/// What a cut did to one frame's views (the cameras of the carver, in its order).
#[derive(Clone, Debug)]
pub struct ArmCut {
    pub plane: WristPlane,
    /// Pixels surely hand (what a fit must explain); the rest of each silhouette is unknown.
    pub known: Vec<Mask>,
    /// Silhouette pixels taken for the arm, over all views.
    pub unknown_px: usize,
}

impl ArmCut {
    pub fn wrist_cut(&self) -> WristCut {
        wrist_cut_of(&self.plane)
    }
}

pub fn wrist_cut_of(p: &WristPlane) -> WristCut {
    WristCut {
        point: [p.point.x, p.point.y, p.point.z],
        normal: [p.normal.x, p.normal.y, p.normal.z],
    }
}

/// The plane of a recorded cut (None: no cut, or not finite).
pub fn plane_of(c: &WristCut) -> Option<WristPlane> {
    let finite = c.point.iter().chain(&c.normal).all(|v| v.is_finite());
    (c.is_cut() && finite).then(|| WristPlane {
        point: Point::new(c.point[0], c.point[1], c.point[2]),
        normal: Vector3::new(c.normal[0], c.normal[1], c.normal[2]),
    })
}

/// Whether a row-major image `w` wide reaches its border (a seen forearm always does).
pub fn touches_border(px: &[u8], w: usize, h: usize) -> bool {
    if w == 0 || h == 0 || px.len() != w * h {
        return false;
    }
    let any = |s: &[u8]| s.iter().any(|&v| v != 0);
    any(&px[..w])
        || any(&px[(h - 1) * w..])
        || (0..h).any(|y| px[y * w] != 0 || px[y * w + w - 1] != 0)
}

/// The wrist plane of a pose for the cut.
pub fn plane_of_pose(model: &HandModel, pose: &HandPose) -> Option<WristPlane> {
    WristPlane::of_pose(model, pose, POSE_MARGIN_MM)
}

/// Cuts seen forearms off frame sets. The hull is the rig's own octree of the whole views: a
/// coarser one (a level less) made the cut 2× cheaper (5 vs 12 ms with an arm in view) but
/// left more unknown, and tracking the scripted motion with an arm fell from 56 to 43 of 60
/// frames trusted (tests/forearm_tracking.rs, the true plane each frame).
pub struct Cutter {
    model: HandModel,
    scratch: Octree,
    /// The last `cut` carved the whole views: `scratch` is the frame's octree (clipped at the
    /// wrist when an arm was cut).
    carved: bool,
}

impl Default for Cutter {
    fn default() -> Self {
        Cutter::new(HandModel::default_adult())
    }
}

impl Cutter {
    /// A cutter for the rig's hand (its length decides how far from the arm's end the hull's
    /// plane lies; a pose's plane is at that hand's proximal end).
    pub fn new(model: HandModel) -> Self {
        Cutter {
            model,
            scratch: Octree::default(),
            carved: false,
        }
    }

    /// When the last [`Cutter::cut`] carved the frame's views, moves the frame's octree into
    /// `out` (true): the whole views' when no arm was cut, else clipped at the cut's wrist.
    pub fn take_octree(&mut self, out: &mut Octree) -> bool {
        if std::mem::take(&mut self.carved) {
            std::mem::swap(out, &mut self.scratch);
            return true;
        }
        false
    }

    /// Cuts a seen forearm off `images` (the views of `carver`'s cameras, which it must hold
    /// as its views): carves their hull, takes `plane` (or, None, one from the hull) and cuts;
    /// [`Cutter::take_octree`] then hands over the frame's octree. None when no view reaches
    /// its border (nothing carved) or no arm is seen there.
    pub fn cut(
        &mut self,
        carver: &mut Carver,
        images: &[&[u8]],
        plane: Option<WristPlane>,
    ) -> Result<Option<ArmCut>> {
        self.carved = false;
        let cams = carver.cameras().to_vec();
        let seen = images
            .iter()
            .zip(&cams)
            .any(|(px, c)| touches_border(px, c.width as usize, c.height as usize));
        if !seen || images.len() != cams.len() {
            return Ok(None);
        }
        carver.carve_into(&mut self.scratch)?;
        self.carved = true;
        let masks = masks_of(images, &cams);
        let Some(arm) = seen_arm(&self.scratch, &cams, &masks, &self.model, plane) else {
            // No arm (or no plane): the whole views' octree is the frame's.
            return Ok(None);
        };
        tracing::trace!(beyond_mm3 = arm.beyond_mm3, arm.from_pose, "forearm cut");
        let plane = arm.plane;
        let c = cut(&self.scratch, &cams, &plane, &masks);
        if let Some(o) = c.clipped {
            self.scratch = o;
        }
        Ok(Some(ArmCut {
            plane,
            known: c.known,
            unknown_px: c.stats.unknown_px,
        }))
    }
}

/// Carve's cut of a recorded frame again (`images` one per rig camera, `cut` as recorded):
/// the silhouettes fit was given, and in `octree` what carve carved. None when the frame was
/// not cut (or fewer than two cameras had an image).
pub fn recut(
    cutter: &mut Cutter,
    carvers: &mut Carvers,
    images: &[&[u8]],
    missing: u32,
    cut: &WristCut,
    octree: &mut Octree,
) -> Result<Option<Silhouettes>> {
    let Some(plane) = plane_of(cut) else {
        return Ok(None);
    };
    let present = views::present(carvers.cameras().len(), missing);
    let cams = views::present_cameras(carvers.cameras(), missing);
    let present_images: Vec<&[u8]> = present
        .iter()
        .filter_map(|&c| images.get(c).copied())
        .collect();
    let Some(carver) = carvers.carver(missing)? else {
        return Ok(None);
    };
    carver.set_silhouette_views(&present_images)?;
    let Some(arm) = cutter.cut(carver, &present_images, Some(plane))? else {
        return Ok(None);
    };
    cutter.take_octree(octree);
    let whole = masks_of(&present_images, &cams);
    Ok(Some(Silhouettes::with_unknown(&cams, &whole, &arm.known)))
}

/// Views borrowed from a frame set as masks of their cameras (copies: the cut edits them).
fn masks_of(images: &[&[u8]], cams: &[handclay_geometry::camera::Camera]) -> Vec<Mask> {
    images
        .iter()
        .zip(cams)
        .map(|(px, c)| Mask {
            width: c.width,
            height: c.height,
            data: px.to_vec(),
        })
        .collect()
}

/// What fit is sent for one pixel of a cut view: 0 outside, 255 surely hand, [`UNKNOWN_PX`]
/// inside but unknown.
#[inline]
pub fn marked(whole: u8, known: u8) -> u8 {
    match (whole != 0, known != 0) {
        (false, _) => 0,
        (true, true) => 255,
        (true, false) => UNKNOWN_PX,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn border_and_planes() {
        let mut px = vec![0u8; 4 * 3];
        assert!(!touches_border(&px, 4, 3));
        px[5] = 255; // (1, 1): inside
        assert!(!touches_border(&px, 4, 3));
        px[7] = 255; // (3, 1): the right edge
        assert!(touches_border(&px, 4, 3));
        assert!(!touches_border(&px, 5, 3), "wrong size: not judged");
        let p = WristPlane {
            point: Point::new(1.0, 2.0, 3.0),
            normal: Vector3::new(0.0, 0.0, -1.0),
        };
        assert_eq!(plane_of(&wrist_cut_of(&p)), Some(p));
        assert_eq!(plane_of(&WristCut::default()), None);
        let nan = WristCut {
            point: [f64::NAN, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
        };
        assert_eq!(plane_of(&nan), None);
        assert_eq!(marked(0, 0), 0);
        assert_eq!(marked(255, 255), 255);
        assert_eq!(marked(255, 0), UNKNOWN_PX);
    }

    #[test]
    fn trusted_poses_are_carried_to_the_frames_capture_time() {
        let pose = |x: f64| {
            let mut p = HandPose { dof: [0.0; 31] };
            p.dof[28] = x;
            p
        };
        let mut t = TrustedPoses::default();
        assert!(t.predict(0).is_none());
        t.push(1_000_000_000, pose(10.0));
        assert_eq!(
            t.predict(1_033_000_000).unwrap().dof[28],
            10.0,
            "one pose: held"
        );
        t.push(1_033_000_000, pose(14.0));
        // Two frames ahead at 4 mm a frame.
        let p = t.predict(1_099_000_000).unwrap();
        assert!((p.dof[28] - 22.0).abs() < 1e-9, "{}", p.dof[28]);
        // At most three intervals ahead; none past the age limit; older poses ignored.
        assert!((t.predict(1_500_000_000).unwrap().dof[28] - 26.0).abs() < 1e-9);
        assert!(t.predict(1_033_000_000 + POSE_MAX_AGE_NS).is_none());
        t.push(900_000_000, pose(0.0));
        assert!((t.predict(1_099_000_000).unwrap().dof[28] - 22.0).abs() < 1e-9);
    }
}
