//! The carver: octree traversal with per-view "inside" inheritance, the four Table 3.4 variants,
//! and the unknown-outside option (§6.4.1).

use crate::halfmap::{HalfMap, Prep, GRAY, IN, IN_PART, OUT, UNSEEN};
use crate::octree::{Color, Leaf, Octree};
use crate::projection::{Projector, Rect};
use crate::table::ProjectionTable;
use crate::{CarveError, MAX_LEVEL};
use handclay_geometry::camera::Camera;
use handclay_geometry::image::Mask;
use rayon::prelude::*;

/// Views per rig (per-view state is kept in u64 bit masks).
pub const MAX_VIEWS: usize = 64;

/// The four variants of the thesis's Table 3.4, and two of ours that test with a summed-area
/// table instead of the half distance maps. All give identical octrees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Rectangles projected on the fly, tested by scanning their pixels.
    Plain,
    /// Projected on the fly, tested in O(1) with the half distance maps.
    Maps,
    /// Read from the projection table, tested by scanning.
    Tables,
    /// Table and maps.
    MapsTables,
    /// Projected on the fly, tested in four look-ups in a summed-area table (ours; the rig's).
    Sums,
    /// Table and summed-area table.
    SumsTables,
}

impl Variant {
    pub const ALL: [Variant; 6] = [
        Variant::Plain,
        Variant::Maps,
        Variant::Tables,
        Variant::MapsTables,
        Variant::Sums,
        Variant::SumsTables,
    ];
    /// What the silhouettes are prepared into.
    pub fn prep(self) -> Prep {
        match self {
            Variant::Plain | Variant::Tables => Prep::Pixels,
            Variant::Maps | Variant::MapsTables => Prep::Map,
            Variant::Sums | Variant::SumsTables => Prep::Sums,
        }
    }
    pub fn uses_tables(self) -> bool {
        matches!(
            self,
            Variant::Tables | Variant::MapsTables | Variant::SumsTables
        )
    }
    /// One of the thesis's four (Table 3.4).
    pub fn is_thesis(self) -> bool {
        !matches!(self, Variant::Sums | Variant::SumsTables)
    }
    pub fn name(self) -> &'static str {
        match self {
            Variant::Plain => "no speed-up",
            Variant::Maps => "maps only",
            Variant::Tables => "tables only",
            Variant::MapsTables => "maps + tables",
            Variant::Sums => "summed areas",
            Variant::SumsTables => "sums + tables",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct CarveConfig {
    /// Centre of the root cube (mm).
    pub centre: [f64; 3],
    /// Side of the root cube (mm); 512 makes level 9 cells 1 mm.
    pub side: f64,
    /// Finest level, 0..=10.
    pub level: u8,
    pub variant: Variant,
    /// §6.4.1: space projecting outside an image (or behind its camera) is unknown in that view
    /// instead of empty. A cell is then BLACK when no view carves it, every view that sees part
    /// of it sees it inside, and at least one view sees it whole; WHITE when some view sees it
    /// outside or no view sees any of it.
    pub unknown_outside: bool,
    /// Memory budget of the projection table (bytes); beyond it pages are projected on the fly.
    pub table_budget_bytes: usize,
}

impl Default for CarveConfig {
    fn default() -> Self {
        CarveConfig {
            centre: [0.0; 3],
            side: 512.0,
            level: 8,
            variant: Variant::Sums,
            unknown_outside: false,
            table_budget_bytes: 256 << 20,
        }
    }
}

impl CarveConfig {
    /// Minimum corner of the root cube.
    pub fn origin(&self) -> [f64; 3] {
        self.centre.map(|c| c - self.side / 2.0)
    }
}

/// Counters of one carve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CarveStats {
    /// Octants classified (8 per GRAY octant split).
    pub tested: u64,
    pub black: u64,
    pub gray: u64,
}

pub struct Carver {
    cfg: CarveConfig,
    cameras: Vec<Camera>,
    proj: Projector,
    /// The root cube as child 0 of a cube twice its size, to classify the root itself.
    root_proj: Projector,
    views: Vec<HalfMap>,
    has_silhouettes: bool,
    table: ProjectionTable,
    scratch: Vec<Vec<Rect>>,
    stats: CarveStats,
}

impl Carver {
    pub fn new(cameras: &[Camera], cfg: CarveConfig) -> Result<Self, CarveError> {
        if cameras.is_empty() {
            return Err(CarveError::EmptyRig);
        }
        if cameras.len() > MAX_VIEWS {
            return Err(CarveError::TooManyCameras(cameras.len()));
        }
        for (index, c) in cameras.iter().enumerate() {
            if !c.p.iter().all(|v| v.is_finite()) {
                return Err(CarveError::NotFiniteCamera {
                    index,
                    name: c.name.clone(),
                });
            }
            if c.width == 0 || c.height == 0 || c.width > 16000 || c.height > 16000 {
                return Err(CarveError::BadImageSize {
                    index,
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                });
            }
        }
        if cfg.level > MAX_LEVEL {
            return Err(CarveError::Level(cfg.level));
        }
        if !(cfg.side.is_finite() && cfg.side > 0.0 && cfg.centre.iter().all(|c| c.is_finite())) {
            return Err(CarveError::BadRoot {
                side: cfg.side,
                centre: cfg.centre,
            });
        }
        let n = cameras.len();
        Ok(Carver {
            proj: Projector::new(cameras, cfg.origin(), cfg.side),
            root_proj: Projector::new(cameras, cfg.origin(), cfg.side * 2.0),
            views: vec![HalfMap::default(); n],
            has_silhouettes: false,
            table: ProjectionTable::new(n, cfg.table_budget_bytes),
            scratch: vec![vec![Rect::default(); 8 * n]; MAX_LEVEL as usize + 1],
            stats: CarveStats::default(),
            cameras: cameras.to_vec(),
            cfg,
        })
    }

