//! The default objective: silhouette consistency in every view (consistency.rs), no two fingers
//! through each other (collision.rs), and a weak prior towards a reference pose (prior.rs).
//! Its minimum is the true pose wherever the silhouettes can tell poses apart; the voxel model
//! is used only to find where to start.

use crate::collision;
use crate::consistency::{self, ViewScratch, ViewStats, Weights};
use crate::context::{FitContext, Points, Scratch};
use crate::prior::PriorWeights;
use crate::silhouette::Silhouettes;
use crate::solver::{Accumulator, Normal, Objective};
use handclay_geometry::hand::volume::Contact;
use handclay_geometry::hand::HandPose;

/// The objective's parts.
pub const TERMS: [&str; 4] = ["inside", "cover", "collision", "prior"];
const TERM_COLLISION: usize = 2;
const TERM_PRIOR: usize = 3;

#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// The skin points that must lie inside the silhouettes: points of the renderer's own skin,
    /// so at the true pose none is outside.
    pub inside: Points,
    /// The skin whose projection must cover the outlines: one level coarser than the
    /// renderer's polygons lies just outside them, so at the true pose it still covers every
    /// outline pixel, with a quarter of the triangles.
    pub cover: Points,
    pub weights: Weights,
    /// mm of residual per mm of overlap of two fingers' cores.
    pub collision: f64,
    pub prior: PriorWeights,
}

impl Settings {
    /// Exact: the renderer's own skin (level 2), every outline pixel.
    pub const FINE: Settings = Settings {
        inside: Points::Skin1,
        cover: Points::Level1,
        weights: Weights {
            inside: 1.0,
            cover: 1.0,
            outline: 1,
            slack_px: 0.0,
            max_rows: 1500,
            two_sided: false,
            max_views: 0,
        },
        collision: 3.0,
        prior: PriorWeights {
            joint: 0.5,
            wrist_rotation: 0.0,
            translation: 0.0,
        },
    };
    /// The exact objective with the covered outline pixels' signed distances too: what the
    /// silhouettes say about the shape at a fit (`shape::evidence`).
    pub const EVIDENCE: Settings = Settings {
        weights: Weights {
            two_sided: true,
            max_views: 4,
            ..Settings::FINE.weights
        },
        ..Settings::FINE
    };
    /// The exact objective with the renderer's own skin for the cover term too (level 2: four
    /// times the triangles of `FINE`'s level 1, which lies just outside it and so leaves a
    /// sliver in which a slightly thinner hand still covers every outline pixel): for fitting
    /// the hand's shape, where that sliver would bias every width.
    pub const SHAPE: Settings = Settings {
        cover: Points::Skin2,
        ..Settings::FINE
    };
    /// `SHAPE` with the covered outline pixels' signed distances, on the four largest views:
    /// the model-mismatch test (`shape::evidence`), which runs while tracking.
    pub const SHAPE_EVIDENCE: Settings = Settings {
        cover: Points::Skin2,
        weights: Weights {
            max_rows: 300,
            ..Settings::EVIDENCE.weights
        },
        ..Settings::EVIDENCE
    };
    /// The same on every view: what a calibration's frames say of the shape (its posterior).
    pub const SHAPE_INFORMATION: Settings = Settings {
        weights: Weights {
            max_views: 0,
            ..Settings::SHAPE_EVIDENCE.weights
        },
        ..Settings::SHAPE_EVIDENCE
    };
    /// For searching: a coarser skin and outline, fewer rows.
    pub const COARSE: Settings = Settings {
        inside: Points::Skin0,
        cover: Points::Level1,
        weights: Weights {
            inside: 1.0,
            cover: 1.0,
            outline: 2,
            slack_px: 1.0,
            max_rows: 400,
            two_sided: false,
            max_views: 0,
        },
        collision: 3.0,
        prior: PriorWeights {
            joint: 0.5,
            wrist_rotation: 0.0,
            translation: 0.0,
        },
    };
}

pub struct SilhouetteCost<'a> {
    pub ctx: &'a FitContext<'a>,
    pub sil: &'a Silhouettes,
    pub settings: Settings,
    /// The prior's reference.
    pub reference: HandPose,
    s: Scratch,
    views: Vec<ViewScratch>,
    contacts: Vec<Contact>,
    row: Vec<f64>,
    /// Evaluations so far (for profiling).
    pub evaluations: usize,
    /// Also differentiate by the hand's shape (its columns after the pose's; needs
    /// `FitContext::shape`). Off for every fit of the pose alone.
    pub with_shape: bool,
}

impl<'a> SilhouetteCost<'a> {
    pub fn new(
        ctx: &'a FitContext<'a>,
        sil: &'a Silhouettes,
        settings: Settings,
        reference: &HandPose,
    ) -> Self {
        SilhouetteCost {
            ctx,
            sil,
            settings,
            reference: *reference,
            s: ctx.scratch(reference, 0),
            views: Vec::new(),
            contacts: Vec::new(),
            row: vec![0.0; ctx.params.n_cols()],
            evaluations: 0,
            with_shape: false,
        }
    }

    /// The same objective differentiated by the shape too (see `with_shape`).
    pub fn shaped(
        ctx: &'a FitContext<'a>,
        sil: &'a Silhouettes,
        settings: Settings,
        reference: &HandPose,
    ) -> Self {
        SilhouetteCost {
            with_shape: ctx.shape.is_some(),
            ..Self::new(ctx, sil, settings, reference)
        }
    }

    /// Per view, what the last evaluation found.
    pub fn view_stats(&self) -> Vec<ViewStats> {
        self.views.iter().map(|v| v.stats).collect()
    }

    /// The posed skin of the last evaluation.
    pub fn scratch(&self) -> &Scratch {
        &self.s
    }
}

impl Objective for SilhouetteCost<'_> {
    fn evaluate(&mut self, pose: &HandPose, jacobian: bool) -> Normal {
        let ctx = self.ctx;
        let st = self.settings;
        self.evaluations += 1;
        ctx.pose_control(pose, &mut self.s);
        let s = &mut self.s;
        ctx.pose_set(st.inside, &s.posed.control, &mut s.inside);
        ctx.pose_set(st.cover, &s.posed.control, &mut s.cover);
        s.with_shape = self.with_shape && jacobian;
        if s.with_shape {
            if let Some(sh) = &ctx.shape {
                sh.link_translations(&s.posed.skeleton, &mut s.shape_t);
            }
        }
        let n = ctx.n_columns(s);
        self.row.resize(n, 0.0);
        let mut acc = Accumulator::new(n, TERMS.len(), jacobian);
        consistency::accumulate(
            ctx,
            st.inside,
            st.cover,
            &self.s,
            self.sil,
            &mut self.views,
            &st.weights,
            jacobian,
            TERMS.len(),
        );
        for v in &self.views {
            acc.merge(&v.acc);
        }
        if st.collision > 0.0 {
            collision::accumulate(
                ctx,
                &self.s.posed.skeleton,
                st.collision,
                &mut self.contacts,
                jacobian,
                &mut self.row,
                |r, row| acc.add(TERM_COLLISION, r, row),
            );
        }
        crate::prior::accumulate(ctx, &st.prior, &self.reference, pose, TERM_PRIOR, &mut acc);
        acc.finish()
    }
}
