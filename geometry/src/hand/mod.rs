//! The skeletal hand with its Catmull–Clark skin (SEED-NOTES §2).
//!
//! Posing is forward kinematics (25 small frame products), one rigid transform per control
//! point, and one sparse mat-vec d = A p with A precomputed per subdivision level — never a
//! rebuild of the subdivision (the thesis lost its speed to exactly that, §5.5).

pub mod lattice;
pub mod motion;
pub mod pose;
pub mod random;
pub mod shape;
pub mod skeleton;
pub mod volume;

pub use lattice::Lattice;
pub use pose::{finger_dof, HandPose, PoseError, Ranges, N_DOF, WRIST_DOF};
pub use skeleton::{
    Frame, Skeleton, SkeletonPose, KEYPOINT_NAMES, LINK_NAMES, N_KEYPOINTS, N_LINKS,
};

use crate::mesh::{Point, QuadMesh};
use crate::subdivision::Subdivision;
use handclay_config::hand::HandSpec;

/// Subdivision levels precomputed for the skin.
pub const MAX_LEVEL: usize = 2;

#[derive(Clone, Debug)]
pub struct HandModel {
    pub spec: HandSpec,
    pub skeleton: Skeleton,
    pub ranges: Ranges,
    pub lattice: Lattice,
    /// subdivisions[l] has l levels (0 = the lattice itself).
    pub subdivisions: Vec<Subdivision>,
    /// Dominant link of each data point per level (the link of its largest weight).
    pub point_link: Vec<Vec<u8>>,
    /// DIP = 2/3 PIP (on by default: 27 DOF).
    pub coupled: bool,
}

/// A posed hand: skeleton, control points and the surface at one level.
#[derive(Clone, Debug)]
pub struct PosedHand {
    pub skeleton: SkeletonPose,
    pub control: Vec<Point>,
    pub level: usize,
    pub surface: Vec<Point>,
}

impl HandModel {
    pub fn new(spec: HandSpec) -> Self {
        let skeleton = Skeleton::new(&spec);
        let lattice = Lattice::build(&spec, &skeleton);
        let subdivisions: Vec<Subdivision> = (0..=MAX_LEVEL)
            .map(|l| {
                Subdivision::new(&lattice.mesh, l)
                    .expect("the generated lattice is a closed quad mesh")
            })
            .collect();
        let point_link = subdivisions
            .iter()
            .map(|s| {
                (0..s.n_points())
                    .map(|r| {
                        let (c, _) = s.matrix.row(r).fold((0u32, f64::MIN), |best, (c, w)| {
                            if w > best.1 {
                                (c, w)
                            } else {
                                best
                            }
                        });
                        lattice.link[c as usize]
                    })
                    .collect()
            })
            .collect();
        HandModel {
            ranges: Ranges::from_spec(&spec),
            spec,
            skeleton,
            lattice,
            subdivisions,
            point_link,
            coupled: true,
        }
    }

    pub fn default_adult() -> Self {
        Self::new(HandSpec::default_adult())
    }

    /// The same hand with other dimensions (a calibrated shape): the lattice's faces, and so
    /// the subdivision matrices and each point's link, do not depend on the dimensions, so
    /// they are reused; only the skeleton and the lattice's rest positions are rebuilt.
    pub fn with_spec(&self, spec: HandSpec) -> Self {
        let skeleton = Skeleton::new(&spec);
        let lattice = Lattice::build(&spec, &skeleton);
        debug_assert_eq!(lattice.mesh.faces, self.lattice.mesh.faces);
        HandModel {
            ranges: Ranges::from_spec(&spec),
            spec,
            skeleton,
            lattice,
            subdivisions: self.subdivisions.clone(),
            point_link: self.point_link.clone(),
            coupled: self.coupled,
        }
    }

    pub fn flat_pose(&self) -> HandPose {
        HandPose::flat(&self.spec)
    }

    /// Poses into reusable buffers. `level` ≤ MAX_LEVEL.
    pub fn pose_into(&self, pose: &HandPose, level: usize, out: &mut PosedHand) {
        out.skeleton = self.skeleton.pose(&pose.dof);
        self.lattice.pose_into(&out.skeleton, &mut out.control);
        out.level = level;
        self.subdivisions[level]
            .matrix
            .apply_into(&out.control, &mut out.surface);
    }

    pub fn pose(&self, pose: &HandPose, level: usize) -> PosedHand {
        let mut out = PosedHand {
            skeleton: self.skeleton.pose(&pose.dof),
            control: Vec::new(),
            level,
            surface: Vec::new(),
        };
        self.pose_into(pose, level, &mut out);
        out
    }

    pub fn faces(&self, level: usize) -> &[[u32; 4]] {
        &self.subdivisions[level].faces
    }

    /// The posed surface as a mesh.
    pub fn surface_mesh(&self, posed: &PosedHand) -> QuadMesh {
        QuadMesh {
            positions: posed.surface.clone(),
            faces: self.faces(posed.level).to_vec(),
        }
    }

    pub fn lattice_mesh(&self, posed: &PosedHand) -> QuadMesh {
        QuadMesh {
            positions: posed.control.clone(),
            faces: self.lattice.mesh.faces.clone(),
        }
    }
}
