//! Per-octant projection tables for a fixed rig (the thesis's second speed-up), built lazily in
//! pages and bounded by a memory budget, so levels 9 and 10 cannot exhaust memory.
//!
//! A page holds the children's rectangles of a 4×4×4 block of parents (64 × 8 children ×
//! views × 8 bytes: 16 KiB for 4 views). Pages are built on first use by the same
//! [`Projector::children`] as on-the-fly carving, so table and on-the-fly results are bitwise
//! identical. When the budget is spent, further pages are not stored and the carver projects
//! on the fly; [`ProjectionTable::prebuild`] fills a level completely, as the thesis did.

use crate::projection::{Projector, Rect};

/// Pages of one parent level.
#[derive(Clone, Debug, Default)]
struct LevelPages {
    /// Blocks per axis at this level.
    blocks: u32,
    /// Page number + 1 per block, 0 = not built (allocated on first use of the level).
    slot: Vec<u32>,
}

/// Lazily built projection table.
#[derive(Clone, Debug)]
pub struct ProjectionTable {
    n_views: usize,
    levels: Vec<LevelPages>,
    pages: Vec<Box<[Rect]>>,
    budget_bytes: usize,
    used_bytes: usize,
    /// Pages that could not be stored for lack of budget.
    pub refused: u64,
}

const PARENTS_PER_PAGE: usize = 64;

impl ProjectionTable {
    /// An empty table for `n_views` views, storing at most `budget_bytes` of pages and slots.
    pub fn new(n_views: usize, budget_bytes: usize) -> Self {
        ProjectionTable {
            n_views,
            levels: Vec::new(),
            pages: Vec::new(),
            budget_bytes,
            used_bytes: 0,
            refused: 0,
        }
    }

    fn page_bytes(&self) -> usize {
        PARENTS_PER_PAGE * 8 * self.n_views * std::mem::size_of::<Rect>()
    }

    /// Bytes held (pages and slot arrays).
    pub fn bytes(&self) -> usize {
        self.used_bytes
    }

    pub fn pages(&self) -> usize {
        self.pages.len()
    }

    /// Drops every page (e.g. after a camera moved).
    pub fn clear(&mut self) {
        self.levels.clear();
        self.pages.clear();
        self.used_bytes = 0;
        self.refused = 0;
    }

    #[inline]
    fn key(level: u32, ix: u32, iy: u32, iz: u32, blocks: u32) -> (usize, usize) {
        let (bx, by, bz) = (ix >> 2, iy >> 2, iz >> 2);
        let slot = ((bz * blocks + by) * blocks + bx) as usize;
        let local = (((iz & 3) * 4 + (iy & 3)) * 4 + (ix & 3)) as usize;
        let _ = level;
        (slot, local)
    }

    /// The 8 × n_views rectangles of the children of parent (`level`; ix, iy, iz), building
    /// its page if needed; None when the budget does not allow storing it.
    #[inline]
    pub fn children(
        &mut self,
        proj: &Projector,
        level: u32,
        ix: u32,
        iy: u32,
        iz: u32,
    ) -> Option<&[Rect]> {
        let l = level as usize;
        if self.levels.len() <= l {
            self.levels.resize(l + 1, LevelPages::default());
        }
        if self.levels[l].slot.is_empty() {
            let blocks = ((1u32 << level) / 4).max(1);
            let n = (blocks as usize).pow(3);
            let bytes = n * 4;
            if self.used_bytes + bytes > self.budget_bytes {
                self.refused += 1;
                return None;
            }
            self.used_bytes += bytes;
            self.levels[l] = LevelPages {
                blocks,
                slot: vec![0; n],
            };
        }
        let blocks = self.levels[l].blocks;
        let (slot, local) = Self::key(level, ix, iy, iz, blocks);
        let mut page = self.levels[l].slot[slot];
        if page == 0 {
            let pb = self.page_bytes();
            if self.used_bytes + pb > self.budget_bytes {
                self.refused += 1;
                return None;
            }
            self.used_bytes += pb;
            let data = Self::fill(proj, level, ix >> 2, iy >> 2, iz >> 2, self.n_views);
            self.pages.push(data);
            page = self.pages.len() as u32;
            self.levels[l].slot[slot] = page;
        }
        let per = 8 * self.n_views;
        Some(&self.pages[page as usize - 1][local * per..(local + 1) * per])
    }

    /// As [`ProjectionTable::children`] for a page already built; None otherwise.
    #[inline]
    pub fn lookup(&self, level: u32, ix: u32, iy: u32, iz: u32) -> Option<&[Rect]> {
        let lp = self.levels.get(level as usize)?;
        if lp.slot.is_empty() {
            return None;
        }
        let (slot, local) = Self::key(level, ix, iy, iz, lp.blocks);
        let page = *lp.slot.get(slot)?;
        if page == 0 {
            return None;
        }
        let per = 8 * self.n_views;
        Some(&self.pages[page as usize - 1][local * per..(local + 1) * per])
    }

    fn fill(proj: &Projector, level: u32, bx: u32, by: u32, bz: u32, n: usize) -> Box<[Rect]> {
        let per = 8 * n;
        let mut data = vec![Rect::default(); PARENTS_PER_PAGE * per];
        let side = 1u32 << level;
        for lz in 0..4 {
            for ly in 0..4 {
                for lx in 0..4 {
                    let (ix, iy, iz) = (bx * 4 + lx, by * 4 + ly, bz * 4 + lz);
                    if ix >= side || iy >= side || iz >= side {
                        continue;
                    }
                    let local = ((lz * 4 + ly) * 4 + lx) as usize;
                    proj.children(level, ix, iy, iz, &mut data[local * per..(local + 1) * per]);
                }
            }
        }
        data.into_boxed_slice()
    }

    /// Builds every page of parent levels 0..`level` (children down to `level`), as the thesis
    /// precomputed its tables. Stops (returns false) when the budget is exhausted.
    pub fn prebuild(&mut self, proj: &Projector, level: u32) -> bool {
        for l in 0..level {
            let side = 1u32 << l;
            let mut z = 0;
            while z < side {
                let mut y = 0;
                while y < side {
                    let mut x = 0;
                    while x < side {
                        if self.children(proj, l, x, y, z).is_none() {
                            return false;
                        }
                        x += 4;
                    }
                    y += 4;
                }
                z += 4;
            }
        }
        true
    }

    /// Bytes a complete table down to `level` would take for `n_views` views.
    pub fn full_bytes(n_views: usize, level: u32) -> u64 {
        (0..level)
            .map(|l| {
                let blocks = ((1u64 << l) / 4).max(1);
                blocks.pow(3) * (PARENTS_PER_PAGE * 8 * n_views * 8 + 4) as u64
            })
            .sum()
    }
}
