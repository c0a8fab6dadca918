//! The rig's messages in Foxglove's schemas: what the 3-D and image panels show without
//! configuration. Lengths in metres (Foxglove's unit; the rig's are mm), frame `world`.

use foxglove::schemas::{
    Color, FrameTransform, FrameTransforms, LinePrimitive, PackedElementField, Point3, PointCloud,
    Pose, Quaternion, RawImage, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
    TriangleListPrimitive, Vector3,
};
use handclay_config::pose::DOF_NAMES;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_ipc_types::{
    lost_reason, ClaySurfaceHeader, FrameSetHeader, HandPoseMsg, LeafRecord, OctreeHeader, Quad,
    Vertex, CHAINS,
};

pub const WORLD: &str = "world";
const MM: f64 = 1e-3;

pub fn timestamp(unix_ns: u64) -> Timestamp {
    Timestamp::new(
        (unix_ns / 1_000_000_000) as u32,
        (unix_ns % 1_000_000_000) as u32,
    )
}

fn point(p: [f64; 3]) -> Point3 {
    Point3 {
        x: p[0] * MM,
        y: p[1] * MM,
        z: p[2] * MM,
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// One camera's image of a frame set (mono8; silhouettes are 0/255).
pub fn camera_image(h: &FrameSetHeader, px: &[u8], camera: usize, stamp: Timestamp) -> RawImage {
    let n = h.width as usize * h.height as usize;
    RawImage {
        timestamp: Some(stamp),
        frame_id: format!("camera{camera}"),
        width: h.width,
        height: h.height,
        encoding: "mono8".into(),
        step: h.width,
        data: foxglove::bytes::Bytes::copy_from_slice(&px[camera * n..(camera + 1) * n]),
    }
}

/// The inner model's (BLACK) leaves as points at their centres, with the leaf's side as a field.
pub fn voxels(h: &OctreeHeader, leaves: &[LeafRecord], stamp: Timestamp) -> PointCloud {
    let mut data = Vec::with_capacity(16 * leaves.len());
    for l in leaves.iter().filter(|l| l.color == 2) {
        let s = h.side / (1u64 << l.level) as f64;
        let c = [
            h.origin[0] + (l.x as f64 + 0.5) * s,
            h.origin[1] + (l.y as f64 + 0.5) * s,
            h.origin[2] + (l.z as f64 + 0.5) * s,
        ];
        for v in c.iter().chain(std::iter::once(&s)) {
            data.extend_from_slice(&((v * MM) as f32).to_le_bytes());
        }
    }
    let field = |name: &str, offset| PackedElementField {
        name: name.into(),
        offset,
        r#type: 7, // FLOAT32
    };
    PointCloud {
        timestamp: Some(stamp),
        frame_id: WORLD.into(),
        pose: None,
        point_stride: 16,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("side", 12),
        ],
        data: data.into(),
    }
}

/// Bones of the skeleton as keypoint index pairs: wrist → each chain's CM, then along it.
pub fn bones() -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    for (first, len) in [(1, 4), (5, 5), (10, 5), (15, 5), (20, 5)] {
        v.push((0, first));
        for k in first..first + len - 1 {
            v.push((k, k + 1));
        }
    }
    v
}

fn state_colour(m: &HandPoseMsg) -> Option<Color> {
    if m.is_tracking() {
        rgba(0.2, 0.8, 0.3, 1.0)
    } else {
        rgba(0.9, 0.2, 0.2, 1.0)
    }
}

/// The skeleton: bones as lines, joints as spheres (green while tracking, red when lost).
pub fn skeleton(m: &HandPoseMsg, stamp: Timestamp) -> SceneUpdate {
    let mut points = Vec::new();
    for (a, b) in bones() {
        points.push(point(m.keypoints[a]));
        points.push(point(m.keypoints[b]));
    }
    let spheres = m
        .keypoints
        .iter()
        .map(|k| SpherePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 {
                    x: k[0] * MM,
                    y: k[1] * MM,
                    z: k[2] * MM,
                }),
                orientation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                }),
            }),
            size: Some(Vector3 {
                x: 0.008,
                y: 0.008,
                z: 0.008,
            }),
            color: state_colour(m),
        })
        .collect();
    entity(
        "skeleton",
        stamp,
        SceneEntity {
            lines: vec![LinePrimitive {
                r#type: 2, // LINE_LIST
                thickness: 3.0,
                scale_invariant: true,
                points,
                color: state_colour(m),
                ..Default::default()
            }],
            spheres,
            ..Default::default()
        },
    )
}

