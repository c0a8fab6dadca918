//! The camera rig over scripted fake cameras: sets formed and converted, a camera unplugged
//! mid-run (stop: the error names it; continue: carried on without it, reported), a stalled
//! camera timing out instead of hanging, bad frames counted and skipped.

use handclay_capture::camera::fake::{FakeDevice, FakeEvent};
use handclay_capture::camera::rig::{CameraRig, OnUnplug, RigCamera, RigError, RigSettings};
use handclay_capture::camera::{DeviceError, RawFrame};
use std::time::{Duration, Instant};

const PERIOD: u64 = 33_333_333;

fn grey(w: u32, h: u32, level: u8) -> RawFrame {
    RawFrame {
        fourcc: *b"GREY",
        width: w,
        height: h,
        stride: w,
        bytes: vec![level; (w * h) as usize],
        timestamp_ns: 0,
        sequence: 0,
    }
}

fn settings(on_unplug: OnUnplug) -> RigSettings {
    RigSettings {
        width: 4,
        height: 2,
        tolerance_ns: PERIOD / 2,
        timeout: Duration::from_millis(60),
        on_unplug,
    }
}

fn rig(scripts: Vec<Vec<FakeEvent>>, on_unplug: OnUnplug) -> CameraRig<FakeDevice> {
    let cams = scripts
        .into_iter()
        .enumerate()
        .map(|(i, s)| RigCamera {
            name: format!("cam{i}"),
            device: format!("/dev/fake{i}"),
            dev: FakeDevice::new(s),
        })
        .collect();
    CameraRig::new(cams, settings(on_unplug))
}

/// Camera `level` sends `n` frames from t = 1 s (+ `skew_ms`), its grey level its number.
fn steady(level: u8, n: usize, skew_ms: u64) -> Vec<FakeEvent> {
    FakeDevice::steady(
        &grey(4, 2, level),
        n,
        1_000_000_000 + skew_ms * 1_000_000,
        PERIOD,
    )
}

#[test]
fn sets_come_in_camera_order_with_skewed_clocks() {
    let mut r = rig(
        vec![steady(10, 5, 0), steady(20, 5, 7), steady(30, 5, 3)],
        OnUnplug::Stop,
    );
    for _ in 0..5 {
        let set = r.next_set().unwrap().unwrap();
        let levels: Vec<u8> = set
            .images
            .iter()
            .map(|i| i.as_ref().unwrap().data[0])
            .collect();
        assert_eq!(levels, vec![10, 20, 30]);
        assert_eq!(set.spread_ns, 7_000_000);
    }
    assert_eq!(r.counts().sets, 5);
}

#[test]
fn unplugged_with_stop_fails_naming_the_camera() {
    let mut second = steady(20, 3, 0);
    second.push(FakeEvent::Unplug);
    let mut r = rig(vec![steady(10, 10, 0), second], OnUnplug::Stop);
    for _ in 0..3 {
        assert!(r.next_set().unwrap().is_some());
    }
    let e = r.next_set().unwrap_err();
    assert!(matches!(
        &e,
        RigError::Device {
            err: DeviceError::Unplugged { .. },
            ..
        }
    ));
    assert!(!e.is_timeout());
    assert!(
        e.to_string()
            .starts_with("camera 'cam1' (/dev/fake1): unplugged"),
        "{e}"
    );
}

#[test]
fn unplugged_with_continue_carries_on_without_the_camera() {
    let mut second = steady(20, 3, 0);
    second.push(FakeEvent::Unplug);
    let mut r = rig(
        vec![steady(10, 8, 0), second, steady(30, 8, 2)],
        OnUnplug::Continue,
    );
    for _ in 0..3 {
        let set = r.next_set().unwrap().unwrap();
        assert!(set.images.iter().all(|i| i.is_some()));
    }
    let events = r.take_events();
    assert!(events.is_empty(), "{events:?}");
    for _ in 3..8 {
        let set = r.next_set().unwrap().unwrap();
        assert!(set.images[0].is_some() && set.images[1].is_none() && set.images[2].is_some());
    }
    let events = r.take_events();
    assert_eq!(events.len(), 1, "{events:?}");
    assert!(
        events[0].contains("camera 'cam1' (/dev/fake1) unplugged"),
        "{events:?}"
    );
    let c = r.counts();
    assert!(c.cameras[1].gone);
    assert_eq!((c.sets, c.partial), (8, 5));
}

