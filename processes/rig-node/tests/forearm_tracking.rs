//! The rig's forearm path in one process: the scripted motion rendered with a forearm, each
//! frame cut as carve cuts it (the plane of the last trusted pose, else the hull's), sent
//! through the silhouette set's encoding, decoded as fit decodes it and tracked. The rig test
//! (tools/handclay/tests/rig_images.rs) runs the same through the processes.

use handclay_capture::{FrameSource, SimSource};
use handclay_carve::{CarveConfig, Octree, VoxelModel, DEFAULT_MAX_GRID_CELLS};
use handclay_fit::fitter::Fitter;
use handclay_fit::tracking::Tracker;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Method, Observation};
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_rig_node::fit::{keypoint_errors, silhouette_set_cut, silhouettes_from_set};
use handclay_rig_node::forearm::{self, Cutter};
use handclay_rig_node::views::Carvers;

struct Run {
    errors: Vec<(bool, f64)>,
    /// Frames with a silhouette at an image border, and of them those cut.
    touching: usize,
    cut_frames: usize,
    replayed: usize,
}

fn cameras(rig: &str) -> Vec<handclay_geometry::camera::Camera> {
    handclay_geometry::camera::rig_cameras(
        &handclay_config::rig::RigFile::load_or_named(rig).unwrap(),
    )
    .unwrap()
}

/// The first frame of the motion (hand alone) at which a silhouette reaches a border.
fn first_touching(rig: &str) -> usize {
    let mut source = SimSource::new(HandModel::default_adult(), cameras(rig), 3.0, 4.0).unwrap();
    let mut masks = Vec::new();
    (0..source.len())
        .find(|_| {
            source.next_frame(&mut masks).unwrap();
            masks
                .iter()
                .any(|m| forearm::touches_border(&m.data, m.width as usize, m.height as usize))
        })
        .expect("the motion reaches a border somewhere")
}

