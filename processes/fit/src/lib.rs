//! Fitting the skeletal hand (SEED-NOTES §4, §5): every joint angle and the wrist's pose from the
//! cameras' silhouettes (and the voxel model carved from them).
//!
//! The default method, `Lm`, fits the silhouettes themselves (silhouette.rs, consistency.rs): every
//! skin point must project into every silhouette and every silhouette's outline must be covered
//! by the skin's projection, so the objective's minimum is the true pose however much phantom
//! volume the visual hull has; fingers may not pass through each other (collision.rs). With no
//! start, a search (search.rs) tries wrist hypotheses, completes each with a discrete finger
//! search (fingers.rs) and refines the best by LM (solver.rs). Every result is judged against the
//! silhouettes (judge.rs): a fit that disagrees is lost, a finger no camera sees is unobserved.
//! Tracking (tracking.rs) fits each frame from a prediction and searches harder on a loss.
//!
//! Methods, side by side:
//! - `Thesis`: the thesis's own — forces on surface points outside the outer model,
//!   perpendicular to their link, summed into torques; each joint turns by Δα = 4° → 2° → 1°,
//!   stopping at its range limit or when its torque direction oscillates; coarse-to-fine with
//!   lattice edge midpoints inside the inner model pushed outwards first.
//! - `LmVoxels` (the previous default): the same two conditions as least-squares residuals
//!   (distance of surface points outside the outer model, depth of lattice edge midpoints inside
//!   the inner model) plus voxel coverage, minimised by Levenberg–Marquardt with exact kinematic
//!   derivatives and the distance field's directions.
//! - `Lm` (default): silhouette consistency in 2-D in every view, no fingers through each other,
//!   by the same Levenberg–Marquardt; the voxel model only says where to look.
//!
//! The voxel model comes in through [`VoxelField`], so this crate needs no carving code and tests
//! can drive it with an exact field.

// Residual and column loops index several parallel arrays at once; written out on purpose.
#![allow(clippy::needless_range_loop)]

pub mod collision;
pub mod consistency;
pub mod context;
pub mod coverage;
pub mod distance_transform;
pub mod fingers;
pub mod fitter;
pub mod forearm;
pub mod init;
pub mod judge;
pub mod kinematics;
pub mod prior;
pub mod samples;
pub mod search;
pub mod shape;
pub mod silhouette;
pub mod silhouette_cost;
pub mod solver;
pub mod surface;
pub mod thesis;
pub mod tracking;
pub mod voxel_cost;
pub mod voxels;

use handclay_geometry::hand::HandPose;
use handclay_geometry::Point;
use nalgebra::Vector3;

/// What fitting needs of a voxel model, in world mm.
pub trait VoxelField: Sync {
    /// Distance from `p` to the outer model (0 inside it) and the unit direction towards it.
    fn outer(&self, p: &Point) -> (f64, Vector3<f64>);
    /// Depth of `p` inside the inner model (0 outside it) and the unit outward direction.
    fn inner(&self, p: &Point) -> (f64, Vector3<f64>);
    /// Side of the finest cell (mm).
    fn cell(&self) -> f64;
    /// Centroid and number of cells of the inner model (None when it is empty).
    fn inner_centroid(&self) -> Option<(Point, usize)>;
    /// Second moments of the inner model about its centroid (for the initial pose).
    fn inner_covariance(&self) -> Option<nalgebra::Matrix3<f64>>;
    /// Points spread through the inner model (a few mm apart) for the coverage term.
    fn inner_samples(&self) -> &[Point];
}

/// What one frame gives the fit: the voxel model and, optionally, the silhouettes it came from.
#[derive(Clone, Copy)]
pub struct Observation<'a> {
    pub field: &'a dyn VoxelField,
    pub silhouettes: Option<&'a silhouette::Silhouettes>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The thesis's force/torque method, coarse then fine.
    Thesis,
    /// The thesis's method, fine stage only (§3.4, before §4.4).
    ThesisFine,
    /// Levenberg–Marquardt on silhouette consistency in every view (the default).
    Lm,
    /// Levenberg–Marquardt on the voxel model, coarse and fine residuals together.
    LmVoxels,
    /// Levenberg–Marquardt on the voxel model, fine residuals only.
    LmVoxelsFine,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Thesis => "thesis",
            Method::ThesisFine => "thesis-fine",
            Method::Lm => "lm",
            Method::LmVoxels => "lm-voxels",
            Method::LmVoxelsFine => "lm-voxels-fine",
        }
    }

    pub const ALL: [Method; 5] = [
        Method::Thesis,
        Method::ThesisFine,
        Method::Lm,
        Method::LmVoxels,
        Method::LmVoxelsFine,
    ];

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s || (s == "coarse-fine" && *m == Method::LmVoxels))
    }

    /// Whether the voxel methods run the thesis's coarse stage (lattice midpoints).
    pub fn coarse(&self) -> bool {
        matches!(self, Method::Thesis | Method::LmVoxels)
    }

    /// Whether the method fits the voxel model (rather than the silhouettes).
    pub fn voxels(&self) -> bool {
        !matches!(self, Method::Lm)
    }
}

