//! The forearm cut at the wrist (thesis §3.5.3). Real silhouettes hold the forearm too, and the
//! hand model ends at the wrist: fitting the hand into hand + forearm drags the palm into the
//! arm. The thesis cuts the wrist off the voxels; the fit here works on the silhouettes, so the
//! cut is carried back into them: a pixel stays when its ray meets some part of the visual hull
//! on the hand's side of the wrist plane, and goes when all of the hull along it lies beyond.
//!
//! The plane comes from a pose ([`WristPlane::of_pose`]: the fitted or predicted hand's wrist,
//! exact up to the wrist's bend) or, with nothing known, from the hull alone
//! ([`coarse_plane`]: the thesis's rule generalised — one hand length back from the hull's end
//! away from where it leaves the images; a fist keeps some arm, which the pose-based cut of the
//! next pass removes). Nothing is cut when no silhouette reaches an image border: a forearm
//! that is seen must leave the image somewhere, so a hand wholly in view is left untouched.

use crate::arm::ArmTube;
use crate::octree::Octree;
use handclay_geometry::camera::Camera;
use handclay_geometry::forearm::proximal_end;
use handclay_geometry::hand::{HandModel, HandPose};
use handclay_geometry::image::Mask;
use handclay_geometry::Point;
use nalgebra::{Matrix3, Matrix3x4, SymmetricEigen, Vector3};

/// Where a cut at the hull's plane lies relative to the hand's proximal end it estimates (mm;
/// negative: into the palm). That plane is a guess (a curled hand keeps some arm): what it
/// keeps of the arm would have to be covered by the hand and drags the palm, what it takes of
/// the palm is only unknown (a hand point may still lie there).
pub const WRIST_MARGIN_MM: f64 = -12.0;

/// Where a cut at a pose's wrist lies from the hand's proximal end (mm): at it. With the
/// pose known, cutting into the palm (as at the hull's plane) leaves the palm's end unknown
/// and the fit slides along the arm: `handclay eval random --forearm 15 --count 6`, the second
/// pass at −12 → 0 mm: seed 20261215 5.26 → 3.57 mm median, a fresh seed 1797400001
/// 4.68 → 2.98; tracking the scripted motion with an arm (rig-node's forearm_tracking test)
/// 38 → 60 of 60 frames trusted, 3.1 → 0.97 mm.
pub const POSE_MARGIN_MM: f64 = 0.0;

/// The wrist plane; `normal` points into the forearm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WristPlane {
    pub point: Point,
    pub normal: Vector3<f64>,
}

impl WristPlane {
    /// The plane `margin_mm` behind the hand's proximal end, across the wrist frame's x axis.
    /// None for a pose with non-finite values.
    pub fn of_pose(model: &HandModel, pose: &HandPose, margin_mm: f64) -> Option<Self> {
        if !pose.dof.iter().all(|v| v.is_finite()) {
            return None;
        }
        let wrist = model.skeleton.pose(&pose.dof).wrist;
        let x = proximal_end(model) - margin_mm;
        Some(WristPlane {
            point: wrist.apply(&Point::new(x, 0.0, 0.0)),
            normal: -(wrist.r * Vector3::x()),
        })
    }

    /// Signed distance of `p` beyond the plane (> 0 on the forearm's side).
    pub fn beyond(&self, p: &Point) -> f64 {
        (p - self.point).dot(&self.normal)
    }
}

/// Whether the silhouette reaches the image's edge (a seen forearm always does).
pub fn touches_border(mask: &Mask) -> bool {
    let (w, h) = (mask.width as usize, mask.height as usize);
    if w == 0 || h == 0 || mask.data.len() != w * h {
        return false;
    }
    let row = |y: usize| &mask.data[y * w..(y + 1) * w];
    row(0).iter().any(|&v| v != 0)
        || row(h - 1).iter().any(|&v| v != 0)
        || (0..h).any(|y| mask.data[y * w] != 0 || mask.data[y * w + w - 1] != 0)
}

/// What a cut did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CutStats {
    /// Silhouette pixels removed / kept over all views.
    pub removed_px: usize,
    pub kept_px: usize,
}

/// A cell of the octree: minimum corner and side (mm), level.
#[derive(Clone, Copy)]
struct Cell {
    min: Point,
    side: f64,
    level: u8,
}

impl Cell {
    fn centre(&self) -> Point {
        self.min + Vector3::repeat(self.side / 2.0)
    }
}

