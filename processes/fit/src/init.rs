//! The initial pose from the voxels (thesis §3.5.3), for the first frame and re-initialisation.
//!
//! The thesis asks the user to show a flat hand, fingers along +x (towards the front camera) and
//! the palm facing down. We keep that convention but use the inner model's principal axes instead
//! of the thesis's fingertip/centroid vectors: the longest axis is the fingers' direction (signed
//! towards +x), the shortest the palm's normal (signed towards +z, the back of the hand up), and
//! the model's centroid goes onto the voxels' centroid.

use crate::VoxelField;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::Point;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Principal axes (columns, by decreasing variance) of a covariance matrix.
fn principal_axes(cov: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    Matrix3::from_columns(&[
        eig.eigenvectors.column(idx[0]).into_owned(),
        eig.eigenvectors.column(idx[1]).into_owned(),
        eig.eigenvectors.column(idx[2]).into_owned(),
    ])
}

fn signed_frame(axes: &Matrix3<f64>) -> Matrix3<f64> {
    let mut x: Vector3<f64> = axes.column(0).into_owned();
    let mut z: Vector3<f64> = axes.column(2).into_owned();
    if x.x < 0.0 {
        x = -x;
    }
    if z.z < 0.0 {
        z = -z;
    }
    let y = z.cross(&x).normalize();
    let z = x.cross(&y);
    Matrix3::from_columns(&[x, y, z])
}

/// Covariance and centroid of the flat model's volume, sampled by its surface points.
fn model_moments(model: &HandModel) -> (Point, Matrix3<f64>) {
    let flat = model.pose(&model.flat_pose(), 1);
    let n = flat.surface.len() as f64;
    let c = flat.surface.iter().sum::<Point>() / n;
    let cov = flat
        .surface
        .iter()
        .map(|p| (p - c) * (p - c).transpose())
        .sum::<Matrix3<f64>>()
        / n;
    (c, cov)
}

/// A flat-hand pose placed and oriented onto the inner model; None when the model is empty.
pub fn initial_pose(model: &HandModel, field: &dyn VoxelField) -> Option<HandPose> {
    let (vc, _) = field.inner_centroid()?;
    let cov = field.inner_covariance()?;
    let (mc, mcov) = model_moments(model);
    let rv = signed_frame(&principal_axes(&cov));
    let rm = signed_frame(&principal_axes(&mcov));
    // Rotation taking the model's frame onto the voxels', applied about the model's centroid.
    let r = rv * rm.transpose();
    let flat = model.flat_pose();
    let w0 = Point::new(flat.dof[28], flat.dof[29], flat.dof[30]);
    let wrist = vc + r * (w0 - mc);
    let rot = Rotation3::from_matrix_unchecked(r);
    let (rx, ry, rz) = rot.euler_angles();
    let mut pose = flat;
    pose.dof[25] = rx.to_degrees();
    pose.dof[26] = ry.to_degrees();
    pose.dof[27] = rz.to_degrees();
    pose.dof[28] = wrist.x;
    pose.dof[29] = wrist.y;
    pose.dof[30] = wrist.z;
    Some(pose)
}