/// A tracking frame's local fit: its start (the prediction) is near, so the exact objective
/// alone, a few steps (`eval track`: 0.47 mm median at 15°/frame with 6, 0.79 with 3).
pub const TRACKING_COARSE_ITERATIONS: usize = 0;
pub const TRACKING_FINE_ITERATIONS: usize = 6;

#[derive(Clone, Debug)]
pub struct FitOptions {
    pub method: Method,
    /// Fit the wrist's 6 DOF too.
    pub fit_wrist: bool,
    /// LM: fit the joints with the wrist held before freeing it (robust far from the answer;
    /// costs a second solve).
    pub hold_wrist_first: bool,
    /// Iteration cap (LM steps, or thesis sweeps over all joints).
    pub max_iterations: usize,
    /// lm: LM iterations on the coarse silhouette objective, then on the exact one, of a local
    /// fit (tracking sets them low: its start is near).
    pub coarse_iterations: usize,
    pub fine_iterations: usize,
    /// Subdivision level of the fine stage's surface points.
    pub fine_level: usize,
    /// lm-voxels only: also pull the model towards inner-model samples it leaves unexplained.
    pub coverage: bool,
    /// Test each trusted silhouette fit against the hand's shape (`Lost::ModelMismatch`):
    /// one evaluation more per fit. On by default with `lm`.
    pub shape_check: bool,
    /// Search the fingers rather than start them where the start has them (for a start far
    /// from the answer; tracking leaves it off): lm runs the finger search with the start's
    /// wrist, lm-voxels restarts each finger bent further and keeps the best.
    pub multistart: bool,
    /// The workspace, a cube (centre, side in mm): a pose whose hand has its centre outside it
    /// is lost (`Lost::OutsideWorkspace`). None: anywhere. Default: [`default_workspace`].
    pub workspace: Option<([f64; 3], f64)>,
}

/// The carving cube the rig and `eval` carve (`CarveConfig::default`, 512 mm about the
/// origin): beyond it no voxels are carved, so no search could find the hand there either.
pub fn default_workspace() -> ([f64; 3], f64) {
    let c = handclay_carve::CarveConfig::default();
    (c.centre, c.side)
}

impl FitOptions {
    /// The options of tracking with `method`: each frame starts from a prediction, so no
    /// search, no held-wrist stage, and few LM steps (a loss still triggers the searches:
    /// `Tracker::step`).
    pub fn tracking(method: Method) -> Self {
        FitOptions {
            method,
            multistart: false,
            hold_wrist_first: false,
            coarse_iterations: TRACKING_COARSE_ITERATIONS,
            fine_iterations: TRACKING_FINE_ITERATIONS,
            ..FitOptions::default()
        }
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            method: Method::Lm,
            fit_wrist: true,
            hold_wrist_first: true,
            max_iterations: 60,
            coarse_iterations: 40,
            fine_iterations: 40,
            fine_level: 1,
            coverage: true,
            shape_check: true,
            multistart: false,
            workspace: Some(default_workspace()),
        }
    }
}

/// Why a fit is not trusted.
#[derive(Clone, Debug, PartialEq)]
pub enum Lost {
    /// The voxel model is empty (no hand, or the silhouettes did not agree).
    EmptyModel,
    /// Too much of the fitted surface lies outside the outer model.
    PoorFit {
        outside_fraction: f64,
        mean_outside_mm: f64,
    },
    /// Too much of the voxel model is far from the fitted hand (not a hand, or not this pose).
    Unexplained { fraction: f64 },
    /// The solver produced a non-finite pose.
    NotFinite,
    /// The fitted hand does not match the silhouettes: worst view's share of silhouette pixels
    /// it leaves unexplained, and of its own pixels outside the silhouette.
    Mismatch { unexplained: f64, spurious: f64 },
    /// No trusted pose: the hand is being searched for (bounded tracking, `Tracker::step_local`).
    Searching,
    /// The hand is leaving the cameras' views: beside the view that sees most of it, the
    /// others see only this share of it (below `judge::OTHER_VIEWS_SHARE`). From one view its
    /// depth is not known, however well the pose matches that view.
    OutOfView { others: f64 },
    /// The hand's centre (mean of its keypoints) lies this far (mm) outside the workspace
    /// (`FitOptions::workspace`): the rig carves nothing there, and views that far off are
    /// not what its accuracy was measured in.
    OutsideWorkspace { mm: f64 },
    /// The silhouette of camera `camera` (its index in the rig) fills its whole image:
    /// whatever is there, the view cannot tell where a hand is (an inverted or blank-white
    /// mask, or something on the lens).
    WholeView { camera: usize },
    /// Only `present` of the rig's `cameras` have an image this frame (the others are
    /// unplugged): one view cannot place a hand in depth, so none is fitted.
    TooFewViews { present: usize, cameras: usize },
    /// The pose agrees with the silhouettes, but the hand model does not fit this hand: a
    /// plausible other hand (the shape the silhouettes ask for), with the pose refitted, would
    /// put the joints `shift_mm` away on average (`shape::evidence::MISMATCH_SHIFT_MM`). The
    /// pose is followed (a tracker keeps it; the online calibration learns from it) but not
    /// trusted.
    ModelMismatch { shift_mm: f64 },
}

