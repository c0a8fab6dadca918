//! `handclay snapshot FILE.mcap --seq N --out FRAME.png`: one recorded frame in one picture —
//! each camera's image with the fitted skeleton drawn over it, the voxel model, and the fitted
//! hand with the clay — rendered here, no display needed. The octree is carved again from the
//! frame when it was not recorded, and the clay stepped through the recorded poses up to N.

use crate::preview::{centroid, draw_hand, draw_skeleton, view_camera};
use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_carve::Octree;
use handclay_clay::Workpiece;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::raster::{quads_to_triangles, ShadedView};
use handclay_geometry::Point;
use handclay_ipc_types::{HandPoseMsg, OctreeHeader};
use handclay_recorder::native;
use handclay_recorder::reader;
use handclay_recorder::topics;
use handclay_rig_node::config::RigConfig;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SnapshotArgs {
    /// A recording with frames and poses (`handclay record`'s default topics).
    pub file: PathBuf,
    /// The frame's sequence number (default: the last recorded pose).
    #[arg(long)]
    pub seq: Option<u64>,
    #[arg(long)]
    pub out: PathBuf,
    /// Use what is readable before the first bad record of a damaged file.
    #[arg(long)]
    pub salvage: bool,
}

const TRUSTED: [u8; 3] = [40, 200, 80];
const LOST: [u8; 3] = [230, 60, 60];

pub fn run(a: SnapshotArgs) -> Result<()> {
    let rec =
        reader::read_file(&a.file).with_context(|| format!("reading {}", a.file.display()))?;
    if let (Some(d), false) = (&rec.damage, a.salvage) {
        bail!(
            "{}: {d}; pass --salvage to use what is before it",
            a.file.display()
        );
    }
    let (cfg, _) = crate::replay::config_of(&rec)?;
    let cams = cfg.cameras()?;
    let poses: Vec<HandPoseMsg> = rec
        .topic(topics::POSE)
        .map(|m| native::read(&m.data, "recorded pose"))
        .collect::<Result<_, _>>()?;
    let (first, last) = match (poses.first(), poses.last()) {
        (Some(f), Some(l)) => (f.sequence, l.sequence),
        _ => bail!(
            "{}: no poses recorded (topic {})",
            a.file.display(),
            topics::POSE
        ),
    };
    let seq = a.seq.unwrap_or(last);
    let pose = poses
        .iter()
        .find(|p| p.sequence == seq)
        .with_context(|| format!("no pose {seq} in the recording (poses {first}…{last})"))?;
    let frame = rec
        .topic(topics::FRAMES)
        .find_map(|m| {
            native::frame_set(&m.data)
                .ok()
                .filter(|(h, _)| h.sequence == seq)
                .map(|_| m)
        })
        .with_context(|| {
            format!("frame set {seq} is not in the recording (record topic frames)")
        })?;
    let (fh, px) = native::frame_set(&frame.data)?;
    let n = fh.width as usize * fh.height as usize;
    let masks = crate::replay::masks_of(&fh, px, cams.len())?;
    let octree = match rec.topic(topics::OCTREE).find_map(|m| {
        native::split::<OctreeHeader>(&m.data, "octree")
            .ok()
            .filter(|(h, _)| h.sequence == seq)
            .map(|(h, l)| (h, l.to_vec()))
    }) {
        Some((h, bytes)) => Octree {
            origin: h.origin,
            side: h.side,
            level: h.level as u8,
            unknown_outside: h.flags & 1 != 0,
            leaves: bytes
                .chunks_exact(8)
                .map(|b| handclay_carve::Leaf {
                    x: u16::from_le_bytes([b[0], b[1]]),
                    y: u16::from_le_bytes([b[2], b[3]]),
                    z: u16::from_le_bytes([b[4], b[5]]),
                    level: b[6],
                    color: b[7],
                })
                .collect(),
        },
        None => {
            let mut carvers = crate::replay::rig_carvers(&cfg, &cams)?;
            let images: Vec<&[u8]> = px.chunks_exact(n).collect();
            let mut o = Octree::default();
            carvers.carve(&images, fh.missing_views, &mut o)?;
            o
        }
    };
    let (model, shapes) = crate::replay::recorded_hands(&rec, &cfg)?;
    let clay = if cfg.clay.enabled {
        Some(clay_at(&rec, &cfg, &model, &shapes, &poses, seq)?)
    } else {
        None
    };
    // The hand drawn as the pose was fitted (its shape version).
    let drawn = match crate::replay::shape_of(&shapes, pose.shape_version) {
        s if s == [0.0; 31] => model.clone(),
        s => model.with_spec(handclay_geometry::hand::shape::apply(
            &model.spec,
            &handclay_geometry::hand::shape::Shape(s),
        )),
    };
    let img = render(&drawn, &cams, &masks, pose, &octree, clay.as_ref());
    img.write_png(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{}: frame {seq} ({} cameras, {} voxels, pose {}{})",
        a.out.display(),
        cams.len(),
        octree.black_leaves(),
        if pose.is_tracking() {
            "trusted"
        } else {
            "lost"
        },
        if clay.is_some() { ", clay" } else { "" }
    );
    Ok(())
}