fn track(rig: &str, bend: Option<f64>, start: usize, frames: usize, cut: bool) -> Run {
    let cams = cameras(rig);
    let model = HandModel::default_adult();
    let mut source = SimSource::new(model.clone(), cams.clone(), 3.0, 4.0)
        .unwrap()
        .with_forearm(bend);
    source.seek(start);
    let cfg = CarveConfig {
        level: 8,
        ..CarveConfig::default()
    };
    let mut carvers = Carvers::new(&cams, cfg.clone()).unwrap();
    let mut replay = Carvers::new(&cams, cfg.clone()).unwrap();
    let mut cutter = Cutter::default();
    let fitter = Fitter::new(&model, FitOptions::tracking(Method::Lm)).unwrap();
    let mut tracker = Tracker::new(fitter);
    let mut trusted: Option<HandPose> = None;
    let mut masks: Vec<Mask> = Vec::new();
    let mut voxels = VoxelModel::default();
    let mut touching = 0;
    let mut run = Run {
        errors: Vec::new(),
        touching: 0,
        cut_frames: 0,
        replayed: 0,
    };
    for seq in 0..frames as u64 {
        let info = source.next_frame(&mut masks).unwrap();
        let truth = info.truth.expect("the simulator knows the pose");
        let images: Vec<&[u8]> = masks.iter().map(|m| m.data.as_slice()).collect();
        touching += masks
            .iter()
            .any(|m| forearm::touches_border(&m.data, m.width as usize, m.height as usize))
            as usize;
        let carver = carvers.carver(0).unwrap().unwrap();
        carver.set_silhouette_views(&images).unwrap();
        // As carve: the last trusted pose's wrist (kept through a loss), else the hull's.
        let plane = trusted
            .as_ref()
            .and_then(|p| forearm::plane_of_pose(&model, p));
        let arm = if cut {
            cutter.cut(carver, &images, plane).unwrap()
        } else {
            None
        };
        run.cut_frames += arm.is_some() as usize;
        let wrist = arm.as_ref().map(|a| a.wrist_cut());
        let (hdr, px) = silhouette_set_cut(
            &masks,
            arm.as_ref()
                .map(|a| (wrist.as_ref().unwrap(), a.known.as_slice())),
            seq,
        );
        let sil = silhouettes_from_set(&cams, &hdr, &px).expect("a matching set");
        // As carve: the octree the cut carved (clipped at the wrist), else carved now.
        let mut octree = Octree::default();
        if !cutter.take_octree(&mut octree) {
            carver.carve_into(&mut octree).unwrap();
        }
        // A replay cuts the recorded frame again at the recorded plane: the same silhouettes
        // and octree.
        if seq % 20 == 3 {
            if let Some(w) = &wrist {
                let mut again = Octree::default();
                let sil2 = forearm::recut(
                    &mut Cutter::default(),
                    &mut replay,
                    &images,
                    0,
                    w,
                    &mut again,
                )
                .unwrap()
                .expect("a cut frame is cut again");
                assert_eq!(again.leaves, octree.leaves);
                for (a, b) in sil.views.iter().zip(&sil2.views) {
                    assert_eq!((a.roi, a.area), (b.roi, b.area));
                    assert_eq!((&a.inside, &a.unknown), (&b.inside, &b.unknown));
                }
                run.replayed += 1;
            }
        }
        voxels.update(octree, DEFAULT_MAX_GRID_CELLS).unwrap();
        let field = CarvedField::new(&voxels);
        let r = tracker
            .step(&Observation {
                field: &field,
                silhouettes: Some(&sil),
            })
            .unwrap();
        let ok = r.lost.is_none();
        // As carve: a pose followed while the hand's model is in doubt places the wrist too.
        if handclay_fit::Lost::followable(&r.lost) {
            trusted = Some(r.pose);
        }
        let (mean, _) = keypoint_errors(&model, &r.pose, &model, &truth);
        run.errors.push((ok, mean));
    }
    run.touching = touching;
    run
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn the_scripted_motion_with_a_forearm_is_tracked_once_the_arm_is_cut() {
    let frames = 60;
    // (rig, bend, cut, frames that must be trusted). A wrist bent −20° is not solved: the
    // arm bulges on the palm's side of the plane, the hand cannot explain those pixels, and
    // correct fits are judged lost — it is here to show they are lost, not wrongly trusted.
    let cases = [
        ("thesis4", Some(12.0), true, frames / 2),
        ("poly6", Some(25.0), true, frames / 2),
        ("thesis4", Some(-20.0), true, 0),
        ("thesis4", Some(12.0), false, 0),
        ("poly8", None, true, frames * 9 / 10),
    ];
    for (rig, bend, cut, at_least) in cases {
        // The hand alone from 20 frames before its silhouette first reaches a border (part
        // of it out of a view: no arm to cut), the others from the motion's start.
        let start = match bend {
            None => first_touching(rig).saturating_sub(20),
            Some(_) => 0,
        };
        let run = track(rig, bend, start, frames, cut);
        let trusted: Vec<f64> = run
            .errors
            .iter()
            .filter(|(ok, _)| *ok)
            .map(|&(_, e)| e)
            .collect();
        let bad_trusted = trusted.iter().filter(|&&e| e > 8.0).count();
        let all: Vec<f64> = run.errors.iter().map(|&(_, e)| e).collect();
        eprintln!(
            "{rig}, bend {bend:?}, cut {cut}: {} at a border, {} cut, of {frames} frames; {} trusted, median \
             {:.2} mm trusted / {:.2} mm all, worst trusted {:.2} mm, {bad_trusted} trusted > 8 mm",
            run.touching,
            run.cut_frames,
            trusted.len(),
            median(trusted.clone()),
            median(all),
            trusted.iter().cloned().fold(0.0, f64::max),
        );
        assert_eq!(bad_trusted, 0, "a wrong pose trusted");
        assert!(
            trusted.len() >= at_least,
            "tracked {} of {frames}",
            trusted.len()
        );
        if bend.is_none() {
            // A hand partly out of a view is not an arm: left whole once a pose is tracked.
            assert!(run.touching > 0);
            assert_eq!(run.cut_frames, 0);
        } else if cut {
            assert_eq!(
                run.cut_frames, frames,
                "every frame's arm leaves the images"
            );
            assert_eq!(run.replayed, 3);
        }
        if at_least > 0 {
            assert!(median(trusted.clone()) < 2.0, "median {}", median(trusted));
        }
        if !cut {
            // The hand model cannot explain the arm: nothing is trusted without the cut.
            assert!(
                trusted.len() * 5 < frames,
                "{} trusted uncut",
                trusted.len()
            );
        }
    }
}
