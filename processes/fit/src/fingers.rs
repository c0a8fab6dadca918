//! The fingers given a palm: a discrete search that LM cannot do.
//!
//! Local fitting settles where it starts; from the open hand a finger often ends in a
//! neighbour's silhouette, or curled into the palm's, and moving one finger at a time cannot
//! swap two. Here each chain's main angles are enumerated on a grid with the palm held; a
//! configuration is admissible when its bones' capsules project inside every silhouette, and
//! each admissible one is summarised by the set of silhouette samples it explains (a bitset
//! over a 4-pixel grid of every view). The combination of one configuration per chain that
//! explains the most samples, with no two fingers through each other, wins — an exhaustive
//! search over a few candidates per chain, cheap because it only ORs bitsets.

use crate::context::{FitContext, Points};
use crate::samples::{convex_hull, cover_capsule, cover_convex, Bits};
use crate::silhouette::Silhouettes;
use handclay_geometry::hand::skeleton::{wrist_frame, Frame, Skeleton};
use handclay_geometry::hand::skeleton::{FINGER_LINK_FRAMES, THUMB_LINK_FRAMES};
use handclay_geometry::hand::volume::closest_between_segments;
use handclay_geometry::hand::volume::link_chain;
use handclay_geometry::hand::{finger_dof, HandPose};
use handclay_geometry::sparse::Csr;
use handclay_geometry::Point;
use nalgebra::Vector2;

/// One chain's configuration on the grid.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// (DOF, value) of the angles set.
    pub angles: Vec<(usize, f64)>,
    /// Mean excess (pixels) of its skin points outside the silhouettes.
    pub outside: f64,
    pub bits: Bits,
    /// Samples explained that the palm does not.
    pub gain: u32,
    /// Bones as (from, to, core radius) for collision tests.
    pub bones: Vec<(Point, Point, f64)>,
}

/// The grid of each chain: (DOF, values); `coarse` is a third of the points, for ranking
/// many wrist hypotheses.
pub fn chain_grid(chain: usize, coarse: bool) -> Vec<(usize, Vec<f64>)> {
    if coarse {
        return if chain == 0 {
            vec![
                (0, vec![0.0, 40.0]),
                (1, vec![-10.0, 30.0]),
                (3, vec![0.0, 50.0]),
                (4, vec![0.0, 60.0]),
            ]
        } else {
            let f = chain - 1;
            vec![
                (finger_dof(f, 1), vec![-12.0, 0.0, 12.0]),
                (finger_dof(f, 2), vec![0.0, 35.0, 70.0]),
                (finger_dof(f, 3), vec![0.0, 50.0, 100.0]),
            ]
        };
    }
    if chain == 0 {
        vec![
            (0, vec![-10.0, 10.0, 30.0, 50.0]),
            (1, vec![-15.0, 5.0, 25.0, 45.0]),
            (3, vec![0.0, 30.0, 55.0]),
            (4, vec![0.0, 35.0, 70.0]),
        ]
    } else {
        // Finer where the finger is long and straight: there a few degrees move the tip most.
        let f = chain - 1;
        vec![
            (finger_dof(f, 1), vec![-15.0, -7.0, 0.0, 7.0, 15.0]),
            (
                finger_dof(f, 2),
                vec![-10.0, 0.0, 10.0, 25.0, 40.0, 55.0, 70.0, 90.0],
            ),
            (finger_dof(f, 3), vec![0.0, 20.0, 40.0, 65.0, 90.0, 110.0]),
        ]
    }
}

pub struct FingerSearch<'a> {
    pub ctx: &'a FitContext<'a>,
    pub sil: &'a Silhouettes,
    /// Bit offset of each view's grid samples, and the total.
    offsets: Vec<usize>,
    pub samples: usize,
    grids: Vec<Vec<(usize, Vec<f64>)>>,
    /// Per chain: its skin points (of `CHAIN_POINTS`, on the renderer's skin) as weights over
    /// the control points, and the control points its links carry.
    chain_points: Vec<Csr>,
    chain_control: Vec<Vec<usize>>,
}

/// A chosen combination: score, the pose, samples explained, outside share.
#[derive(Clone, Debug)]
pub struct Choice {
    pub score: f64,
    pub pose: HandPose,
    pub explained: u32,
}

