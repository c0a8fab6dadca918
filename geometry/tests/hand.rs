//! The skeletal hand: forward kinematics against joint positions computed by hand, coupling,
//! ranges, and the skin's sizes and binding.

use handclay_config::hand::HandSpec;
use handclay_config::pose::{dof_index, PoseFile};
use handclay_geometry::hand::{finger_dof, HandModel, HandPose, PoseError, KEYPOINT_NAMES};
use handclay_geometry::Point;

fn kp(model: &HandModel, pose: &HandPose, name: &str) -> Point {
    let i = KEYPOINT_NAMES.iter().position(|n| *n == name).unwrap();
    model.skeleton.pose(&pose.dof).keypoints[i]
}

fn close(a: Point, b: Point, tol: f64) {
    assert!((a - b).norm() < tol, "{a:?} vs {b:?}");
}

#[test]
fn flat_hand_keypoints_by_hand() {
    let m = HandModel::default_adult();
    let s = &m.spec;
    let mut p = m.flat_pose();
    p.dof[28..31].copy_from_slice(&[0.0, 0.0, 0.0]);
    // Middle finger: column y = w/8, MP at palm length − setback, phalanges along +x.
    let f = &s.finger[1];
    let mp = Point::new(s.palm.length - f.mp_setback, s.palm.width / 8.0, 0.0);
    close(kp(&m, &p, "middle_mp"), mp, 1e-9);
    close(
        kp(&m, &p, "middle_cm"),
        mp - Point::x() * f.metacarpal,
        1e-9,
    );
    close(kp(&m, &p, "middle_pip"), mp + Point::x() * f.proximal, 1e-9);
    close(
        kp(&m, &p, "middle_tip"),
        mp + Point::x() * (f.proximal + f.middle + f.distal),
        1e-9,
    );
    // Thumb: along its yaw in the palm plane from the CM.
    let t = &s.thumb;
    let d = Point::new(t.yaw.to_radians().cos(), t.yaw.to_radians().sin(), 0.0);
    close(kp(&m, &p, "thumb_cm"), Point::from(t.cm), 1e-9);
    close(
        kp(&m, &p, "thumb_tip"),
        Point::from(t.cm) + d * (t.metacarpal + t.proximal + t.distal),
        1e-9,
    );
}

#[test]
fn flexion_and_abduction_by_hand() {
    let m = HandModel::default_adult();
    let s = &m.spec;
    let f = &s.finger[0];
    let mut p = m.flat_pose();
    p.dof[28..31].copy_from_slice(&[0.0, 0.0, 0.0]);
    let mp = kp(&m, &p, "index_mp");
    // MP flexed 90°: the finger points to the palm side (−z), straight.
    p.dof[finger_dof(0, 2)] = 90.0;
    close(kp(&m, &p, "index_pip"), mp - Point::z() * f.proximal, 1e-9);
    // …and PIP 90° more: the middle phalanx points back towards the wrist (−x).
    p.dof[finger_dof(0, 3)] = 90.0;
    close(
        kp(&m, &p, "index_dip"),
        mp - Point::z() * f.proximal - Point::x() * f.middle,
        1e-9,
    );
    // Abduction 30° of the index turns it towards the thumb (+y) in the palm plane.
    let mut q = m.flat_pose();
    q.dof[28..31].copy_from_slice(&[0.0, 0.0, 0.0]);
    q.dof[finger_dof(0, 1)] = 30.0;
    let (s30, c30) = 30f64.to_radians().sin_cos();
    close(
        kp(&m, &q, "index_pip"),
        mp + Point::new(c30, s30, 0.0) * f.proximal,
        1e-9,
    );
    // Ring abduction goes the other way (abduction_sign = −1).
    let ring_mp = kp(&m, &q, "ring_mp");
    q.dof[finger_dof(2, 1)] = 30.0;
    close(
        kp(&m, &q, "ring_pip"),
        ring_mp + Point::new(c30, -s30, 0.0) * s.finger[2].proximal,
        1e-9,
    );
    // CM flexion rotates the metacarpal about the CM: MP moves towards the palm side.
    let mut c = m.flat_pose();
    c.dof[28..31].copy_from_slice(&[0.0, 0.0, 0.0]);
    let cm = kp(&m, &c, "little_cm");
    c.dof[finger_dof(3, 0)] = 10.0;
    let (s10, c10) = 10f64.to_radians().sin_cos();
    close(
        kp(&m, &c, "little_mp"),
        cm + Point::new(c10, 0.0, -s10) * s.finger[3].metacarpal,
        1e-9,
    );
}

#[test]
fn wrist_moves_everything_rigidly() {
    let m = HandModel::default_adult();
    let mut a = m.flat_pose();
    a.dof[finger_dof(1, 2)] = 40.0;
    let mut b = a;
    b.dof[25..31].copy_from_slice(&[10.0, -20.0, 30.0, 5.0, -7.0, 11.0]);
    let ka = m.skeleton.pose(&a.dof).keypoints;
    let kb = m.skeleton.pose(&b.dof).keypoints;
    let w = handclay_geometry::hand::skeleton::wrist_frame(10.0, -20.0, 30.0, [5.0, -7.0, 11.0]);
    let wa = handclay_geometry::hand::skeleton::wrist_frame(
        0.0,
        0.0,
        0.0,
        a.dof[28..31].try_into().unwrap(),
    );
    for (pa, pb) in ka.iter().zip(&kb) {
        close(w.apply(&wa.inverse().apply(pa)), *pb, 1e-9);
    }
    // The skin moves rigidly too: pairwise distances kept.
    let sa = m.pose(&a, 1).surface;
    let sb = m.pose(&b, 1).surface;
    for i in (0..sa.len()).step_by(37) {
        let j = (i * 7 + 3) % sa.len();
        assert!(((sa[i] - sa[j]).norm() - (sb[i] - sb[j]).norm()).abs() < 1e-9);
    }
}