fn leaf_cells(octree: &Octree) -> impl Iterator<Item = Cell> + '_ {
    let o = Point::from(octree.origin);
    octree.leaves.iter().map(move |l| {
        let side = octree.side / (1u64 << l.level) as f64;
        Cell {
            min: o + Vector3::new(l.x as f64, l.y as f64, l.z as f64) * side,
            side,
            level: l.level,
        }
    })
}

/// A camera's depth-scaled projection, computed once per cut (`Camera::project` derives it
/// on every call: a norm and a determinant, most of a cut's time over ~25k cells).
struct View {
    p: Matrix3x4<f64>,
    w: i64,
    h: i64,
}

impl View {
    fn of(cameras: &[Camera]) -> Vec<View> {
        cameras
            .iter()
            .map(|c| View {
                p: c.depth_p(),
                w: c.width as i64,
                h: c.height as i64,
            })
            .collect()
    }

    fn project(&self, x: &Point) -> Option<(f64, f64)> {
        let h = self.p * x.push(1.0);
        (h.z > 1e-9).then(|| (h.x / h.z, h.y / h.z))
    }
}

/// Marks the pixel rectangle bounding `cell`'s projection in every view.
fn splat(cell: &Cell, views: &[View], keep: &mut [Vec<u8>]) {
    for (view, k) in views.iter().zip(keep.iter_mut()) {
        let (w, h) = (view.w, view.h);
        // The corners' images: P·min plus multiples of P's first three columns (a corner is
        // linear in the cell's side), one division pair each.
        let base = view.p * cell.min.push(1.0);
        let cols: [Vector3<f64>; 3] =
            std::array::from_fn(|a| view.p.fixed_view::<3, 1>(0, a) * cell.side);
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for c in 0..8 {
            let mut q = base;
            for (a, col) in cols.iter().enumerate() {
                if c & (1 << a) != 0 {
                    q += col;
                }
            }
            if q.z <= 1e-9 {
                // Behind the camera: the whole view rather than a guess.
                (x0, y0, x1, y1) = (0.0, 0.0, w as f64, h as f64);
                break;
            }
            let (u, v) = (q.x / q.z, q.y / q.z);
            (x0, y0, x1, y1) = (x0.min(u), y0.min(v), x1.max(u), y1.max(v));
        }
        // Truncation, not floor/ceil (library calls here): clamped at 0 it is floor, and one
        // more than it covers ceil.
        let (i0, j0) = ((x0 as i64).max(0), (y0 as i64).max(0));
        let (i1, j1) = ((x1 as i64 + 1).min(w - 1), (y1 as i64 + 1).min(h - 1));
        if i0 > i1 {
            continue;
        }
        for j in j0..=j1 {
            let row = &mut k[(j * w + i0) as usize..=(j * w + i1) as usize];
            // Most rectangles are a few pixels wide: a loop beats a memset call.
            if row.len() <= 16 {
                for b in row.iter_mut() {
                    *b = 1;
                }
            } else {
                row.fill(1);
            }
        }
    }
}

/// Splats the part of `cell` on the hand's side into `keep` and the part beyond into `arm`;
/// cells near or across the plane are split down to the finest level so the cut is sharp
/// where it matters.
fn split_cell(
    cell: Cell,
    finest: u8,
    plane: &WristPlane,
    views: &[View],
    keep: &mut [Vec<u8>],
    arm: &mut [Vec<u8>],
) {
    // The corners' distances are linear in the corner: their extremes take each axis's
    // negative or positive part of the normal.
    let b0 = plane.beyond(&cell.min);
    let n = plane.normal * cell.side;
    let lo = b0 + n.iter().map(|v| v.min(0.0)).sum::<f64>();
    let hi = b0 + n.iter().map(|v| v.max(0.0)).sum::<f64>();
    let near = hi > -cell.side * 1.8 && lo < cell.side * 1.8;
    if cell.level >= finest || !near {
        if lo <= 0.0 {
            splat(&cell, views, keep);
        }
        if hi > 0.0 {
            splat(&cell, views, arm);
        }
        return;
    }
    let half = cell.side / 2.0;
    for k in 0..8 {
        let offset = Vector3::new(
            if k & 1 != 0 { half } else { 0.0 },
            if k & 2 != 0 { half } else { 0.0 },
            if k & 4 != 0 { half } else { 0.0 },
        );
        let child = Cell {
            min: cell.min + offset,
            side: half,
            level: cell.level + 1,
        };
        split_cell(child, finest, plane, views, keep, arm);
    }
}

