//! The forearm cut at the wrist (thesis §3.5.3). Real silhouettes hold the forearm too, and the
//! hand model ends at the wrist: fitting the hand into hand + forearm drags the palm into the
//! arm. The thesis cuts the wrist off the voxels ([`Cut::clipped`]: the hull on the hand's side
//! of the wrist plane); the fit also works on the silhouettes, so the cut is carried back into
//! them: a pixel is surely hand when its ray meets the hull on the hand's side and nowhere
//! beyond, the rest of the silhouette is unknown.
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
    /// Silhouette pixels the cut left unknown (the arm's, and those whose rays meet no hull
    /// on the hand's side), over all views.
    pub unknown_px: usize,
}

/// A cell of the octree: minimum corner and side (mm).
#[derive(Clone, Copy)]
struct Cell {
    min: Point,
    side: f64,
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

/// The pixel rectangle bounding the projection of `cell` in `view`: (x0, y0, x1, y1)
/// inclusive, clamped to the image; None when it misses the image.
///
/// From the centre's image and the projection's derivative there, exactly: with h = P·c and
/// t = P₃·d / h_z for an offset d from the centre, u(c + d) = u + J·d / (1 + t), so the cell
/// lies within u ± Σₐ|Jₐ|·s/2 / (1 − τ), τ the largest |t|. One division a cell and view
/// instead of eight corners' sixteen (drawing was most of a cut's time).
fn rect(cell: &Cell, view: &View) -> Option<[usize; 4]> {
    let (w, h) = (view.w, view.h);
    let p = &view.p;
    let r = cell.side / 2.0;
    let c = cell.min + Vector3::repeat(r);
    let hc: [f64; 3] =
        std::array::from_fn(|i| p[(i, 0)] * c.x + p[(i, 1)] * c.y + p[(i, 2)] * c.z + p[(i, 3)]);
    let tau_z = r * (p[(2, 0)].abs() + p[(2, 1)].abs() + p[(2, 2)].abs());
    let (x0, y0, x1, y1) = if hc[2] - tau_z <= 1e-9 {
        // Behind the camera, or across its plane: the whole view rather than a guess.
        (0.0, 0.0, w as f64, h as f64)
    } else {
        let inv = 1.0 / hc[2];
        let (u, v) = (hc[0] * inv, hc[1] * inv);
        let (mut eu, mut ev) = (0.0, 0.0);
        for a in 0..3 {
            eu += (p[(0, a)] - u * p[(2, a)]).abs();
            ev += (p[(1, a)] - v * p[(2, a)]).abs();
        }
        let k = r * inv / (1.0 - tau_z * inv);
        (u - eu * k, v - ev * k, u + eu * k, v + ev * k)
    };
    // Truncation, not floor/ceil (library calls here): clamped at 0 it is floor, and one
    // more than it covers ceil.
    let (i0, j0) = ((x0 as i64).max(0), (y0 as i64).max(0));
    let (i1, j1) = ((x1 as i64 + 1).min(w - 1), (y1 as i64 + 1).min(h - 1));
    (i0 <= i1 && j0 <= j1).then_some([i0 as usize, j0 as usize, i1 as usize, j1 as usize])
}

/// One view's drawn pixels over their bounding box (a view's own image size when whole).
struct DrawnRegion {
    x0: usize,
    y0: usize,
    w: usize,
    px: Vec<u8>,
}

impl DrawnRegion {
    /// Sets `value` into the pixels of `img` (`w` × `h`) that the region holds.
    fn paint(&self, img: &mut [u8], w: usize, h: usize, value: u8) {
        if self.w == 0 || self.x0 + self.w > w || self.y0 + self.px.len() / self.w > h {
            return;
        }
        for (j, src) in self.px.chunks_exact(self.w).enumerate() {
            let row = &mut img[(self.y0 + j) * w + self.x0..][..self.w];
            // Branch-free: it vectorises.
            for (p, &m) in row.iter_mut().zip(src) {
                let on = (m != 0) as u8 * 0xff;
                *p = (*p & !on) | (value & on);
            }
        }
    }

    /// Clears the pixels of `img` (`w` × `h`) that the region does not hold.
    fn keep_only(&self, img: &mut [u8], w: usize, h: usize) {
        let Some(rows) = self.px.len().checked_div(self.w) else {
            img.fill(0);
            return;
        };
        if self.x0 + self.w > w || self.y0 + rows > h {
            img.fill(0);
            return;
        }
        img[..self.y0 * w].fill(0);
        img[(self.y0 + rows) * w..].fill(0);
        for (j, src) in self.px.chunks_exact(self.w).enumerate() {
            let row = &mut img[(self.y0 + j) * w..][..w];
            row[..self.x0].fill(0);
            row[self.x0 + self.w..].fill(0);
            // Branch-free: it vectorises.
            for (p, &m) in row[self.x0..self.x0 + self.w].iter_mut().zip(src) {
                *p &= (m != 0) as u8 * 0xff;
            }
        }
    }