#[test]
fn dip_coupling_and_ranges() {
    let m = HandModel::default_adult();
    assert!(m.coupled);
    let file = PoseFile::thesis();
    // Pose-C gives only index MP; coupling leaves DIP = 2/3 PIP = 0.
    let text = "[[pose]]\nname = \"x\"\nmiddle_pip = 60.0\n";
    let f = PoseFile::parse(text, "test").unwrap();
    let p = HandPose::from_entry(&m.spec, &f.pose[0], true);
    assert!((p.dof[finger_dof(1, 4)] - 40.0).abs() < 1e-12);
    let p = HandPose::from_entry(&m.spec, &f.pose[0], false);
    assert_eq!(p.dof[finger_dof(1, 4)], 0.0);
    // An explicit DIP is kept (Pose-B breaks the coupling on purpose).
    let b = HandPose::from_entry(&m.spec, file.get("Pose-B").unwrap(), true);
    assert_eq!(b.dof[finger_dof(0, 4)], 10.0);
    let mut c = b;
    c.couple_dip();
    assert!((c.dof[finger_dof(0, 4)] - 20.0 / 3.0).abs() < 1e-12);
    // Every thesis pose is within the default ranges.
    for e in &file.pose {
        HandPose::from_entry(&m.spec, e, true)
            .check(&m.ranges)
            .unwrap();
    }
    // Out of range and NaN are refused; clamp brings a pose back into range.
    let mut bad = m.flat_pose();
    bad.dof[dof_index("index_pip").unwrap()] = 150.0;
    assert!(matches!(
        bad.check(&m.ranges),
        Err(PoseError::OutOfRange {
            joint: "index_pip",
            ..
        })
    ));
    assert!(bad.clamp(&m.ranges));
    assert_eq!(bad.dof[dof_index("index_pip").unwrap()], 110.0);
    bad.check(&m.ranges).unwrap();
    let mut nan = m.flat_pose();
    nan.dof[3] = f64::NAN;
    assert!(matches!(
        nan.check(&m.ranges),
        Err(PoseError::NotFinite { .. })
    ));
}

#[test]
fn pose_and_hand_files_reject_bad_input() {
    let e = PoseFile::parse("[[pose]]\nname = \"x\"\nindex_pipp = 3.0\n", "p.toml").unwrap_err();
    assert!(
        e.to_string().contains("index_pipp") && e.to_string().contains("unknown joint"),
        "{e}"
    );
    assert!(PoseFile::parse("[[pose]]\nname = \"x\"\nindex_pip = nan\n", "p.toml").is_err());
    let good = handclay_config::embedded::HAND;
    let bad = good.replace("thickness = 24.0", "thickness = -1.0");
    let e = HandSpec::parse(&bad, "h.toml").unwrap_err();
    assert!(e.to_string().contains("palm.thickness"), "{e}");
    let e = HandSpec::parse(&format!("{good}\nextra = 1\n"), "h.toml").unwrap_err();
    assert!(e.to_string().contains("extra"), "{e}");
    // Every value is checked for finiteness (issue 12: `yaw = nan` made `hand info` panic).
    for (from, to, key) in [
        ("yaw = 40.0", "yaw = nan", "thumb.yaw"),
        ("roll = 60.0", "roll = inf", "thumb.roll"),
        (
            "base = [22.0, 20.0]",
            "base = [nan, 20.0]",
            "thumb.section.base[0]",
        ),
        (
            "base = [18.0, 18.0]",
            "base = [18.0, nan]",
            "finger.index.section.base[1]",
        ),
    ] {
        let bad = good.replacen(from, to, 1);
        assert_ne!(bad, good, "{from}");
        let e = HandSpec::parse(&bad, "h.toml").unwrap_err();
        assert!(e.to_string().contains(key), "{key}: {e}");
    }
}

#[test]
fn skin_sizes_and_binding() {
    let m = HandModel::default_adult();
    let sizes: Vec<(usize, usize)> = m
        .subdivisions
        .iter()
        .map(|s| (s.n_points(), s.faces.len()))
        .collect();
    assert_eq!(sizes, vec![(120, 118), (474, 472), (1890, 1888)]);
    assert_eq!(m.lattice.link.len(), 120);
    // Every link that carries skin has points, and every finger's distal link reaches the tip.
    for l in [0usize, 2, 3, 5, 6, 7, 9, 10, 11, 13, 14, 15, 17, 18, 19] {
        assert!(
            m.lattice.points_of_link(l).count() > 0,
            "link {l} has no control points"
        );
    }
    // The flat hand's surface is closed, outward and of plausible volume (cm³).
    let posed = m.pose(&m.flat_pose(), 2);
    let mesh = m.surface_mesh(&posed);
    mesh.validate().unwrap();
    let v = mesh.volume() / 1000.0;
    assert!((150.0..600.0).contains(&v), "hand volume {v} cm³");
    // The fingertip keypoint lies just inside the skin's tip.
    let tip = posed.skeleton.keypoints[14];
    let far = posed.surface.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    assert!(
        far > tip.x && far - tip.x < 8.0,
        "skin tip {far} vs keypoint {}",
        tip.x
    );
}