#[test]
fn every_camera_gone_is_an_error() {
    let mut r = rig(
        vec![vec![FakeEvent::Unplug], vec![FakeEvent::Unplug]],
        OnUnplug::Continue,
    );
    let e = r.next_set().unwrap_err();
    assert!(matches!(e, RigError::AllGone { .. }), "{e}");
}

#[test]
fn a_stalled_camera_times_out_instead_of_hanging() {
    let mut stalled = steady(20, 2, 0);
    stalled.push(FakeEvent::Stall);
    stalled.extend(steady(20, 4, 0).into_iter().skip(2));
    let mut r = rig(vec![steady(10, 6, 0), stalled], OnUnplug::Stop);
    for _ in 0..2 {
        assert!(r.next_set().unwrap().is_some());
    }
    let t = Instant::now();
    let e = r.next_set().unwrap_err();
    let waited = t.elapsed();
    assert!(e.is_timeout(), "{e}");
    assert!(e.to_string().contains("cam1") && e.to_string().contains("no frame within 60 ms"));
    assert!(
        waited >= Duration::from_millis(60) && waited < Duration::from_secs(2),
        "{waited:?}"
    );
    assert_eq!(r.counts().cameras[1].timeouts, 1);
    // The camera comes back: its next frames are grouped again.
    assert!(r.next_set().unwrap().is_some());
    // A camera that stopped sending for good (its script played out): every call returns.
    let t = Instant::now();
    for _ in 0..3 {
        let _ = r.next_set();
    }
    assert!(t.elapsed() < Duration::from_secs(2));
}

#[test]
fn bad_frames_are_counted_and_their_sets_dropped() {
    let mut second = steady(20, 4, 0);
    if let FakeEvent::Frame(f) = &mut second[1] {
        f.bytes.truncate(5); // a torn buffer
    }
    if let FakeEvent::Frame(f) = &mut second[2] {
        f.width = 8; // not the rig's size
        f.bytes = vec![0; 16];
    }
    let mut r = rig(vec![steady(10, 4, 0), second], OnUnplug::Stop);
    let set = r.next_set().unwrap().unwrap();
    assert_eq!(set.timestamp_ns, 1_000_000_000);
    let set = r.next_set().unwrap().unwrap();
    assert_eq!(set.timestamp_ns, 1_000_000_000 + 3 * PERIOD);
    let c = r.counts();
    assert_eq!(
        (c.cameras[1].bad_frames, c.cameras[1].missing, c.dropped),
        (2, 2, 2)
    );
    let events = r.take_events();
    assert_eq!(events.len(), 1, "reported once: {events:?}");
    assert!(
        events[0].contains("grey 4x2: a buffer of 5 bytes, expected 8"),
        "{events:?}"
    );
}

/// Under `continue` an unplugged camera's view is marked missing in every later frame set
/// (bit 1 here), its mask all zero: carve and fit then leave it out instead of reading it as a
/// view with no hand in it.
#[test]
fn unplugged_with_continue_marks_the_view_missing_in_the_frame_sets() {
    use handclay_capture::camera::source::{
        SegmentMethod, SegmentSettings, SegmentedSource, Segmenter,
    };
    use handclay_capture::FrameSource;
    use handclay_geometry::camera::Camera;

    let rig_file = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    let p = handclay_geometry::camera::rig_cameras(&rig_file).unwrap()[0].p;
    let cams: Vec<Camera> = (0..3)
        .map(|i| Camera {
            name: format!("cam{i}"),
            width: 4,
            height: 2,
            p,
        })
        .collect();
    let segmenter = Segmenter::new(
        &SegmentSettings::new(SegmentMethod::ChromaKey {
            key: [0, 0, 255],
            tolerance: 0.1,
        }),
        &cams,
    )
    .unwrap();
    let mut second = steady(20, 3, 0);
    second.push(FakeEvent::Unplug);
    let r = rig(
        vec![steady(10, 8, 0), second, steady(30, 8, 2)],
        OnUnplug::Continue,
    );
    let mut source = SegmentedSource::new(r, segmenter, &cams);
    let mut masks = Vec::new();
    for k in 0..8 {
        let info = source.next_frame(&mut masks).unwrap();
        let want = if k < 3 { 0 } else { 0b010 };
        assert_eq!(info.missing, want, "set {k}");
        assert_eq!(masks.len(), 3);
        if k >= 3 {
            assert!(masks[1].data.iter().all(|&b| b == 0), "set {k}");
            assert_eq!((masks[1].width, masks[1].height), (4, 2));
        }
    }
    assert_eq!(source.take_events().len(), 1);
}