/// Weight of a pixel of mean excess outside, in samples, and of a collision (per mm of
/// overlap).
const OUTSIDE_WEIGHT: f64 = 25.0;
const COLLISION_WEIGHT: f64 = 30.0;
/// The skin points a configuration is tested with.
const CHAIN_POINTS: Points = Points::Skin1;
/// Pixels a skin point may lie outside for free (grid points are up to half a step off).
const SLACK_PX: f64 = 2.0;
/// Configurations whose skin lies on average this many pixels outside are not considered.
const MAX_OUTSIDE: f64 = 6.0;

impl<'a> FingerSearch<'a> {
    /// `coarse`: the coarse grids (see `chain_grid`).
    pub fn new(ctx: &'a FitContext<'a>, sil: &'a Silhouettes, coarse: bool) -> Self {
        let mut offsets = Vec::new();
        let mut n = 0;
        for v in &sil.views {
            offsets.push(n);
            n += v.grid.len();
        }
        let model = &*ctx.model;
        let set = &ctx.points(CHAIN_POINTS).matrix;
        let links = &model.point_link[2];
        let chain_points = (0..5)
            .map(|c| {
                let rows: Vec<Vec<(u32, f64)>> = (0..set.rows)
                    .filter(|&i| link_chain(links[i] as usize) == Some(c))
                    .map(|i| set.row(i).collect())
                    .collect();
                Csr::from_rows(set.cols, &rows)
            })
            .collect();
        let chain_control = (0..5)
            .map(|c| {
                (0..model.lattice.link.len())
                    .filter(|&k| link_chain(model.lattice.link[k] as usize) == Some(c))
                    .collect()
            })
            .collect();
        FingerSearch {
            ctx,
            sil,
            offsets,
            samples: n,
            grids: (0..5).map(|c| chain_grid(c, coarse)).collect(),
            chain_points,
            chain_control,
        }
    }