/// The clay after the recorded poses up to `seq`, stepped as the live clay stepped them (see
/// `clay_replay`).
fn clay_at(
    rec: &reader::Recording,
    cfg: &RigConfig,
    model: &HandModel,
    shapes: &[handclay_ipc_types::HandShapeMsg],
    poses: &[HandPoseMsg],
    seq: u64,
) -> Result<Workpiece> {
    let Some(mut c) = crate::clay_replay::ClayReplay::new(rec, cfg, model)? else {
        return Ok(cfg.new_clay()?.0);
    };
    for p in poses.iter().filter(|p| p.sequence <= seq) {
        c.pose(p, crate::replay::shape_of(shapes, p.shape_version), rec)?;
    }
    Ok(c.clay)
}

fn leaf_cubes(o: &Octree) -> (Vec<Point>, Vec<[u32; 3]>) {
    let (mut pts, mut quads) = (Vec::new(), Vec::new());
    for l in o.leaves.iter().filter(|l| l.is_black()) {
        let s = o.side / (1u64 << l.level) as f64;
        let c = [
            o.origin[0] + l.x as f64 * s,
            o.origin[1] + l.y as f64 * s,
            o.origin[2] + l.z as f64 * s,
        ];
        let b = pts.len() as u32;
        for k in 0..8u32 {
            pts.push(Point::new(
                c[0] + s * (k & 1) as f64,
                c[1] + s * ((k >> 1) & 1) as f64,
                c[2] + s * ((k >> 2) & 1) as f64,
            ));
        }
        for f in [
            [0, 1, 3, 2],
            [4, 6, 7, 5],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 5, 7, 3],
        ] {
            quads.push(f.map(|i| b + i));
        }
    }
    (pts, quads_to_triangles(&quads))
}

fn render(
    model: &HandModel,
    cams: &[handclay_geometry::camera::Camera],
    masks: &[Mask],
    pose: &HandPoseMsg,
    octree: &Octree,
    clay: Option<&Workpiece>,
) -> Rgb {
    let colour = if pose.is_tracking() { TRUSTED } else { LOST };
    let keypoints: Vec<Point> = pose
        .keypoints
        .iter()
        .map(|k| Point::new(k[0], k[1], k[2]))
        .collect();
    let mut tiles: Vec<Rgb> = masks
        .iter()
        .zip(cams)
        .map(|(m, cam)| {
            let mut t = Rgb::from_mask(m, [255, 255, 255], [30, 30, 40]);
            draw_skeleton(&mut t, cam, &keypoints, colour);
            t
        })
        .collect();
    let target = centroid(&keypoints);
    let view = view_camera(target, 35.0, 25.0, 420.0);
    // The voxel model (inner, BLACK leaves) with the skeleton.
    let mut v = ShadedView::new(&view, [245, 245, 245]);
    let (pts, tris) = leaf_cubes(octree);
    v.draw(&view, &pts, &tris, |_| [150, 150, 165]);
    draw_skeleton(&mut v.image, &view, &keypoints, colour);
    tiles.push(v.image);
    // The fitted hand and the clay.
    let mut h = ShadedView::new(&view, [245, 245, 245]);
    if pose.dof.iter().all(|d| d.is_finite()) {
        let posed = model.pose(&HandPose { dof: pose.dof }, 2);
        draw_hand(
            &mut h,
            &view,
            model,
            &posed,
            (!pose.is_tracking()).then_some(LOST),
        );
    }
    match clay {
        Some(Workpiece::Surface(c)) => {
            let mesh = c.mesh();
            h.draw(
                &view,
                &mesh.positions,
                &quads_to_triangles(&mesh.faces),
                |_| [200, 150, 110],
            );
        }
        Some(Workpiece::Volume(c)) => {
            let mesh = c.mesh();
            h.draw(&view, &mesh.positions, &mesh.triangles, |_| [200, 150, 110]);
        }
        None => {}
    }
    tiles.push(h.image);
    let per_row = if tiles.len() <= 6 { 3 } else { 4 };
    Rgb::tile(&tiles, per_row, 8, [90, 90, 90])
}