    fn whole(m: Mask) -> Self {
        DrawnRegion {
            x0: 0,
            y0: 0,
            w: m.width as usize,
            px: m.data,
        }
    }

    /// The union of `rects`, over their bounding box: a box the arm's size, not the view's,
    /// is cleared and filled.
    fn of_rects(rects: &[[usize; 4]]) -> Self {
        let Some(b) = rects.iter().copied().reduce(|a, r| {
            [
                a[0].min(r[0]),
                a[1].min(r[1]),
                a[2].max(r[2]),
                a[3].max(r[3]),
            ]
        }) else {
            return DrawnRegion {
                x0: 0,
                y0: 0,
                w: 0,
                px: Vec::new(),
            };
        };
        let w = b[2] - b[0] + 1;
        let mut px = vec![0u8; w * (b[3] - b[1] + 1)];
        for r in rects {
            for j in r[1]..=r[3] {
                let at = (j - b[1]) * w + r[0] - b[0];
                let row = &mut px[at..=at + r[2] - r[0]];
                // Most rectangles are a few pixels wide: a loop beats a memset call.
                if row.len() <= 16 {
                    for v in row.iter_mut() {
                        *v = 1;
                    }
                } else {
                    row.fill(1);
                }
            }
        }
        DrawnRegion {
            x0: b[0],
            y0: b[1],
            w,
            px,
        }
    }
}

/// The silhouettes cut at a wrist plane.
#[derive(Clone, Debug)]
pub struct Cut {
    /// The hull to fit the hand in: the whole views' hull clipped at the plane; None with the
    /// arm's tube, where the whole views' hull serves the search as well as a cut one (`eval
    /// random --arm-known` carves them).
    pub clipped: Option<Octree>,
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
    /// Those whose rays meet the hull beyond the plane; the hand is fitted in the hull on the
    /// plane's near side.
    /// Tracking's: at a good pose's wrist it keeps the palm's end known to the pixel
    /// (rig-node's forearm_tracking test: thesis4 bent 12° 0.81 mm median, 58 of 60 trusted;
    /// the tube, beside the hull's cut as it was, 1.17 mm, 58, against 0.91 mm, 60).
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

/// The silhouettes' pixels outside the tube are surely hand.
fn cut_at_tube(tube: ArmTube, cameras: &[Camera], masks: &[Mask]) -> Cut {
    let arm: Vec<DrawnRegion> = tube
        .pixels(cameras)
        .into_iter()
        .map(DrawnRegion::whole)
        .collect();
    let (known, stats) = known_of(masks, None, &arm);
    Cut {
        clipped: None,
        known,
        stats,
        tube: Some(tube),
    }
}

/// `masks`' pixels inside `near` (all when None) and outside `beyond` (one region per view,
/// inside the view's image), and how many of the silhouettes' pixels that leaves unknown.
fn known_of(
    masks: &[Mask],
    near: Option<&[DrawnRegion]>,
    beyond: &[DrawnRegion],
) -> (Vec<Mask>, CutStats) {
    let mut known = masks.to_vec();
    let mut stats = CutStats::default();
    for (v, k) in known.iter_mut().enumerate() {
        let (w, h) = (k.width as usize, k.height as usize);
        if k.data.len() != w * h {
            continue;
        }
        let before = count_set(&k.data);
        if let Some(near) = near.and_then(|n| n.get(v)) {
            near.keep_only(&mut k.data, w, h);
        }
        if let Some(b) = beyond.get(v) {
            b.paint(&mut k.data, w, h, 0);
        }
        stats.unknown_px += before - count_set(&k.data);
    }
    (known, stats)
}

/// Non-zero bytes of `px`: byte-wide sums over runs short enough not to overflow (they
/// vectorise 16 to a lane; u32 sums went 4 to a lane and were most of a cut's pixel work).
fn count_set(px: &[u8]) -> usize {
    px.chunks(255)
        .map(|c| c.iter().fold(0u8, |a, &v| a.wrapping_add((v != 0) as u8)) as usize)
        .sum()
}

/// How far past the plane the hull beyond it (the arm) is drawn one, two and three levels
/// coarser than the finest (mm): its pixels need be sharp only where the palm ends. Drawing
/// both sides' every surface cell at the finest level took 8.7 ms a cut, this 4.5 (`cargo run
/// --release -p handclay-carve --example cut_timing`); at the true wrist the hand away from the
/// arm taken for arm stays p90 5.25 % per view (`cargo test --release -p handclay-carve --test
/// forearm the_arms -- --nocapture`; arm steps from 15 mm took 8.3 %).
///
/// The hand's side stays at the finest level: where a ray meets no hull (the arm past the
/// carving cube's face or another view's image border, seen behind the fingers) a coarser
/// parent would cover it and leave arm "surely hand" — with parents past 50 mm from the plane
/// rig-node's forearm_tracking test, thesis4 bent −20°, trusted 6 of 60 frames against 35.
pub const ARM_COARSER_PAST_MM: [f64; 3] = [25.0, 50.0, 100.0];

/// The cut by the hull's projection: the hull beyond `plane` drawn into each view is the arm's
/// (unknown to the fit), the rest of the silhouettes surely hand; the hull to fit the hand in
/// is the whole views' hull clipped at the plane (carving again from the views without the
/// arm's pixels would add back the arm behind any hand pixel).
fn cut_at_hull(octree: &Octree, cameras: &[Camera], plane: &WristPlane, masks: &[Mask]) -> Cut {
    let views = View::of(cameras);
    let (near, beyond, clipped) = sides_of_hull(octree, &views, plane);
    let (known, stats) = known_of(masks, Some(&near), &beyond);
    Cut {
        clipped: Some(clipped),
        known,
        stats,
        tube: None,
    }
}

/// Each view's pixels whose rays meet the hull on the plane's near side, and beyond it. A ray
/// through the hull's part on one side enters or leaves it through the hull's surface on that
/// side (the plane alone cannot hold both ends): the surface's (GRAY) leaves, and the inner
/// ones on the carving cube's face (the hull leaves the cube there), are all that is drawn;
/// those beyond and further from the plane as their coarser parents ([`ARM_COARSER_PAST_MM`]).
fn sides_of_hull(
    octree: &Octree,
    views: &[View],
    plane: &WristPlane,
) -> (Vec<DrawnRegion>, Vec<DrawnRegion>, Octree) {
    let (p, nrm) = (plane.point, plane.normal);
    let mut clipped = Octree {
        leaves: Vec::with_capacity(octree.leaves.len()),
        ..octree.clone_empty()
    };
    let o = Point::from(octree.origin);
    // Per side: the finest cells drawn as they are, the coarser parents to draw.
    let mut fine: [Vec<Cell>; 2] = [Vec::new(), Vec::new()];
    let mut coarse: [Vec<(u8, u16, u16, u16)>; 2] = [Vec::new(), Vec::new()];
    for leaf in &octree.leaves {
        // The hull on the near side, in the same pass (Octree::clipped).
        octree.clip_leaf(
            *leaf,
            &[p.x, p.y, p.z],
            &[nrm.x, nrm.y, nrm.z],
            &mut clipped.leaves,
        );
        if leaf.is_black() {
            let last = (1u32 << leaf.level) - 1;
            let at_face = [leaf.x, leaf.y, leaf.z]
                .iter()
                .any(|&c| c == 0 || c as u32 == last);
            if !at_face {
                continue;
            }
        }
        let side = octree.side / (1u64 << leaf.level) as f64;
        let cell = Cell {
            min: o + Vector3::new(leaf.x as f64, leaf.y as f64, leaf.z as f64) * side,
            side,
        };
        let b0 = plane.beyond(&cell.min);
        let nn = plane.normal * cell.side;
        let lo = b0 + nn.iter().map(|v| v.min(0.0)).sum::<f64>();
        let hi = b0 + nn.iter().map(|v| v.max(0.0)).sum::<f64>();
        // Side 0 near (its distance from the plane −hi), side 1 beyond (lo).
        for (side, on, away) in [(0, lo <= 0.0, -hi), (1, hi > 0.0, lo)] {
            if !on {
                continue;
            }
            // Only the arm's side is drawn coarser (the hand's: ARM_COARSER_PAST_MM's doc).
            let up = if side == 1 {
                ARM_COARSER_PAST_MM.iter().filter(|&&d| away > d).count() as u8
            } else {
                0
            };
            let up = up.min(leaf.level);
            if up == 0 {
                fine[side].push(cell);
            } else {
                coarse[side].push((leaf.level - up, leaf.x >> up, leaf.y >> up, leaf.z >> up));
            }
        }
    }
    let mut regions = [0, 1].map(|side| {
        let c = &mut coarse[side];
        // Leaves are in depth-first order: a parent's are together, so its repeats are
        // neighbours (a few, where the distance steps split a parent, are drawn twice).
        c.dedup();
        let cells = fine[side]
            .iter()
            .copied()
            .chain(c.iter().map(|&(level, x, y, z)| {
                let side = octree.side / (1u64 << level) as f64;
                Cell {
                    min: o + Vector3::new(x as f64, y as f64, z as f64) * side,
                    side,
                }
            }));
        let n = fine[side].len() + c.len();
        let mut rects: Vec<Vec<[usize; 4]>> = vec![Vec::with_capacity(n); views.len()];
        for cell in cells {
            for (view, r) in views.iter().zip(rects.iter_mut()) {
                r.extend(rect(&cell, view));
            }
        }
        rects
            .iter()
            .map(|r| DrawnRegion::of_rects(r))
            .collect::<Vec<_>>()
    });
    let beyond = std::mem::take(&mut regions[1]);
    let near = std::mem::take(&mut regions[0]);
    (near, beyond, clipped)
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