    /// Samples the palm explains and the share of its test points outside.
    pub fn palm(&self, wrist: &Frame) -> (Bits, f64) {
        let (lo, hi) = self.ctx.volume.palm;
        let mut bits = Bits::zeros(self.samples);
        let (mut out, mut tests) = (0usize, 0usize);
        let corners: Vec<Point> = (0..8)
            .map(|k| {
                wrist.apply(&Point::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                ))
            })
            .collect();
        // Test points: the box shrunk by a fifth, on a 4 × 4 × 2 lattice.
        let mut inner = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..2 {
                    let f = |a: f64, b: f64, t: f64| a + (b - a) * (0.1 + 0.8 * t);
                    inner.push(wrist.apply(&Point::new(
                        f(lo.x, hi.x, i as f64 / 3.0),
                        f(lo.y, hi.y, j as f64 / 3.0),
                        f(lo.z, hi.z, k as f64),
                    )));
                }
            }
        }
        for (v, view) in self.sil.views.iter().enumerate() {
            let proj: Vec<Vector2<f64>> = corners
                .iter()
                .filter_map(|p| {
                    let h = view.p * p.push(1.0);
                    (h.z > 1.0).then(|| Vector2::new(h.x / h.z, h.y / h.z))
                })
                .collect();
            let hull = convex_hull(proj);
            cover_convex(view, self.offsets[v], &hull, &mut bits);
            for p in &inner {
                let h = view.p * p.push(1.0);
                if h.z <= 1.0 {
                    continue;
                }
                let (u, w) = (h.x / h.z, h.y / h.z);
                if view.in_image(u, w) {
                    tests += 1;
                    if !view.inside_px(u as i32, w as i32) {
                        out += 1;
                    }
                }
            }
        }
        (bits, out as f64 / tests.max(1) as f64)
    }

    /// One chain's configuration in `p` under `wrist`: the share of its skin points outside
    /// some silhouette, the samples its capsules explain, its bones. `control` holds the posed
    /// control points of the rest of the hand; the chain's own are overwritten.
    #[allow(clippy::type_complexity)]
    pub fn configuration(
        &self,
        wrist: &Frame,
        chain: usize,
        p: &HandPose,
        control: &mut [Point],
        points: &mut Vec<Point>,
    ) -> (f64, Bits, Vec<(Point, Point, f64)>) {
        let model = &*self.ctx.model;
        let first = Skeleton::chain_first_keypoint(chain);
        let frames = model.skeleton.chain_frames(wrist, chain, &p.dof);
        let (kp, _) = Skeleton::chain_keypoints(chain, &frames);
        let key = |i: usize| kp[i - first];
        // The chain's control points follow its links' frames.
        let (first_link, link_frames): (usize, &[usize]) = if chain == 0 {
            (1, &THUMB_LINK_FRAMES)
        } else {
            (4 + 4 * (chain - 1), &FINGER_LINK_FRAMES)
        };
        for &k in &self.chain_control[chain] {
            let l = model.lattice.link[k] as usize;
            control[k] = frames[link_frames[l - first_link]].apply(&model.lattice.local[k]);
        }
        self.chain_points[chain].apply_into(control, points);
        // How far the chain's skin lies outside the silhouettes: the mean excess over a slack
        // (pixels), which a grid point near the truth keeps small and a wrong one does not.
        let (mut outside, mut total) = (0.0, 0usize);
        for view in &self.sil.views {
            for x in points.iter() {
                let h = view.p * x.push(1.0);
                if h.z <= 1.0 {
                    continue;
                }
                if let Some(d) = view.rough_distance(h.x / h.z, h.y / h.z) {
                    total += 1;
                    outside += (d - SLACK_PX).clamp(0.0, 30.0);
                }
            }
        }
        let share = outside / total.max(1) as f64;
        let caps = self.ctx.volume.capsules.iter().filter(|c| c.chain == chain);
        let mut bits = Bits::zeros(self.samples);
        if share <= MAX_OUTSIDE {
            for (v, view) in self.sil.views.iter().enumerate() {
                for c in caps.clone() {
                    cover_capsule(
                        view,
                        self.offsets[v],
                        &key(c.from),
                        &key(c.to),
                        c.median.min(11.0),
                        &mut bits,
                    );
                }
            }
        }
        (
            share,
            bits,
            caps.map(|c| (key(c.from), key(c.to), c.core)).collect(),
        )
    }

    /// The posed control points of `p`.
    fn control(&self, p: &HandPose) -> Vec<Point> {
        let sk = self.ctx.model.skeleton.pose(&p.dof);
        let mut c = Vec::new();
        self.ctx.model.lattice.pose_into(&sk, &mut c);
        c
    }

    /// How well the capsule model explains the silhouettes at `p`: the share of samples
    /// explained, and per chain the share of its test points outside.
    pub fn explain(&self, p: &HandPose) -> (f64, [f64; 5]) {
        let (bits, out) = self.explain_bits(p);
        (bits.count() as f64 / self.samples.max(1) as f64, out)
    }

    /// The samples explained at `p` (view v's sample k is bit offset(v) + k).
    pub fn explain_bits(&self, p: &HandPose) -> (Bits, [f64; 5]) {
        let wrist = wrist_frame(
            p.dof[25],
            p.dof[26],
            p.dof[27],
            [p.dof[28], p.dof[29], p.dof[30]],
        );
        let (mut bits, _) = self.palm(&wrist);
        let mut out = [0.0; 5];
        let mut control = self.control(p);
        let mut pts = Vec::new();
        for (c, o) in out.iter_mut().enumerate() {
            let (share, b, _) = self.configuration(&wrist, c, p, &mut control, &mut pts);
            *o = share;
            let mut u = Bits::zeros(self.samples);
            bits.or_into(&b, &mut u);
            bits = u;
        }
        (bits, out)
    }

    pub fn offset(&self, v: usize) -> usize {
        self.offsets[v]
    }

    /// The admissible configurations of `chain` with the wrist (and other chains) of `pose`,
    /// best first by the samples they add to `palm`'s (less their outside penalty); at most
    /// `keep`.
    pub fn candidates(
        &self,
        pose: &HandPose,
        chain: usize,
        palm: &Bits,
        keep: usize,
    ) -> Vec<Candidate> {
        let model = &*self.ctx.model;
        let wrist = wrist_frame(
            pose.dof[25],
            pose.dof[26],
            pose.dof[27],
            [pose.dof[28], pose.dof[29], pose.dof[30]],
        );
        let grid = &self.grids[chain];
        let mut out: Vec<Candidate> = Vec::new();
        let mut idx = vec![0usize; grid.len()];
        let mut control = self.control(pose);
        let mut pts = Vec::new();
        loop {
            let mut p = *pose;
            for (k, (d, vals)) in grid.iter().enumerate() {
                p.dof[*d] = vals[idx[k]].clamp(model.ranges.min[*d], model.ranges.max[*d]);
            }
            if model.coupled {
                p.couple_dip();
            }
            let (share, bits, bones) =
                self.configuration(&wrist, chain, &p, &mut control, &mut pts);
            if share <= MAX_OUTSIDE {
                let gain = palm.count_or(&bits) - palm.count();
                out.push(Candidate {
                    angles: grid.iter().map(|(d, _)| (*d, p.dof[*d])).collect(),
                    outside: share,
                    gain,
                    bits,
                    bones,
                });
            }
            // Next grid point (odometer order).
            let mut k = 0;
            while k < idx.len() {
                idx[k] += 1;
                if idx[k] < grid[k].1.len() {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
            if k == idx.len() {
                break;
            }
        }
        out.sort_by(|a, b| {
            let sa = a.gain as f64 - OUTSIDE_WEIGHT * a.outside;
            let sb = b.gain as f64 - OUTSIDE_WEIGHT * b.outside;
            sb.total_cmp(&sa)
        });
        out.truncate(keep);
        out
    }

    /// The first `keep` of `all` (best first) that explain distinct samples: a candidate
    /// explaining nearly what a better one does is redundant (several grid points hidden in
    /// the palm, say). Returns their indices in `all`.
    fn distinct(all: &[Candidate], keep: usize) -> Vec<usize> {
        let mut kept: Vec<usize> = Vec::new();
        for (i, c) in all.iter().enumerate() {
            if kept.len() >= keep {
                break;
            }
            let similar = kept.iter().any(|&k| {
                let k = &all[k];
                let both = k
                    .bits
                    .0
                    .iter()
                    .zip(&c.bits.0)
                    .map(|(a, b)| (a & b).count_ones())
                    .sum::<u32>();
                let either = k.bits.count_or(&c.bits).max(1);
                both as f64 / either as f64 > 0.9
            });
            if !similar {
                kept.push(i);
            }
        }
        kept
    }

    /// The best combinations of one candidate per chain for the wrist of `pose`, best first:
    /// an exhaustive search over `per_chain` distinct candidates of each chain, then each
    /// result improved chain by chain over all admissible candidates (the grid point nearest
    /// a finger's truth can rank low alone: it sticks out a little where a neighbour's
    /// configuration lying on that neighbour's pixels does not).
    pub fn choose(&self, pose: &HandPose, per_chain: usize, keep: usize) -> Vec<Choice> {
        let wrist = wrist_frame(
            pose.dof[25],
            pose.dof[26],
            pose.dof[27],
            [pose.dof[28], pose.dof[29], pose.dof[30]],
        );
        let (palm, palm_out) = self.palm(&wrist);
        let all: Vec<Vec<Candidate>> = (0..5)
            .map(|c| self.candidates(pose, c, &palm, usize::MAX))
            .collect();
        let tops: Vec<Vec<usize>> = all.iter().map(|a| Self::distinct(a, per_chain)).collect();
        let cands: Vec<Vec<&Candidate>> = (0..5)
            .map(|c| tops[c].iter().map(|&i| &all[c][i]).collect())
            .collect();
        let mut pair_pen: Vec<Vec<Vec<Vec<f64>>>> = vec![vec![Vec::new(); 5]; 5];
        for i in 0..5 {
            for j in i + 1..5 {
                pair_pen[i][j] = cands[i]
                    .iter()
                    .map(|a| cands[j].iter().map(|b| collision(a, b)).collect())
                    .collect();
            }
        }
        let mut best: Vec<(f64, Vec<usize>)> = Vec::new();
        let mut stack_bits: Vec<Bits> = vec![palm.clone(); 6];
        let mut choice = vec![usize::MAX; 5];
        dfs(
            0,
            &cands,
            &pair_pen,
            &mut stack_bits,
            &mut choice,
            OUTSIDE_WEIGHT * palm_out,
            &mut best,
            keep,
        );
        // Map to indices in the full lists and improve chain by chain.
        let mut out: Vec<(f64, Vec<usize>, u32)> = Vec::new();
        for (_, ch) in best {
            let mut sel: Vec<usize> = (0..5)
                .map(|c| {
                    ch[c]
                        .checked_sub(0)
                        .filter(|&k| k != usize::MAX)
                        .map_or(usize::MAX, |k| tops[c][k])
                })
                .collect();
            let (score, n) = self.ascend(&all, &palm, palm_out, &mut sel);
            if !out.iter().any(|o| o.1 == sel) {
                out.push((score, sel, n));
            }
        }
        out.sort_by(|a, b| b.0.total_cmp(&a.0));
        out.into_iter()
            .map(|(score, sel, n)| {
                let mut p = *pose;
                for (chain, &k) in sel.iter().enumerate() {
                    if k != usize::MAX {
                        for &(d, v) in &all[chain][k].angles {
                            p.dof[d] = v;
                        }
                    }
                }
                if self.ctx.model.coupled {
                    p.couple_dip();
                }
                Choice {
                    score: score / self.samples.max(1) as f64,
                    pose: p,
                    explained: n,
                }
            })
            .collect()
    }

    /// Coordinate ascent: each chain in turn takes the candidate that scores best with the
    /// others held, until none changes. Returns the score and the samples explained.
    fn ascend(
        &self,
        all: &[Vec<Candidate>],
        palm: &Bits,
        palm_out: f64,
        sel: &mut [usize],
    ) -> (f64, u32) {
        let score_of = |sel: &[usize]| -> (f64, u32) {
            let mut u = palm.clone();
            let mut pen = OUTSIDE_WEIGHT * palm_out;
            for (c, &k) in sel.iter().enumerate() {
                if k == usize::MAX {
                    pen += OUTSIDE_WEIGHT * 0.5;
                    continue;
                }
                let cand = &all[c][k];
                let mut next = Bits::zeros(self.samples);
                u.or_into(&cand.bits, &mut next);
                u = next;
                pen += OUTSIDE_WEIGHT * cand.outside;
                for (d, &j) in sel.iter().enumerate().skip(c + 1) {
                    if j != usize::MAX {
                        pen += COLLISION_WEIGHT * collision(cand, &all[d][j]);
                    }
                }
            }
            let n = u.count();
            (n as f64 - pen, n)
        };
        let mut cur = score_of(sel);
        for _ in 0..4 {
            let mut changed = self.swap_pairs(all, palm, sel, &score_of, &mut cur);
            for c in 0..5 {
                // The union of everything but chain c.
                let mut others = palm.clone();
                for (d, &k) in sel.iter().enumerate() {
                    if d != c && k != usize::MAX {
                        let mut next = Bits::zeros(self.samples);
                        others.or_into(&all[d][k].bits, &mut next);
                        others = next;
                    }
                }
                let base = others.count() as f64;
                let mut best = (f64::NEG_INFINITY, sel[c]);
                for (k, cand) in all[c].iter().enumerate() {
                    let mut s =
                        others.count_or(&cand.bits) as f64 - base - OUTSIDE_WEIGHT * cand.outside;
                    for (d, &j) in sel.iter().enumerate() {
                        if d != c && j != usize::MAX {
                            s -= COLLISION_WEIGHT * collision(cand, &all[d][j]);
                        }
                    }
                    if s > best.0 {
                        best = (s, k);
                    }
                }
                if best.1 != sel[c] {
                    let old = sel[c];
                    sel[c] = best.1;
                    let next = score_of(sel);
                    if next.0 > cur.0 + 1e-9 {
                        cur = next;
                        changed = true;
                    } else {
                        sel[c] = old;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        cur
    }
}

impl FingerSearch<'_> {
    /// Neighbouring chains re-chosen together over their best candidates (two fingers lying
    /// on each other's pixels cannot be undone one at a time). Returns whether anything
    /// changed.
    fn swap_pairs(
        &self,
        all: &[Vec<Candidate>],
        palm: &Bits,
        sel: &mut [usize],
        score_of: &dyn Fn(&[usize]) -> (f64, u32),
        cur: &mut (f64, u32),
    ) -> bool {
        let mut changed = false;
        for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 4)] {
            let mut others = palm.clone();
            for (d, &k) in sel.iter().enumerate() {
                if d != a && d != b && k != usize::MAX {
                    let mut next = Bits::zeros(self.samples);
                    others.or_into(&all[d][k].bits, &mut next);
                    others = next;
                }
            }
            let mut best = (f64::NEG_INFINITY, sel[a], sel[b]);
            let (na, nb) = (
                all[a].len().min(PAIR_CANDIDATES),
                all[b].len().min(PAIR_CANDIDATES),
            );
            let mut u = Bits::zeros(self.samples);
            for i in 0..na {
                others.or_into(&all[a][i].bits, &mut u);
                for j in 0..nb {
                    let s = u.count_or(&all[b][j].bits) as f64
                        - OUTSIDE_WEIGHT * (all[a][i].outside + all[b][j].outside)
                        - COLLISION_WEIGHT * collision(&all[a][i], &all[b][j]);
                    if s > best.0 {
                        best = (s, i, j);
                    }
                }
            }
            if (best.1, best.2) != (sel[a], sel[b]) && best.0 > f64::NEG_INFINITY {
                let old = (sel[a], sel[b]);
                sel[a] = best.1;
                sel[b] = best.2;
                let next = score_of(sel);
                if next.0 > cur.0 + 1e-9 {
                    *cur = next;
                    changed = true;
                } else {
                    sel[a] = old.0;
                    sel[b] = old.1;
                }
            }
        }
        changed
    }
}

/// Candidates of each chain tried together with a neighbour's.
const PAIR_CANDIDATES: usize = 24;

/// Collision penalty between two chains' candidates: the summed overlap of their bones' cores.
fn collision(a: &Candidate, b: &Candidate) -> f64 {
    let mut pen = 0.0;
    for (p1, q1, r1) in &a.bones {
        for (p2, q2, r2) in &b.bones {
            let (x, y) = closest_between_segments(p1, q1, p2, q2);
            pen += (r1 + r2 - (x - y).norm()).max(0.0);
        }
    }
    pen
}

/// Exhaustive depth-first search over one candidate per chain with running unions; keeps the
/// best `keep` (score, choice per chain; usize::MAX = none admissible).
#[allow(clippy::too_many_arguments)]
fn dfs(
    depth: usize,
    cands: &[Vec<&Candidate>],
    pair_pen: &[Vec<Vec<Vec<f64>>>],
    stack: &mut [Bits],
    choice: &mut [usize],
    penalty: f64,
    best: &mut Vec<(f64, Vec<usize>)>,
    keep: usize,
) {
    if depth == cands.len() {
        let score = stack[depth].count() as f64 - penalty;
        best.push((score, choice.to_vec()));
        best.sort_by(|a, b| b.0.total_cmp(&a.0));
        best.truncate(keep);
        return;
    }
    if cands[depth].is_empty() {
        // No admissible configuration: keep the chain as it is.
        let (a, b) = stack.split_at_mut(depth + 1);
        b[0].0.copy_from_slice(&a[depth].0);
        choice[depth] = usize::MAX;
        dfs(
            depth + 1,
            cands,
            pair_pen,
            stack,
            choice,
            penalty + OUTSIDE_WEIGHT * 0.5,
            best,
            keep,
        );
        return;
    }
    for (k, c) in cands[depth].iter().enumerate() {
        let mut pen = penalty + OUTSIDE_WEIGHT * c.outside;
        for (prev, &pk) in choice.iter().enumerate().take(depth) {
            if pk != usize::MAX {
                pen += COLLISION_WEIGHT * pair_pen[prev][depth][pk][k];
            }
        }
        let (a, b) = stack.split_at_mut(depth + 1);
        a[depth].or_into(&c.bits, &mut b[0]);
        choice[depth] = k;
        dfs(depth + 1, cands, pair_pen, stack, choice, pen, best, keep);
    }
}
