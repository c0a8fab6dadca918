//! Fingers may not pass through each other: for every two bones on different chains whose
//! cores overlap, a residual of the overlap pushes both apart. Silhouettes cannot tell two
//! fingers passing through each other from two fingers touching; anatomy can.

use crate::context::FitContext;
use crate::kinematics::rigid_point_row;
use handclay_geometry::hand::volume::Contact;
use handclay_geometry::hand::SkeletonPose;

/// Adds a residual per overlapping pair through `add(r, row)`; returns how many overlap.
pub fn accumulate(
    ctx: &FitContext,
    sk: &SkeletonPose,
    weight: f64,
    contacts: &mut Vec<Contact>,
    jacobian: bool,
    row: &mut [f64],
    mut add: impl FnMut(f64, &[f64]),
) -> usize {
    let vol = &ctx.volume;
    vol.contacts(sk, 0.0, contacts);
    for c in contacts.iter() {
        if jacobian {
            row.iter_mut().for_each(|x| *x = 0.0);
            let d = c.pa - c.pb;
            let n = if d.norm() > 1e-9 {
                d / d.norm()
            } else {
                nalgebra::Vector3::z()
            };
            // depth = ra + rb − |pa − pb| falls as pa moves along n and pb against it.
            let (la, lb) = (vol.capsules[c.a].link, vol.capsules[c.b].link);
            rigid_point_row(&ctx.params, &ctx.movers, sk, la, &c.pa, &(-n * weight), row);
            rigid_point_row(&ctx.params, &ctx.movers, sk, lb, &c.pb, &(n * weight), row);
        }
        add(weight * c.depth, row);
    }
    contacts.len()
}