/// The silhouettes cut at a wrist plane.
#[derive(Clone, Debug)]
pub struct Cut {
    /// What to carve the hand from: with the arm's tube, the whole views (the hull of hand and
    /// arm serves the search as well as a cut one: `eval random --arm-known` carves them);
    /// otherwise the pixels whose rays meet the hull on the hand's side.
    pub kept: Vec<Mask>,
    /// Surely hand: what a fit must explain. The rest of the silhouette is unknown (arm, or
    /// hand seen over the arm): the tube's pixels, or with no tube the pixels whose rays also
    /// meet the hull beyond the plane.
    pub known: Vec<Mask>,
    pub stats: CutStats,
    /// The arm's tube, when one was fitted (crate::arm).
    pub tube: Option<ArmTube>,
}

/// Which silhouette pixels a cut takes for (possibly) arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArmPixels {
    /// Those whose rays meet the hull beyond the plane (and, meeting it only there, removed).
    /// Tracking's: at a good pose's wrist it keeps the palm's end known to the pixel
    /// (rig-node's forearm_tracking test: thesis4 bent 12° 0.91 mm median, 60 of 60 trusted;
    /// with the tube 1.17 mm, 58).
    Hull,
    /// Those of the arm's tube fitted to the views (crate::arm), falling back to `Hull` when
    /// none fits. The search's: from scratch the hull's phantom volume hides the fingers it
    /// must find (`eval random --forearm-deg -30..30 --count 6 --seed 7004`: 2.44 → 1.81 mm
    /// median, p90 20.2 → 10.4, 13 → 8 of 24 flagged).
    Tube,
}

/// Cuts `masks` (one per camera, those `octree` was carved from) at `plane`, the arm's
/// pixels those of the hull beyond it ([`ArmPixels::Hull`]).
pub fn cut(octree: &Octree, cameras: &[Camera], plane: &WristPlane, masks: &[Mask]) -> Cut {
    cut_with(octree, cameras, plane, masks, ArmPixels::Hull)
}

/// As [`cut`], the arm's pixels taken as `how` says.
pub fn cut_with(
    octree: &Octree,
    cameras: &[Camera],
    plane: &WristPlane,
    masks: &[Mask],
    how: ArmPixels,
) -> Cut {
    if how == ArmPixels::Tube && masks.len() == cameras.len() {
        if let Some(tube) = ArmTube::fit(octree, plane, cameras, masks) {
            return cut_at_tube(tube, cameras, masks);
        }
    }
    cut_at_hull(octree, cameras, plane, masks)
}

/// The silhouettes' pixels outside the tube are surely hand; nothing is removed.
fn cut_at_tube(tube: ArmTube, cameras: &[Camera], masks: &[Mask]) -> Cut {
    let mut known = masks.to_vec();
    let mut stats = CutStats::default();
    for (k, arm) in known.iter_mut().zip(tube.pixels(cameras)) {
        let Some((_, y0, _, y1)) = k.bounds() else {
            continue;
        };
        if k.data.len() != arm.data.len() {
            continue;
        }
        // Only the silhouette's rows hold pixels to judge.
        let rows = y0 as usize * k.width as usize..(y1 as usize + 1) * k.width as usize;
        for (p, &a) in k.data[rows.clone()].iter_mut().zip(&arm.data[rows]) {
            if *p != 0 {
                stats.kept_px += 1;
                if a != 0 {
                    *p = 0;
                }
            }
        }
    }
    Cut {
        kept: masks.to_vec(),
        known,
        stats,
        tube: Some(tube),
    }
}

