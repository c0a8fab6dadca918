//! A calibration target in world coordinates: its faces (planar rectangles) and the four 3-D
//! corners of every marker, built from a [`TargetFile`] with its placement applied.

use super::dictionary;
use handclay_config::target::{TargetFile, MARKER_CELLS};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Reflectance of the markers' black and of the target's white (for rendering).
pub const BLACK: f64 = 0.06;
pub const WHITE: f64 = 0.88;

/// One planar face in world coordinates: the point (x, y) of the face is
/// `origin + x·right + y·up`, for 0 ≤ x ≤ width, 0 ≤ y ≤ height.
#[derive(Clone, Debug)]
pub struct TargetFace {
    pub name: String,
    pub origin: Vector3<f64>,
    pub right: Vector3<f64>,
    pub up: Vector3<f64>,
    /// Outward normal, right × up: the side the markers are printed on.
    pub normal: Vector3<f64>,
    pub width: f64,
    pub height: f64,
    /// Indices into [`Target::markers`].
    pub markers: Vec<usize>,
}

/// One marker: its dictionary id, its face, where it sits on the face, and its corners.
#[derive(Clone, Debug)]
pub struct TargetMarker {
    pub id: u32,
    pub face: usize,
    /// Centre on the face (mm, x right, y up) and side of the black square (mm).
    pub centre: (f64, f64),
    pub size: f64,
    /// World corners of the black square as seen on the face from outside: top-left,
    /// top-right, bottom-right, bottom-left.
    pub corners: [Vector3<f64>; 4],
}

#[derive(Clone, Debug)]
pub struct Target {
    pub name: String,
    pub faces: Vec<TargetFace>,
    pub markers: Vec<TargetMarker>,
}

/// R = Rz·Ry·Rx of the placement's angles in degrees (x turned first).
pub fn placement_rotation(deg: [f64; 3]) -> Matrix3<f64> {
    let [rx, ry, rz] = deg.map(f64::to_radians);
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rz)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), ry)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), rx);
    r.into_inner()
}

impl Target {
    /// The target in world coordinates. The file is validated by its parser (finite numbers,
    /// orthogonal axes, unique ids, not coplanar), so this cannot fail.
    pub fn from_file(file: &TargetFile) -> Self {
        let rot = placement_rotation(file.placement.rotation_deg);
        let shift = Vector3::from(file.placement.translation);
        let mut faces = Vec::new();
        let mut markers = Vec::new();
        for (fi, f) in file.face.iter().enumerate() {
            let (r, u, _) = f.axes();
            let right = rot * Vector3::from(r);
            let up = rot * Vector3::from(u);
            let origin = rot * Vector3::from(f.origin) + shift;
            let at = |x: f64, y: f64| origin + right * x + up * y;
            let mut ids = Vec::new();
            for m in &f.marker {
                let h = m.size / 2.0;
                let (cx, cy) = (m.centre[0], m.centre[1]);
                ids.push(markers.len());
                markers.push(TargetMarker {
                    id: m.id,
                    face: fi,
                    centre: (cx, cy),
                    size: m.size,
                    corners: [
                        at(cx - h, cy + h),
                        at(cx + h, cy + h),
                        at(cx + h, cy - h),
                        at(cx - h, cy - h),
                    ],
                });
            }
            faces.push(TargetFace {
                name: f.name.clone(),
                origin,
                right,
                up,
                normal: right.cross(&up),
                width: f.size[0],
                height: f.size[1],
                markers: ids,
            });
        }
        Target {
            name: file.name.clone(),
            faces,
            markers,
        }
    }

    pub fn marker(&self, id: u32) -> Option<&TargetMarker> {
        self.markers.iter().find(|m| m.id == id)
    }

    /// Reflectance of face `face` at its point (x, y): black border and bits, white elsewhere.
    pub fn reflectance(&self, face: usize, x: f64, y: f64) -> f64 {
        for &mi in &self.faces[face].markers {
            let m = &self.markers[mi];
            let cell = m.size / MARKER_CELLS;
            // Cell column from the left, row from the top of the black square.
            let col = (x - (m.centre.0 - m.size / 2.0)) / cell;
            let row = ((m.centre.1 + m.size / 2.0) - y) / cell;
            if !(0.0..MARKER_CELLS).contains(&col) || !(0.0..MARKER_CELLS).contains(&row) {
                continue;
            }
            let (c, r) = (col as u32, row as u32);
            if c == 0 || r == 0 || c == 5 || r == 5 {
                return BLACK;
            }
            let code = dictionary::codes().get(m.id as usize).copied().unwrap_or(0);
            let bit = (code >> ((r - 1) * 4 + (c - 1))) & 1;
            return if bit == 1 { WHITE } else { BLACK };
        }
        WHITE
    }

    /// Every marker corner in world coordinates, with its marker id and corner index.
    pub fn corners(&self) -> impl Iterator<Item = (u32, usize, Vector3<f64>)> + '_ {
        self.markers
            .iter()
            .flat_map(|m| (0..4).map(move |k| (m.id, k, m.corners[k])))
    }
}
