//! Frame sets by driver timestamp: skewed clocks within the tolerance grouped, a missing frame
//! dropping its set (counted against the camera that lacked it), duplicates and out-of-order
//! frames discarded and counted, a gone camera left out.

use handclay_capture::camera::grouping::{Admission, Grouper, Stamp};

const MS: u64 = 1_000_000;
/// 30 fps; the default tolerance is half a period.
const PERIOD: u64 = 33 * MS;
const TOL: u64 = PERIOD / 2;

fn st(t_ms: f64, seq: u32) -> Stamp {
    Stamp {
        timestamp_ns: (t_ms * MS as f64) as u64,
        sequence: seq,
    }
}

/// Pushes camera `cam`'s frame (its payload: its own timestamp in ms, to check pairings).
fn push(g: &mut Grouper<u64>, cam: usize, t_ms: f64, seq: u32) -> Admission {
    g.push(cam, st(t_ms, seq), t_ms as u64)
}

fn payloads(set: &handclay_capture::camera::grouping::Group<u64>) -> Vec<Option<u64>> {
    set.frames.iter().map(|f| f.map(|(_, p)| p)).collect()
}

#[test]
fn skewed_clocks_within_the_tolerance_are_grouped() {
    let mut g = Grouper::new(3, TOL);
    // Camera 1 runs 9 ms late, camera 2 5 ms early: all within 16.5 ms of each other.
    for k in 0..5u32 {
        let t = 100.0 + 33.0 * k as f64;
        push(&mut g, 0, t, k);
        push(&mut g, 1, t + 9.0, k);
        push(&mut g, 2, t - 5.0, k);
    }
    for k in 0..5u64 {
        let set = g.next_set().expect("a set");
        let t = 100 + 33 * k;
        assert_eq!(payloads(&set), vec![Some(t), Some(t + 9), Some(t - 5)]);
        assert_eq!(set.timestamp_ns, (t - 5) * MS);
        assert_eq!(set.spread_ns, 14 * MS);
    }
    assert!(g.next_set().is_none(), "nothing left");
    let c = g.counts();
    assert_eq!((c.sets, c.dropped), (5, 0));
    assert!(c.cameras.iter().all(|c| c.grouped == 5 && c.missing == 0));
}

#[test]
fn a_skew_beyond_the_tolerance_is_not_grouped() {
    let mut g = Grouper::new(2, TOL);
    push(&mut g, 0, 100.0, 0);
    push(&mut g, 1, 120.0, 0); // 20 ms > 16.5 ms
    assert!(g.next_set().is_none());
    // Camera 0's frame of t=100 has no partner: dropped, counted against camera 1.
    let c = g.counts();
    assert_eq!(c.dropped, 1);
    assert_eq!((c.cameras[0].discarded, c.cameras[1].missing), (1, 1));
    push(&mut g, 0, 133.0, 1);
    assert_eq!(payloads(&g.next_set().unwrap()), vec![Some(133), Some(120)]);
}

#[test]
fn a_missing_frame_drops_its_set_and_is_counted_per_camera() {
    let mut g = Grouper::new(3, TOL);
    for k in 0..6u32 {
        let t = 33.0 * k as f64;
        push(&mut g, 0, t, k);
        if k != 2 {
            push(&mut g, 1, t + 1.0, k); // camera 1 misses frame 2
        }
        if k != 4 {
            push(&mut g, 2, t + 2.0, k); // camera 2 misses frame 4
        }
    }
    let mut got = Vec::new();
    while let Some(set) = g.next_set() {
        got.push(payloads(&set)[0].unwrap());
    }
    assert_eq!(
        got,
        vec![0, 33, 99, 165],
        "the sets of frames 2 and 4 are dropped"
    );
    let c = g.counts();
    assert_eq!((c.sets, c.dropped), (4, 2));
    assert_eq!(
        c.cameras.iter().map(|c| c.missing).collect::<Vec<_>>(),
        vec![0, 1, 1]
    );
    // The others' frames of a dropped instant are discarded: 0 lost two, 1 and 2 one each.
    assert_eq!(
        c.cameras.iter().map(|c| c.discarded).collect::<Vec<_>>(),
        vec![2, 1, 1]
    );
}

#[test]
fn duplicates_and_out_of_order_frames_are_discarded_and_counted() {
    let mut g = Grouper::new(2, TOL);
    assert_eq!(push(&mut g, 0, 0.0, 0), Admission::Queued);
    assert_eq!(
        push(&mut g, 0, 0.0, 0),
        Admission::Duplicate,
        "same frame twice"
    );
    assert_eq!(
        push(&mut g, 0, 33.0, 0),
        Admission::Duplicate,
        "same sequence"
    );
    assert_eq!(push(&mut g, 0, 33.0, 1), Admission::Queued);
    assert_eq!(push(&mut g, 0, 20.0, 2), Admission::OutOfOrder);
    assert_eq!(push(&mut g, 1, 1.0, 7), Admission::Queued);
    assert_eq!(push(&mut g, 1, 34.0, 8), Admission::Queued);
    assert_eq!(push(&mut g, 1, 34.0, 8), Admission::Duplicate);
    assert_eq!(payloads(&g.next_set().unwrap()), vec![Some(0), Some(1)]);
    assert_eq!(payloads(&g.next_set().unwrap()), vec![Some(33), Some(34)]);
    assert!(g.next_set().is_none());
    let c = g.counts();
    assert_eq!(
        (
            c.cameras[0].duplicates,
            c.cameras[0].out_of_order,
            c.cameras[1].duplicates
        ),
        (2, 1, 1)
    );
    assert_eq!((c.sets, c.dropped), (2, 0));
}

#[test]
fn a_gone_camera_is_left_out_and_its_sets_marked_partial() {
    let mut g = Grouper::new(3, TOL);
    push(&mut g, 0, 0.0, 0);
    push(&mut g, 1, 0.0, 0);
    push(&mut g, 2, 0.0, 0);
    assert!(g.next_set().is_some());
    push(&mut g, 0, 33.0, 1);
    push(&mut g, 1, 33.0, 1);
    assert!(g.next_set().is_none(), "waits for camera 2");
    g.mark_gone(2);
    assert_eq!(push(&mut g, 2, 33.0, 1), Admission::Gone);
    let set = g.next_set().unwrap();
    assert_eq!(payloads(&set), vec![Some(33), Some(33), None]);
    let c = g.counts();
    assert_eq!((c.sets, c.partial), (2, 1));
    assert!(c.cameras[2].gone && !c.cameras[0].gone);
    assert!(c
        .summary(&["a".into(), "b".into(), "c".into()])
        .contains("c: 1 frames"));
}

#[test]
fn a_camera_far_ahead_is_bounded() {
    let mut g = Grouper::new(2, TOL);
    for k in 0..20u32 {
        push(&mut g, 0, 33.0 * k as f64, k);
    }
    assert!(g.next_set().is_none());
    assert_eq!(g.counts().cameras[0].discarded, 12, "8 frames are kept");
}
