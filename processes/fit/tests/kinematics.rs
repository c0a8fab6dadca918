//! The exact kinematic derivatives against finite differences, for every fitted column.

use handclay_fit::context::FitContext;
use handclay_fit::kinematics::apply_step;
use handclay_geometry::hand::{HandModel, HandPose};
use nalgebra::Vector3;

fn test_pose(model: &HandModel) -> HandPose {
    let mut p = model.flat_pose();
    let vals = [
        12.0, 15.0, 5.0, 20.0, 25.0, 2.0, 7.0, 30.0, 40.0, 0.0, 3.0, -5.0, 45.0, 30.0, 0.0, 4.0,
        6.0, 20.0, 50.0, 0.0, 5.0, 10.0, 35.0, 60.0, 0.0, 10.0, -15.0, 20.0,
    ];
    p.dof[..28].copy_from_slice(&vals);
    p.couple_dip();
    p
}

#[test]
fn surface_and_midpoint_derivatives_match_finite_differences() {
    let model = HandModel::default_adult();
    let ctx = FitContext::new(&model);
    let pose = test_pose(&model);
    let level = 1;
    let mut s = ctx.scratch(&pose, level);
    ctx.pose(&pose, level, &mut s, true);
    let base_surface = s.posed.surface.clone();
    let base_mid = s.mid.clone();
    let n = ctx.params.n_cols();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for col in 0..n {
        let mut step = vec![0.0; n];
        step[col] = h;
        let mut moved = pose;
        apply_step(&ctx.params, &mut moved.dof, &step);
        let mut s2 = ctx.scratch(&moved, level);
        ctx.pose(&moved, level, &mut s2, true);
        for (i, (a, b)) in base_surface
            .iter()
            .zip(&s2.posed.surface)
            .enumerate()
            .step_by(7)
        {
            let fd = (b - a) / h;
            for g in [Vector3::x(), Vector3::y(), Vector3::z()] {
                let mut row = vec![0.0; n];
                ctx.fine_row(level, &s, i, &g, &mut row);
                let err = (row[col] - fd.dot(&g)).abs();
                worst = worst.max(err / (1.0 + fd.norm()));
                assert!(
                    err < 1e-3 * (1.0 + fd.norm()),
                    "column {col}, point {i}: analytic {} vs numeric {}",
                    row[col],
                    fd.dot(&g)
                );
            }
        }
        for (e, (a, b)) in base_mid.iter().zip(&s2.mid).enumerate().step_by(5) {
            let fd = (b - a) / h;
            let mut row = vec![0.0; n];
            ctx.mid_row(&s, e, &Vector3::new(0.3, -0.5, 0.8), &mut row);
            assert!(
                (row[col] - fd.dot(&Vector3::new(0.3, -0.5, 0.8))).abs() < 1e-3 * (1.0 + fd.norm()),
                "midpoint {e} column {col}"
            );
        }
    }
    println!("worst relative derivative error {worst:e}");
}