/// The cut by the hull's projection: pixels whose rays meet the hull only beyond `plane` go,
/// those that meet it on both sides are unknown.
fn cut_at_hull(octree: &Octree, cameras: &[Camera], plane: &WristPlane, masks: &[Mask]) -> Cut {
    let blank = || -> Vec<Vec<u8>> {
        cameras
            .iter()
            .map(|c| vec![0u8; (c.width * c.height) as usize])
            .collect()
    };
    let (mut keep, mut arm) = (blank(), blank());
    let views = View::of(cameras);
    // Only the hull's surface decides which side a ray meets: a ray through an inner (BLACK)
    // leaf entered the hull through a GRAY one, or through the carving cube's face, or crossed
    // the plane near it (cells there are always split and splatted). Skipping the rest leaves
    // the cut's pixels as they were and its work at about a third.
    let n = (1u32 << octree.level) as f64;
    let o = Point::from(octree.origin);
    for (cell, leaf) in leaf_cells(octree).zip(&octree.leaves) {
        if leaf.is_black() {
            let b0 = plane.beyond(&cell.min);
            let nn = plane.normal * cell.side;
            let lo = b0 + nn.iter().map(|v| v.min(0.0)).sum::<f64>();
            let hi = b0 + nn.iter().map(|v| v.max(0.0)).sum::<f64>();
            let near = hi > -cell.side * 1.8 && lo < cell.side * 1.8;
            let f = |k: usize| (cell.min[k] - o[k]) / octree.side * n;
            let at_face = (0..3).any(|k| {
                let a = f(k);
                a < 0.5 || a + cell.side / octree.side * n > n - 0.5
            });
            if !near && !at_face {
                continue;
            }
        }
        split_cell(cell, octree.level, plane, &views, &mut keep, &mut arm);
    }
    let mut out = Cut {
        kept: masks.to_vec(),
        known: masks.to_vec(),
        stats: CutStats::default(),
        tube: None,
    };
    for v in 0..masks.len().min(cameras.len()) {
        let (kept, known) = (&mut out.kept[v], &mut out.known[v]);
        if kept.data.len() != keep[v].len() {
            continue;
        }
        // Only the silhouette's rows hold pixels to judge.
        let Some((_, y0, _, y1)) = kept.bounds() else {
            continue;
        };
        let w = kept.width as usize;
        for i in y0 as usize * w..(y1 as usize + 1) * w {
            if kept.data[i] == 0 {
                continue;
            }
            if keep[v][i] == 0 {
                kept.data[i] = 0;
                out.stats.removed_px += 1;
            } else {
                out.stats.kept_px += 1;
            }
            if keep[v][i] == 0 || arm[v][i] != 0 {
                known.data[i] = 0;
            }
        }
    }
    out
}

/// Removes from `masks` the pixels whose rays meet the hull only beyond `plane` ([`Cut::kept`]).
pub fn cut_masks(
    octree: &Octree,
    cameras: &[Camera],
    plane: &WristPlane,
    masks: &mut [Mask],
) -> CutStats {
    let c = cut(octree, cameras, plane, masks);
    for (m, k) in masks.iter_mut().zip(c.kept) {
        *m = k;
    }
    c.stats
}

/// A first wrist plane from the hull alone, for a fit with no pose known; None when no
/// silhouette reaches an image border (no forearm seen) or the hull is empty.
///
/// The hull's long axis runs along hand and arm; the arm is the end whose cells project onto
/// an image edge where a silhouette leaves the image. The plane is `hand_length_mm` back from
/// the hull's other end along that axis.
pub fn coarse_plane(
    octree: &Octree,
    cameras: &[Camera],
    masks: &[Mask],
    hand_length_mm: f64,
) -> Option<WristPlane> {
    let edges: Vec<bool> = masks.iter().map(touches_border).collect();
    if !edges.iter().any(|&e| e) {
        return None;
    }
    let cells: Vec<Cell> = leaf_cells(octree).collect();
    let views = View::of(cameras);
    let mass = |c: &Cell| c.side.powi(3);
    let total: f64 = cells.iter().map(mass).sum();
    if cells.is_empty() || total <= 0.0 {
        return None;
    }
    let centroid = cells
        .iter()
        .fold(Vector3::zeros(), |s, c| s + c.centre() * mass(c))
        / total;
    let cov = cells.iter().fold(Matrix3::zeros(), |s, c| {
        let d = c.centre() - centroid;
        s + d * d.transpose() * mass(c)
    }) / total;
    let eig = SymmetricEigen::new(cov);
    let (imax, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
    let axis: Vector3<f64> = eig.eigenvectors.column(imax).into_owned();
    // Cells that project onto an edge pixel of a silhouette that leaves its image.
    let (mut exit, mut exit_mass) = (Vector3::zeros(), 0.0);
    for c in &cells {
        let at_edge = views.iter().zip(masks).zip(&edges).any(|((view, m), &e)| {
            e && view.project(&c.centre()).is_some_and(|(u, v)| {
                let r = c.side;
                let (w, h) = (view.w as f64, view.h as f64);
                let near_edge = u < 2.0 + r || v < 2.0 + r || u > w - 2.0 - r || v > h - 2.0 - r;
                near_edge && m.data.get(pixel(u, v, m)).is_some_and(|&p| p != 0)
            })
        });
        if at_edge {
            exit += c.centre() * mass(c);
            exit_mass += mass(c);
        }
    }
    if exit_mass <= 0.0 {
        return None;
    }
    let exit = exit / exit_mass;
    // From the arm towards the hand.
    let towards_hand = if (centroid - exit).dot(&axis) >= 0.0 {
        axis
    } else {
        -axis
    };
    let far = cells
        .iter()
        .map(|c| (c.centre() - centroid).dot(&towards_hand) + c.side * 0.87)
        .fold(f64::MIN, f64::max);
    Some(WristPlane {
        point: Point::from(centroid + towards_hand * (far - hand_length_mm)),
        normal: -towards_hand,
    })
}

/// Less hull than this beyond [`ARM_PROBE_MM`] past the wrist is no arm (mm³). A seen
/// forearm's 58 × 30 mm section is ~14 000 mm³ a centimetre; round a hand alone the hull
/// ends within a few millimetres of the wrist (≤ 2 000 mm³ beyond it, poly8's motion; with an
/// arm ≥ 68 000).
pub const ARM_MIN_MM3: f64 = 8000.0;
/// Where the arm test looks: this far past the wrist (mm).
pub const ARM_PROBE_MM: f64 = 20.0;

/// A seen forearm: where to cut it and what showed it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeenArm {
    pub plane: WristPlane,
    /// Hull beyond the probe past the plane (mm³), ≥ [`ARM_MIN_MM3`].
    pub beyond_mm3: f64,
    /// The plane is a pose's (else the hull's guess).
    pub from_pose: bool,
}

