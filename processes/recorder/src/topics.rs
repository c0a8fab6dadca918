//! The recording's topics, and which of them a recorder writes (`--topics`).

use std::fmt;

/// Native channels: the rig's own messages, byte for byte.
pub const FRAMES: &str = "/handclay/frames";
pub const SILHOUETTES: &str = "/handclay/silhouettes";
pub const OCTREE: &str = "/handclay/octree";
pub const POSE: &str = "/handclay/pose";
pub const CLAY_SURFACE: &str = "/handclay/clay/surface";
pub const CLAY_TOPOLOGY: &str = "/handclay/clay/topology";
pub const STATS: &str = "/handclay/stats";
/// The fit's online calibration: the hand's shape, native (with the `pose` group: what
/// replay needs beside the poses).
pub const HAND_SHAPE: &str = "/handclay/hand/shape";
/// The clay's tool and wheel as it applied them (`handclay clay set`): replay needs them.
pub const CLAY_SETTINGS: &str = "/handclay/clay/settings";
/// Each clay step's header alone (with the `pose` group): which two poses it swept between,
/// its tool and wheel, its surface's hash — replay follows the live clay by them.
pub const CLAY_STEPS: &str = "/handclay/clay/steps";

/// Foxglove channels. Cameras are `/camera/<index>`.
pub const CAMERA_PREFIX: &str = "/camera/";
pub const VOXELS: &str = "/voxels";
pub const SKELETON: &str = "/hand/skeleton";
pub const HAND_SURFACE: &str = "/hand/surface";
pub const HAND_FRAMES: &str = "/tf";
pub const JOINTS: &str = "/hand/joints";
/// The hand's calibrated dimensions as JSON (with the `hand` group).
pub const DIMENSIONS: &str = "/hand/dimensions";
pub const CLAY: &str = "/clay";

/// Groups a user selects with `--topics` (comma-separated).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Group {
    /// Native frame sets (1.2 MB each before compression: what replay needs most).
    Frames,
    Silhouettes,
    Octree,
    Pose,
    Clay,
    Stats,
    /// Foxglove camera images.
    Images,
    /// Foxglove voxel point cloud.
    Voxels,
    /// Foxglove skeleton, hand surface, joint frames and `/hand/joints`.
    Hand,
    /// Foxglove clay mesh.
    ClayScene,
}

pub const ALL_GROUPS: [Group; 10] = [
    Group::Frames,
    Group::Silhouettes,
    Group::Octree,
    Group::Pose,
    Group::Clay,
    Group::Stats,
    Group::Images,
    Group::Voxels,
    Group::Hand,
    Group::ClayScene,
];

impl Group {
    pub fn name(self) -> &'static str {
        match self {
            Group::Frames => "frames",
            Group::Silhouettes => "silhouettes",
            Group::Octree => "octree",
            Group::Pose => "pose",
            Group::Clay => "clay",
            Group::Stats => "stats",
            Group::Images => "images",
            Group::Voxels => "voxels",
            Group::Hand => "hand",
            Group::ClayScene => "clay-scene",
        }
    }
}

/// The groups a recorder writes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicSet(Vec<Group>);

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown topic group '{0}' (known: {known}; or 'all', 'default', 'native', 'foxglove')", known = ALL_GROUPS.map(|g| g.name()).join(", "))]
pub struct UnknownGroup(pub String);

impl TopicSet {
    /// Everything: what `handclay record` writes by default.
    pub fn all() -> Self {
        TopicSet(ALL_GROUPS.to_vec())
    }

    /// What `handclay record` writes by default: what replay needs (frames, poses) and what
    /// Foxglove shows; the octree, the silhouettes and the clay's every surface are left out
    /// (replay recomputes them; together they are ~3× the rest).
    pub fn recording() -> Self {
        TopicSet(vec![
            Group::Frames,
            Group::Pose,
            Group::Stats,
            Group::Images,
            Group::Voxels,
            Group::Hand,
            Group::ClayScene,
        ])
    }

    /// What the live view serves by default: Foxglove's channels, not the native bytes.
    pub fn foxglove() -> Self {
        TopicSet(vec![
            Group::Images,
            Group::Voxels,
            Group::Hand,
            Group::ClayScene,
        ])
    }

    /// A comma-separated list of group names, `all`, `native` or `foxglove`.
    pub fn parse(s: &str) -> Result<Self, UnknownGroup> {
        let mut v = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let add: Vec<Group> = match part {
                "all" => ALL_GROUPS.to_vec(),
                "default" => TopicSet::recording().0,
                "native" => ALL_GROUPS[..6].to_vec(),
                "foxglove" => TopicSet::foxglove().0,
                name => vec![*ALL_GROUPS
                    .iter()
                    .find(|g| g.name() == name)
                    .ok_or_else(|| UnknownGroup(name.to_string()))?],
            };
            for g in add {
                if !v.contains(&g) {
                    v.push(g);
                }
            }
        }
        if v.is_empty() {
            return Err(UnknownGroup(s.to_string()));
        }
        Ok(TopicSet(v))
    }

    pub fn has(&self, g: Group) -> bool {
        self.0.contains(&g)
    }

    pub fn groups(&self) -> &[Group] {
        &self.0
    }
}

impl fmt::Display for TopicSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.0.iter().map(|g| g.name()).collect();
        write!(f, "{}", names.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_sets_parse() {
        assert_eq!(TopicSet::parse("all").unwrap(), TopicSet::all());
        let s = TopicSet::parse("pose, frames,pose").unwrap();
        assert_eq!(s.groups(), &[Group::Pose, Group::Frames]);
        assert!(TopicSet::parse("native").unwrap().has(Group::Stats));
        assert!(!TopicSet::parse("native").unwrap().has(Group::Images));
        let e = TopicSet::parse("pose,bogus").unwrap_err();
        assert!(e.to_string().contains("bogus") && e.to_string().contains("frames"));
        assert!(TopicSet::parse(" , ").is_err());
    }
}
