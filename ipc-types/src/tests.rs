use super::*;
use core::mem::{align_of, offset_of, size_of};
use iceoryx2::prelude::ZeroCopySend;

#[test]
fn layouts_are_fixed() {
    assert_eq!(offset_of!(FrameSetHeader, sequence), 0);
    assert_eq!(offset_of!(FrameSetHeader, capture_ns), 8);
    assert_eq!(offset_of!(FrameSetHeader, cameras), 24);
    assert_eq!(offset_of!(FrameSetHeader, missing_views), 44);
    assert_eq!(offset_of!(FrameSetHeader, truth_dof), 48);
    assert_eq!(offset_of!(SilhouetteSetHeader, missing_views), 64);
    assert_eq!(offset_of!(SilhouetteSetHeader, truth_dof), 72);
    assert_eq!(offset_of!(OctreeHeader, origin), 40);
    assert_eq!(offset_of!(OctreeHeader, truth_dof), 112);
    assert_eq!(offset_of!(HandPoseMsg, dof), 72);
    assert_eq!(offset_of!(HandPoseMsg, keypoints), 72 + 8 * N_DOF);
    assert_eq!(offset_of!(LeafRecord, level), 6);
    assert_eq!(offset_of!(LeafRecord, color), 7);
    assert_eq!(align_of::<LeafRecord>(), 2);
    assert_eq!(size_of::<[LeafRecord; 3]>(), 24);
}

#[test]
fn type_names_are_versioned() {
    // SAFETY: type_name only returns the derive's string.
    let names = unsafe {
        [
            FrameSetHeader::type_name(),
            OctreeHeader::type_name(),
            LeafRecord::type_name(),
            HandPoseMsg::type_name(),
            Vertex::type_name(),
            Quad::type_name(),
            ClaySurfaceHeader::type_name(),
            ClayTopologyHeader::type_name(),
            NodeStats::type_name(),
            SilhouetteSetHeader::type_name(),
            HandShapeMsg::type_name(),
            ClaySettingsMsg::type_name(),
        ]
    };
    for n in names {
        let version = n.rsplit_once(".v").map(|(_, v)| v.parse::<u32>().is_ok());
        assert!(n.starts_with("handclay.") && version == Some(true), "{n}");
    }
    let mut sorted = names.to_vec();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), names.len());
}

#[test]
fn missing_views_are_bits_per_camera() {
    let h = FrameSetHeader {
        cameras: 4,
        missing_views: 0b0010,
        ..FrameSetHeader::default()
    };
    assert!(!h.is_missing(0) && h.is_missing(1) && !h.is_missing(2));
    // Out of range: never missing, never a panic.
    assert!(!view_missing(u32::MAX, 32) && !view_missing(u32::MAX, usize::MAX));
    assert!(view_missing(1 << 31, 31));
    let s = SilhouetteSetHeader {
        cameras: 4,
        missing_views: 0b1010,
        ..SilhouetteSetHeader::default()
    };
    assert_eq!(s.present_views(), 2);
    assert_eq!(
        lost_reason::name(lost_reason::TOO_FEW_VIEWS),
        "too_few_views"
    );
}

#[test]
fn enums_round_trip() {
    assert_eq!(PixelFormat::from_u32(1), Some(PixelFormat::Mask8));
    assert_eq!(PixelFormat::from_u32(7), None);
    for s in STAGES {
        assert_eq!(Stage::from_u32(s as u32), Some(s));
    }
    assert!(!HandPoseMsg::zeroed().is_tracking());
}