fn entity(id: &str, stamp: Timestamp, e: SceneEntity) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![],
        entities: vec![SceneEntity {
            timestamp: Some(stamp),
            frame_id: WORLD.into(),
            id: id.into(),
            ..e
        }],
    }
}

fn triangles(
    id: &str,
    stamp: Timestamp,
    points: Vec<Point3>,
    quads: impl Iterator<Item = [u32; 4]>,
    color: Option<Color>,
) -> SceneUpdate {
    let mut indices = Vec::new();
    for q in quads {
        indices.extend_from_slice(&[q[0], q[1], q[2], q[0], q[2], q[3]]);
    }
    entity(
        id,
        stamp,
        SceneEntity {
            triangles: vec![TriangleListPrimitive {
                points,
                color,
                indices,
                ..Default::default()
            }],
            ..Default::default()
        },
    )
}

/// The fitted hand's skin (the Catmull–Clark surface at `level`) as triangles.
pub fn hand_surface(
    model: &HandModel,
    m: &HandPoseMsg,
    level: usize,
    stamp: Timestamp,
) -> SceneUpdate {
    let posed = model.pose(&HandPose { dof: m.dof }, level);
    let mesh = model.surface_mesh(&posed);
    let points = mesh
        .positions
        .iter()
        .map(|v| point([v.x, v.y, v.z]))
        .collect();
    let colour = if m.is_tracking() {
        rgba(0.95, 0.75, 0.6, 0.8)
    } else {
        rgba(0.9, 0.3, 0.3, 0.4)
    };
    triangles("hand", stamp, points, mesh.faces.iter().copied(), colour)
}

/// The clay's surface over its topology.
pub fn clay(_h: &ClaySurfaceHeader, v: &[Vertex], quads: &[Quad], stamp: Timestamp) -> SceneUpdate {
    let points = v
        .iter()
        .map(|p| point([p.x as f64, p.y as f64, p.z as f64]))
        .collect();
    let n = v.len() as u32;
    let valid = quads
        .iter()
        .map(|q| q.v)
        .filter(|q| q.iter().all(|&i| i < n));
    triangles("clay", stamp, points, valid, rgba(0.75, 0.55, 0.4, 1.0))
}

/// The volume clay's surface: every three vertices one triangle.
pub fn clay_triangles(_h: &ClaySurfaceHeader, v: &[Vertex], stamp: Timestamp) -> SceneUpdate {
    let points = v
        .iter()
        .map(|p| point([p.x as f64, p.y as f64, p.z as f64]))
        .collect();
    // No indices: Foxglove takes the points three by three.
    entity(
        "clay",
        stamp,
        SceneEntity {
            triangles: vec![TriangleListPrimitive {
                points,
                color: rgba(0.75, 0.55, 0.4, 1.0),
                ..Default::default()
            }],
            ..Default::default()
        },
    )
}

/// The wrist frame (rotation and translation) and each keypoint's position as frames under
/// `world`, named as the keypoints are.
pub fn frames(m: &HandPoseMsg, stamp: Timestamp) -> FrameTransforms {
    let r = &m.wrist_rotation;
    let q = quaternion([[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]]);
    let mut transforms = vec![FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: WORLD.into(),
        child_frame_id: "hand".into(),
        translation: Some(Vector3 {
            x: m.wrist_translation[0] * MM,
            y: m.wrist_translation[1] * MM,
            z: m.wrist_translation[2] * MM,
        }),
        rotation: Some(q),
    }];
    for (k, name) in m
        .keypoints
        .iter()
        .zip(handclay_geometry::hand::skeleton::KEYPOINT_NAMES)
    {
        transforms.push(FrameTransform {
            timestamp: Some(stamp),
            parent_frame_id: WORLD.into(),
            child_frame_id: name.into(),
            translation: Some(Vector3 {
                x: k[0] * MM,
                y: k[1] * MM,
                z: k[2] * MM,
            }),
            rotation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }),
        });
    }
    FrameTransforms { transforms }
}

