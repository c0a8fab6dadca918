//! What the random benchmark's ingredients claim: random rigs see the workspace, calibration
//! error has the asked size, boundary noise moves the outline by about a pixel and no more.

use handclay_geometry::camera::rig_cameras;
use handclay_geometry::hand::HandModel;
use handclay_geometry::image::Mask;
use handclay_geometry::rigs::random_hemisphere;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};

#[test]
fn random_rigs_are_spread_on_the_upper_hemisphere_and_see_the_hand() {
    let model = HandModel::default_adult();
    for (seed, n) in [(1u64, 4usize), (2, 8), (3, 12)] {
        let rig = random_hemisphere(n, 25.0, &mut Rng::new(seed));
        let cams = rig_cameras(&rig).unwrap();
        assert_eq!(cams.len(), n);
        let centres: Vec<_> = cams.iter().map(|c| c.centre().unwrap()).collect();
        for (i, a) in centres.iter().enumerate() {
            assert!(a.z >= -20.0 - 1e-6, "camera {i} below the hand: {a:?}");
            let d = a.norm();
            assert!((350.0..500.0).contains(&d), "camera {i} at {d} mm");
            for b in &centres[i + 1..] {
                let ang = a
                    .normalize()
                    .dot(&b.normalize())
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
                // 25° asked; relaxed in 2° steps only when the cap cannot hold n.
                assert!(ang > 15.0, "two cameras {ang:.1}° apart");
            }
        }
        let mut sim = SimRig::new(&model, cams, 2);
        let mut masks = Vec::new();
        sim.render(&model, &model.flat_pose(), &mut masks);
        assert!(
            fully_in_view(&masks, 2),
            "seed {seed}: the home hand is cut by an image edge"
        );
        // Same seed, same rig.
        assert_eq!(rig, random_hemisphere(n, 25.0, &mut Rng::new(seed)));
    }
}

#[test]
fn calibration_error_has_the_asked_size() {
    let model = HandModel::default_adult();
    let pts = model.pose(&model.flat_pose(), 1).surface;
    let cams =
        rig_cameras(&handclay_config::rig::RigFile::load_or_named("thesis4").unwrap()).unwrap();
    let mut rng = Rng::new(9);
    for c in &cams {
        for want in [0.5, 2.0] {
            let p = c.perturbed(want, &pts, &mut rng);
            let mut sq = 0.0;
            for x in &pts {
                let (a, b) = (c.project(x).unwrap(), p.project(x).unwrap());
                sq += (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
            }
            let rms = (sq / pts.len() as f64).sqrt();
            assert!(
                (rms - want).abs() < 0.05 * want,
                "{}: asked {want}, got {rms:.3} px",
                c.name
            );
        }
        assert_eq!(c.perturbed(0.0, &pts, &mut rng), *c);
    }
}

#[test]
fn boundary_noise_moves_the_outline_by_a_pixel() {
    // A disc, so that every outline pixel is known.
    let mut m = Mask::new(120, 100);
    for y in 0..100 {
        for x in 0..120 {
            let (dx, dy) = (x as f64 + 0.5 - 60.0, y as f64 + 0.5 - 50.0);
            if dx * dx + dy * dy <= 35.0 * 35.0 {
                m.data[(y * 120 + x) as usize] = 255;
            }
        }
    }
    let mut noisy = m.clone();
    noisy.jitter_boundary(&mut Rng::new(4), 1, 6);
    let inside = |mm: &Mask, x: i64, y: i64| {
        x >= 0 && y >= 0 && x < 120 && y < 100 && mm.data[(y * 120 + x) as usize] != 0
    };
    let (mut eroded, mut dilated) = (0, 0);
    for y in 0..100i64 {
        for x in 0..120i64 {
            let (a, b) = (inside(&m, x, y), inside(&noisy, x, y));
            if a == b {
                continue;
            }
            // Only pixels next to the original outline change.
            let next = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|(dx, dy)| inside(&m, x + dx, y + dy) != a);
            assert!(next, "({x}, {y}) changed away from the outline");
            if a {
                eroded += 1;
            } else {
                dilated += 1;
            }
        }
    }
    // About 2π·35 ≈ 220 outline pixels: both kinds of change, in patches.
    assert!(
        eroded > 20 && dilated > 20,
        "eroded {eroded}, dilated {dilated}"
    );
    assert!(eroded + dilated < 300);
}