impl Lost {
    /// Whether the pose still follows the hand (only the hand's model is in doubt): a tracker
    /// continues from it, though it is not trusted.
    pub fn followable(this: &Option<Lost>) -> bool {
        matches!(this, None | Some(Lost::ModelMismatch { .. }))
    }
}

impl std::fmt::Display for Lost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lost::EmptyModel => write!(f, "lost: nothing seen"),
            Lost::PoorFit {
                outside_fraction,
                mean_outside_mm,
            } => write!(
                f,
                "lost: {:.0} % of the skin outside the voxels ({mean_outside_mm:.1} mm)",
                100.0 * outside_fraction
            ),
            Lost::Unexplained { fraction } => write!(
                f,
                "lost: {:.0} % of the voxels unexplained",
                100.0 * fraction
            ),
            Lost::NotFinite => write!(f, "lost: not a number"),
            Lost::Searching => write!(f, "lost: searching"),
            Lost::OutOfView { others } => write!(
                f,
                "lost: out of view: beside the camera that sees most of the hand, the others see \
                 {:.0} % of it ({:.0} % needed to place it)",
                100.0 * others,
                100.0 * judge::OTHER_VIEWS_SHARE
            ),
            Lost::OutsideWorkspace { mm } => write!(
                f,
                "lost: the hand has left the workspace (its centre is {mm:.0} mm outside it)"
            ),
            Lost::WholeView { camera } => write!(
                f,
                "lost: the silhouette of camera {camera} (rig order, from 0) fills its whole \
                 image: not a hand's"
            ),
            Lost::ModelMismatch { shift_mm } => write!(
                f,
                "lost: the hand model does not fit this hand (a hand shaped as the silhouettes \
                 ask would move the joints {shift_mm:.1} mm): calibrate it (`handclay hand \
                 calibrate`, or the rig's `[fit] calibrate_hand`)"
            ),
            Lost::TooFewViews { present, cameras } => write!(
                f,
                "lost: only {present} of {cameras} cameras have an image (2 are needed to place \
                 the hand)"
            ),
            Lost::Mismatch {
                unexplained,
                spurious,
            } => write!(
                f,
                "lost: disagrees with the silhouettes ({:.1} % unexplained, {:.1} % spurious)",
                100.0 * unexplained,
                100.0 * spurious
            ),
        }
    }
}

#[derive(Clone, Debug)]
pub struct FitResult {
    pub pose: HandPose,
    /// The LM objective at the result (½ Σ r², mm²); for the thesis's method, the same objective
    /// evaluated at its result, so methods can be compared.
    pub cost: f64,
    /// The objective's parts by name.
    pub terms: Vec<(&'static str, f64)>,
    pub iterations: usize,
    /// Per DOF (DOF_NAMES order): percentage of the surface points of the links it moves that lie
    /// inside the outer model (lm: inside every silhouette) — the thesis's convergence ratio;
    /// wrist DOF cover the whole hand.
    pub convergence: [f64; 31],
    /// Fraction of the fine-level surface points outside the outer model (lm: outside some
    /// silhouette), and their mean distance.
    pub outside_fraction: f64,
    pub mean_outside_mm: f64,
    /// Voxel methods: fraction of inner-model samples more than `fitter::UNEXPLAINED_MM` from
    /// the hand. lm: the worst view's share of silhouette pixels the hand leaves unexplained.
    pub unexplained_fraction: f64,
    /// How the fitted hand agrees with the silhouettes, per view and per chain (None without
    /// silhouettes).
    pub agreement: Option<judge::Agreement>,
    /// Per chain (thumb, index … little): whether the silhouettes see it at all. An unobserved
    /// chain's angles come from the prior or the last frame, not from the cameras.
    pub observed: [bool; 5],
    pub lost: Option<Lost>,
    /// What the silhouettes say about the hand's shape at this pose (the model-mismatch
    /// test's evidence; None when the fit does not test the shape).
    pub shape: Option<shape::evidence::ShapeEvidence>,
}

#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("the starting pose is not finite: {0}")]
    BadStart(String),
    #[error("fine level {0} is not precomputed (0..={max})", max = handclay_geometry::hand::MAX_LEVEL)]
    BadLevel(usize),
}