    pub fn config(&self) -> &CarveConfig {
        &self.cfg
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Changes the finest level (the table and maps stay valid).
    pub fn set_level(&mut self, level: u8) -> Result<(), CarveError> {
        if level > MAX_LEVEL {
            return Err(CarveError::Level(level));
        }
        self.cfg.level = level;
        Ok(())
    }

    /// The rig's projection for this root cube.
    pub fn projector(&self) -> &Projector {
        &self.proj
    }

    pub fn table(&self) -> &ProjectionTable {
        &self.table
    }

    /// Fills the projection table down to the configured level (within its budget), as the
    /// thesis precomputed it; returns false if the budget ran out.
    pub fn prebuild_table(&mut self) -> bool {
        self.table.prebuild(&self.proj, self.cfg.level as u32)
    }

    /// The prepared silhouettes (bounding boxes, half distance maps).
    pub fn half_maps(&self) -> &[HalfMap] {
        &self.views
    }

    /// Checks the masks against the rig and prepares them: bounding boxes, and the half
    /// distance maps, summed-area tables or box pixels the variant tests with. This is the
    /// "map building" part of a carve.
    pub fn set_silhouettes(&mut self, masks: &[Mask]) -> Result<(), CarveError> {
        if masks.len() != self.cameras.len() {
            return Err(CarveError::MaskCount {
                expected: self.cameras.len(),
                got: masks.len(),
            });
        }
        for (index, (m, c)) in masks.iter().zip(&self.cameras).enumerate() {
            if m.width != c.width || m.height != c.height {
                return Err(CarveError::MaskSize {
                    index,
                    name: c.name.clone(),
                    got_w: m.width,
                    got_h: m.height,
                    want_w: c.width,
                    want_h: c.height,
                });
            }
        }
        let views: Vec<&[u8]> = masks.iter().map(|m| m.data.as_slice()).collect();
        self.set_silhouette_views(&views)
    }

    /// As [`Carver::set_silhouettes`] from borrowed pixels, one slice per camera of its image's
    /// width × height bytes (non-zero inside) — e.g. straight from a frame set in shared
    /// memory, with no copy.
    pub fn set_silhouette_views(&mut self, views: &[&[u8]]) -> Result<(), CarveError> {
        if views.len() != self.cameras.len() {
            return Err(CarveError::MaskCount {
                expected: self.cameras.len(),
                got: views.len(),
            });
        }
        for (index, (v, c)) in views.iter().zip(&self.cameras).enumerate() {
            let want = c.width as usize * c.height as usize;
            if v.len() != want {
                return Err(CarveError::MaskData {
                    index,
                    width: c.width,
                    height: c.height,
                    got: v.len(),
                    want,
                });
            }
        }
        let prep = self.cfg.variant.prep();
        for ((h, v), c) in self.views.iter_mut().zip(views).zip(&self.cameras) {
            h.rebuild(c.width, c.height, v, prep);
        }
        self.has_silhouettes = true;
        Ok(())
    }

    /// Carves the prepared silhouettes into `out` (its buffers are reused).
    pub fn carve_into(&mut self, out: &mut Octree) -> Result<CarveStats, CarveError> {
        self.carve_split(out, None)
    }

    /// As [`Carver::carve_into`] on rayon's current pool: the traversal stops at level 3 and
    /// the GRAY octants there are carved as parallel tasks, their leaves spliced back in the
    /// sequential order (the octree is identical). Projection-table pages are only read here,
    /// never built (a sequential carve builds them).
    pub fn carve_into_parallel(&mut self, out: &mut Octree) -> Result<CarveStats, CarveError> {
        let split = 3.min(self.cfg.level.saturating_sub(1) as u32).max(1);
        if self.cfg.level < 2 {
            return self.carve_into(out);
        }
        let mut tasks = Vec::new();
        self.carve_split(out, Some((split, &mut tasks)))?;
        let n = self.proj.n_views;
        let (proj, views, cfg, table) = (&self.proj, &self.views[..], &self.cfg, &self.table);
        let table = cfg.variant.uses_tables().then_some(table);
        let parts: Vec<(Vec<Leaf>, CarveStats)> = tasks
            .par_iter()
            .map(|t: &Task| {
                let mut scratch = vec![vec![Rect::default(); 8 * n]; MAX_LEVEL as usize + 1];
                let mut leaves = Vec::new();
                let mut w = Walk {
                    proj,
                    views,
                    cfg,
                    table: table.map_or(TableUse::None, TableUse::Read),
                    scratch: &mut scratch,
                    stats: CarveStats::default(),
                    out: &mut leaves,
                    split: None,
                };
                w.visit(t.level, t.ix, t.iy, t.iz, t.inm, t.unm);
                let stats = w.stats;
                (leaves, stats)
            })
            .collect();
        let coarse = std::mem::take(&mut out.leaves);
        out.leaves
            .reserve(coarse.len() + parts.iter().map(|p| p.0.len()).sum::<usize>());
        let mut from = 0;
        for (t, (leaves, st)) in tasks.iter().zip(parts) {
            out.leaves.extend_from_slice(&coarse[from..t.at]);
            from = t.at;
            out.leaves.extend_from_slice(&leaves);
            self.stats.tested += st.tested;
            self.stats.black += st.black;
            self.stats.gray += st.gray;
        }
        out.leaves.extend_from_slice(&coarse[from..]);
        Ok(self.stats)
    }

    /// The root's classification and the traversal; with `split`, GRAY octants at that level
    /// are deferred as tasks instead of visited.
    fn carve_split(
        &mut self,
        out: &mut Octree,
        split: Option<(u32, &mut Vec<Task>)>,
    ) -> Result<CarveStats, CarveError> {
        if !self.has_silhouettes {
            return Err(CarveError::NoSilhouettes);
        }
        out.origin = self.cfg.origin();
        out.side = self.cfg.side;
        out.level = self.cfg.level;
        out.unknown_outside = self.cfg.unknown_outside;
        out.leaves.clear();
        let n = self.proj.n_views;
        let table = if self.cfg.variant.uses_tables() {
            TableUse::Build(&mut self.table)
        } else {
            TableUse::None
        };
        let mut w = Walk {
            proj: &self.proj,
            views: &self.views,
            cfg: &self.cfg,
            table,
            scratch: &mut self.scratch,
            stats: CarveStats::default(),
            out: &mut out.leaves,
            split,
        };
        let mut rects = std::mem::take(&mut w.scratch[0]);
        self.root_proj.children(0, 0, 0, 0, &mut rects);
        let (color, inm, unm) = w.classify(&rects[..n], 0, 0);
        w.scratch[0] = rects;
        w.stats.tested = 1;
        match color {
            Color::White => {}
            Color::Black => w.leaf(0, 0, 0, 0, Color::Black),
            Color::Gray if w.cfg.level == 0 => w.leaf(0, 0, 0, 0, Color::Gray),
            Color::Gray => w.visit(0, 0, 0, 0, inm, unm),
        }
        self.stats = w.stats;
        Ok(self.stats)
    }

    /// Prepares `masks` and carves them.
    pub fn carve(&mut self, masks: &[Mask]) -> Result<Octree, CarveError> {
        self.set_silhouettes(masks)?;
        let mut o = Octree::default();
        self.carve_into(&mut o)?;
        Ok(o)
    }

    pub fn last_stats(&self) -> CarveStats {
        self.stats
    }
}

/// A GRAY octant left for a parallel task, and where its leaves go among the coarse ones.
struct Task {
    at: usize,
    level: u32,
    ix: u32,
    iy: u32,
    iz: u32,
    inm: u64,
    unm: u64,
}

/// How a traversal uses the projection table.
enum TableUse<'a> {
    None,
    /// Builds missing pages (sequential carves).
    Build(&'a mut ProjectionTable),
    /// Reads existing pages, projects the rest (parallel tasks).
    Read(&'a ProjectionTable),
}

/// One traversal: the carver's read-only parts, its scratch, counters and leaf sink.
struct Walk<'a, 'b> {
    proj: &'a Projector,
    views: &'a [HalfMap],
    cfg: &'a CarveConfig,
    table: TableUse<'a>,
    scratch: &'a mut [Vec<Rect>],
    stats: CarveStats,
    out: &'a mut Vec<Leaf>,
    split: Option<(u32, &'b mut Vec<Task>)>,
}

impl Walk<'_, '_> {
    #[inline]
    fn leaf(&mut self, level: u32, x: u32, y: u32, z: u32, c: Color) {
        if c == Color::Black {
            self.stats.black += 1;
        } else {
            self.stats.gray += 1;
        }
        self.out.push(Leaf {
            x: x as u16,
            y: y as u16,
            z: z as u16,
            level: level as u8,
            color: c as u8,
        });
    }

    /// Combines the views' classes of one octant. `inm`: views known inside (inherited),
    /// `unm`: views known unseen; returns the color and the updated masks.
    #[inline]
    fn classify(&self, rects: &[Rect], mut inm: u64, mut unm: u64) -> (Color, u64, u64) {
        let n = rects.len();
        let all = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
        let mut todo = all & !(inm | unm);
        let (mut gray, mut part) = (false, false);
        let unknown = self.cfg.unknown_outside;
        let prep = self.cfg.variant.prep();
        while todo != 0 {
            let v = todo.trailing_zeros() as usize;
            todo &= todo - 1;
            match self.views[v].classify(rects[v], unknown, prep) {
                OUT => return (Color::White, inm, unm),
                GRAY => gray = true,
                IN => inm |= 1 << v,
                IN_PART => part = true,
                UNSEEN => unm |= 1 << v,
                _ => unreachable!("classify returns one of five classes"),
            }
        }
        let color = if !gray && !part && inm != 0 {
            Color::Black
        } else if unm == all {
            Color::White
        } else {
            Color::Gray
        };
        (color, inm, unm)
    }

    /// Classifies the 8 children of GRAY octant (`level`; ix, iy, iz) and recurses.
    fn visit(&mut self, level: u32, ix: u32, iy: u32, iz: u32, inm: u64, unm: u64) {
        let n = self.proj.n_views;
        let l = level as usize;
        let mut rects = std::mem::take(&mut self.scratch[l]);
        let stored = match &mut self.table {
            TableUse::None => None,
            TableUse::Build(t) => t.children(self.proj, level, ix, iy, iz),
            TableUse::Read(t) => t.lookup(level, ix, iy, iz),
        };
        match stored {
            Some(s) => rects.copy_from_slice(s),
            None => self.proj.children(level, ix, iy, iz, &mut rects),
        }
        let child_level = level + 1;
        let last = child_level == self.cfg.level as u32;
        self.stats.tested += 8;
        for k in 0..8u32 {
            let (cx, cy, cz) = (2 * ix + (k & 1), 2 * iy + ((k >> 1) & 1), 2 * iz + (k >> 2));
            let r = &rects[k as usize * n..(k as usize + 1) * n];
            match self.classify(r, inm, unm) {
                (Color::White, ..) => {}
                (Color::Black, ..) => self.leaf(child_level, cx, cy, cz, Color::Black),
                (Color::Gray, ..) if last => self.leaf(child_level, cx, cy, cz, Color::Gray),
                (Color::Gray, ci, cu) => match &mut self.split {
                    Some((at, tasks)) if *at == child_level => tasks.push(Task {
                        at: self.out.len(),
                        level: child_level,
                        ix: cx,
                        iy: cy,
                        iz: cz,
                        inm: ci,
                        unm: cu,
                    }),
                    _ => self.visit(child_level, cx, cy, cz, ci, cu),
                },
            }
        }
        self.scratch[l] = rects;
    }
}