/// A rotation matrix's unit quaternion (Shepperd's method: stable for every rotation).
fn quaternion(r: [[f64; 3]; 3]) -> Quaternion {
    let t = r[0][0] + r[1][1] + r[2][2];
    let (x, y, z, w);
    if t > 0.0 {
        let s = (t + 1.0).sqrt() * 2.0;
        w = 0.25 * s;
        x = (r[2][1] - r[1][2]) / s;
        y = (r[0][2] - r[2][0]) / s;
        z = (r[1][0] - r[0][1]) / s;
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        w = (r[2][1] - r[1][2]) / s;
        x = 0.25 * s;
        y = (r[0][1] + r[1][0]) / s;
        z = (r[0][2] + r[2][0]) / s;
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        w = (r[0][2] - r[2][0]) / s;
        x = (r[0][1] + r[1][0]) / s;
        y = 0.25 * s;
        z = (r[1][2] + r[2][1]) / s;
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        w = (r[1][0] - r[0][1]) / s;
        x = (r[0][2] + r[2][0]) / s;
        y = (r[1][2] + r[2][1]) / s;
        z = 0.25 * s;
    }
    let n = (x * x + y * y + z * z + w * w).sqrt();
    if n.is_finite() && n > 0.0 {
        Quaternion {
            x: x / n,
            y: y / n,
            z: z / n,
            w: w / n,
        }
    } else {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `/hand/joints`: the pose as JSON — all 31 DOF by name (degrees, mm), the state and which
/// fingers a camera saw. Non-finite values are written as null.
pub fn joints_json(m: &HandPoseMsg, stamp_ns: u64) -> serde_json::Value {
    let mut dof = serde_json::Map::new();
    for (name, v) in DOF_NAMES.iter().zip(m.dof) {
        dof.insert(name.to_string(), serde_json::json!(finite(v)));
    }
    let mut observed = serde_json::Map::new();
    for (c, name) in CHAINS.iter().enumerate() {
        observed.insert(name.to_string(), m.chain_observed(c).into());
    }
    serde_json::json!({
        "sequence": m.sequence,
        "stamp_ns": stamp_ns,
        "state": if m.is_tracking() {
            "tracking"
        } else if m.tracking_state == handclay_ipc_types::TrackingState::Following as u32 {
            // Followed, not trusted: the hand model does not fit this hand yet.
            "following"
        } else {
            "lost"
        },
        "lost_reason": lost_reason::name(m.lost_reason),
        "dof": dof,
        "observed": observed,
        "unexplained": finite(m.unexplained),
        "spurious": finite(m.spurious),
    })
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The JSON Schema of `/hand/joints`.
pub fn joints_schema() -> serde_json::Value {
    let mut dof = serde_json::Map::new();
    for name in DOF_NAMES {
        dof.insert(
            name.to_string(),
            serde_json::json!({"type": ["number", "null"]}),
        );
    }
    let mut observed = serde_json::Map::new();
    for name in CHAINS {
        observed.insert(name.to_string(), serde_json::json!({"type": "boolean"}));
    }
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "handclay.HandJoints",
        "type": "object",
        "properties": {
            "sequence": {"type": "integer"},
            "stamp_ns": {"type": "integer"},
            "state": {"type": "string", "enum": ["tracking", "following", "lost"]},
            "lost_reason": {"type": "string"},
            "dof": {"type": "object", "properties": dof},
            "observed": {"type": "object", "properties": observed},
            "unexplained": {"type": ["number", "null"]},
            "spurious": {"type": ["number", "null"]}
        },
        "required": ["sequence", "stamp_ns", "state", "dof", "observed"]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternions_of_rotations_are_unit_and_right() {
        let id = quaternion([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!((id.w - 1.0).abs() < 1e-12);
        // 180° about x: the branch without a positive trace.
        let q = quaternion([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
        assert!((q.x.abs() - 1.0).abs() < 1e-12, "{q:?}");
        // 90° about z.
        let q = quaternion([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.z - h).abs() < 1e-12 && (q.w - h).abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn joints_carry_every_dof_by_name_and_null_for_nan() {
        let mut m = HandPoseMsg::zeroed();
        m.dof[0] = f64::NAN;
        m.observed = 0b101;
        let j = joints_json(&m, 5);
        assert_eq!(j["dof"].as_object().unwrap().len(), 31);
        assert!(j["dof"][DOF_NAMES[0]].is_null());
        assert_eq!(j["observed"]["thumb"], true);
        assert_eq!(j["observed"]["index"], false);
        assert_eq!(j["state"], "lost");
        assert_eq!(bones().len(), 24);
    }
}
