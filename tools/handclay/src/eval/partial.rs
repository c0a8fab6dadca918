//! `eval random --partial`: poses whose hand crosses the image border of some views, as a
//! real rig sees a hand that moves near the edge of its cameras' fields.
//!
//! A pose drawn wholly in view is slid across one camera's image plane (along the camera's own
//! right and down axes, so the hand keeps its depth) until that camera sees a drawn share of
//! it; the draw is kept when every view still sees at least `MIN_SHARE` of the hand and at most
//! `MAX_CUT_VIEWS` views are cut. "Seen" counts the posed skin points (level 2) that project
//! inside the image: occlusion aside, how much of the hand lies in the camera's field.

use anyhow::{bail, Result};
use handclay_geometry::camera::Camera;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::rng::Rng;
use handclay_geometry::Point;

/// Least share of the hand any view keeps (a third of it may be outside).
pub const MIN_SHARE: f64 = 2.0 / 3.0;
/// Views that may be cut in one draw.
pub const MAX_CUT_VIEWS: usize = 3;
/// Share of the slid camera's view drawn in this range.
pub const SLID_SHARE: (f64, f64) = (MIN_SHARE, 0.92);

pub use handclay_geometry::sim::image_shares as shares;

/// The hand's surface points (level 2) in `pose`.
fn surface(model: &HandModel, pose: &HandPose) -> Vec<Point> {
    model.pose(pose, 2).surface
}

fn moved(pose: &HandPose, d: &Point, s: f64) -> HandPose {
    let mut p = *pose;
    p.dof[28] += d.x * s;
    p.dof[29] += d.y * s;
    p.dof[30] += d.z * s;
    p
}

/// Slides `pose` (wholly in view) across an image border: the least-seeing view keeps a share
/// drawn in `SLID_SHARE` (so every view keeps at least `MIN_SHARE`). Of 32 random directions,
/// the first that cuts at most `MAX_CUT_VIEWS` views is taken, else the one cutting fewest (a
/// rig whose images the hand nearly fills cuts many at once). Returns the pose and its
/// shares per camera.
pub fn slide_across_border(
    model: &HandModel,
    cameras: &[Camera],
    pose: &HandPose,
    rng: &mut Rng,
) -> Result<(HandPose, Vec<f64>)> {
    let least = |p: &HandPose| {
        shares(cameras, &surface(model, p))
            .into_iter()
            .fold(1.0, f64::min)
    };
    let mut best: Option<(usize, HandPose, Vec<f64>)> = None;
    for _ in 0..32 {
        let c = rng.below(cameras.len());
        let Ok(dec) = cameras[c].decompose() else {
            continue;
        };
        let a = rng.range(0.0, std::f64::consts::TAU);
        // The camera's image axes in the world: rows of R.
        let right = Point::new(dec.r[(0, 0)], dec.r[(0, 1)], dec.r[(0, 2)]);
        let down = Point::new(dec.r[(1, 0)], dec.r[(1, 1)], dec.r[(1, 2)]);
        let dir = right * a.cos() + down * a.sin();
        let target = rng.range(SLID_SHARE.0, SLID_SHARE.1);
        // Out along dir until some view sees less than the target, then bisect.
        let (mut lo, mut hi) = (0.0, 5.0);
        while least(&moved(pose, &dir, hi)) > target && hi < 1000.0 {
            lo = hi;
            hi *= 2.0;
        }
        if hi >= 1000.0 {
            continue;
        }
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            if least(&moved(pose, &dir, mid)) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // lo keeps every view at or above the target.
        let p = moved(pose, &dir, lo);
        let s = shares(cameras, &surface(model, &p));
        let cut = s.iter().filter(|&&x| x < 1.0).count();
        if cut == 0 {
            continue;
        }
        if cut <= MAX_CUT_VIEWS {
            return Ok((p, s));
        }
        if best.as_ref().is_none_or(|b| cut < b.0) {
            best = Some((cut, p, s));
        }
    }
    match best {
        Some((_, p, s)) => Ok((p, s)),
        None => bail!("--partial: no slide of this pose crosses an image border (32 tries)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handclay_geometry::camera::rig_cameras;

    #[test]
    fn a_slid_pose_crosses_a_border_and_keeps_two_thirds_everywhere() {
        let model = HandModel::default_adult();
        let rig = handclay_config::rig::RigFile::load_or_named("poly12").unwrap();
        let cams = rig_cameras(&rig).unwrap();
        let home = model.flat_pose();
        let before = shares(&cams, &surface(&model, &home));
        assert!(before.iter().all(|&s| s == 1.0), "home is in every view");
        let mut rng = Rng::new(3);
        for _ in 0..5 {
            let (p, s) = slide_across_border(&model, &cams, &home, &mut rng).unwrap();
            let cut = s.iter().filter(|&&x| x < 1.0).count();
            assert!(cut >= 1, "{s:?}");
            assert!(s.iter().all(|&x| x >= MIN_SHARE), "{s:?}");
            assert_ne!(p.dof[28..], home.dof[28..]);
        }
    }
}