/// Whether `masks` may show an arm at all: some silhouette leaves its image, and none fills
/// its image (an inverted mask, a lamp: the fit judges that `whole_view`).
pub fn may_show_arm(cameras: &[Camera], masks: &[Mask]) -> bool {
    masks.len() == cameras.len()
        && masks.iter().any(touches_border)
        && !masks
            .iter()
            .any(|m| !m.data.is_empty() && m.data.iter().all(|&v| v != 0))
}

/// Whether `masks` (carved as `octree`, the whole views) show a forearm, and where to cut it:
/// at `pose_plane` (a pose's wrist, [`WristPlane::of_pose`] at [`POSE_MARGIN_MM`]), or with
/// none at the hull's guess. The one test the offline fit, the
/// evaluation and the rig's carve stage all make.
///
/// A seen arm leaves some image; but a hand partly out of a view reaches the border too. An
/// arm goes on beyond the wrist, a hand alone ends there: with next to no hull a little way
/// past the plane there is no arm, and nothing is cut (cutting a hand that crosses a border
/// at a guessed wrist cost 0.3 → 4.1 mm median on `eval random --partial`, poly12 L9). A view
/// that is silhouette edge to edge (an inverted mask, a lamp) is no arm either: the fit judges
/// it `whole_view`, which a cut's unknown pixels would hide.
pub fn seen_arm(
    octree: &Octree,
    cameras: &[Camera],
    masks: &[Mask],
    model: &HandModel,
    pose_plane: Option<WristPlane>,
) -> Option<SeenArm> {
    if !may_show_arm(cameras, masks) {
        return None;
    }
    let from_pose = pose_plane;
    // How far the plane lies into the palm (the hull's plane is a guess, deeper in).
    let margin = if from_pose.is_some() {
        POSE_MARGIN_MM
    } else {
        WRIST_MARGIN_MM
    };
    let plane = match from_pose {
        Some(p) => p,
        None => coarse_plane(octree, cameras, masks, hand_length(model) + WRIST_MARGIN_MM)?,
    };
    let probe = WristPlane {
        point: plane.point + plane.normal * (ARM_PROBE_MM - margin),
        normal: plane.normal,
    };
    let beyond_mm3 = volume_beyond(octree, &probe);
    (beyond_mm3 >= ARM_MIN_MM3).then_some(SeenArm {
        plane,
        beyond_mm3,
        from_pose: from_pose.is_some(),
    })
}

/// Volume of `octree`'s leaves whose centres lie beyond `plane` (mm³): what a cut there would
/// take off.
pub fn volume_beyond(octree: &Octree, plane: &WristPlane) -> f64 {
    leaf_cells(octree)
        .filter(|c| plane.beyond(&c.centre()) > 0.0)
        .map(|c| c.side.powi(3))
        .sum()
}

fn pixel(u: f64, v: f64, m: &Mask) -> usize {
    let (i, j) = (
        (u.max(0.0) as usize).min(m.width as usize - 1),
        (v.max(0.0) as usize).min(m.height as usize - 1),
    );
    j * m.width as usize + i
}

/// The hand's length along its wrist frame's x axis: fingertips of the open hand to the wrist
/// cut (mm).
pub fn hand_length(model: &HandModel) -> f64 {
    let mut flat = model.flat_pose();
    flat.dof[25..].fill(0.0);
    let far = model
        .pose(&flat, 1)
        .surface
        .iter()
        .map(|p| p.x)
        .fold(f64::MIN, f64::max);
    far - proximal_end(model)
}
