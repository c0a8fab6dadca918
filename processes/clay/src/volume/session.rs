//! Save and load of a volumetric clay: a first line naming the format, a JSON line with the
//! config, the grid's box and the wheel, then the grid's distances as little-endian f32 and an
//! FNV-1a of everything before it. Binary, because the grid is ~1.7 M points (~7 MB; JSON
//! would be three times that and slow); exact, so a loaded clay steps as the saved one would.

use super::grid::Grid;
use super::VolumeClay;
use crate::config::ClayConfig;
use crate::ClayError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The first line of a volumetric clay's session.
pub const MAGIC: &[u8] = b"handclay-volume-clay 1\n";
/// Grid points a session may hold (a 2 GB grid is a damaged file, not a clay).
const MAX_POINTS: usize = 1 << 28;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Head {
    config: ClayConfig,
    origin: [f64; 3],
    h: f64,
    n: [usize; 3],
    wheel_deg_per_step: f64,
    wheel_axis: [f64; 2],
    angle_deg: f64,
    owed_mm3: f64,
    start_volume: f64,
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Whether `bytes` start as a volumetric clay's session.
pub fn is_volume(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

pub fn to_bytes(clay: &VolumeClay) -> Vec<u8> {
    let g = &clay.grid;
    let head = Head {
        config: clay.config.clone(),
        origin: [g.origin.x, g.origin.y, g.origin.z],
        h: g.h,
        n: g.n,
        wheel_deg_per_step: clay.wheel_deg_per_step,
        wheel_axis: clay.wheel_axis,
        angle_deg: clay.angle_deg,
        owed_mm3: clay.owed_mm3,
        start_volume: clay.start_volume,
    };
    let mut b = Vec::with_capacity(MAGIC.len() + 4096 + 4 * g.phi.len() + 8);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(
        serde_json::to_string(&head)
            .expect("a volume head serialises")
            .as_bytes(),
    );
    b.push(b'\n');
    for v in &g.phi {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let sum = fnv(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

pub fn save(clay: &VolumeClay, path: &Path) -> Result<(), ClayError> {
    std::fs::write(path, to_bytes(clay)).map_err(|e| ClayError::io(path, e))
}

pub fn load(path: &Path) -> Result<VolumeClay, ClayError> {
    let bytes = std::fs::read(path).map_err(|e| ClayError::io(path, e))?;
    from_bytes(&bytes, &path.display().to_string())
}

pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<VolumeClay, ClayError> {
    let err = |msg: String| ClayError::Session {
        path: origin.to_string(),
        msg,
    };
    let body = bytes
        .strip_prefix(MAGIC)
        .ok_or_else(|| err("not a volumetric clay (no 'handclay-volume-clay 1' line)".into()))?;
    let eol = body
        .iter()
        .position(|&c| c == b'\n')
        .ok_or_else(|| err("no header line".into()))?;
    let head: Head = serde_json::from_slice(&body[..eol]).map_err(|e| err(e.to_string()))?;
    head.config
        .validate(origin)
        .map_err(|e| err(format!("its config: {e}")))?;
    head.config.sdf.validate().map_err(err)?;
    let points = head
        .n
        .iter()
        .try_fold(1usize, |a, &n| (n >= 3).then(|| a.checked_mul(n)).flatten())
        .filter(|&p| p <= MAX_POINTS)
        .ok_or_else(|| err(format!("grid of {:?} points: expected 3 to 2^28", head.n)))?;
    let data = &body[eol + 1..];
    if data.len() != 4 * points + 8 {
        return Err(err(format!(
            "{} bytes of distances for {points} points: expected {} (a torn file?)",
            data.len().saturating_sub(8),
            4 * points
        )));
    }
    let sum_at = bytes.len() - 8;
    if fnv(&bytes[..sum_at]) != u64::from_le_bytes(bytes[sum_at..].try_into().unwrap()) {
        return Err(err("checksum mismatch (a damaged file)".into()));
    }
    let phi: Vec<f32> = data[..4 * points]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !phi.iter().all(|v| v.is_finite())
        || !finite(&head.origin)
        || !finite(&[
            head.h,
            head.wheel_deg_per_step,
            head.angle_deg,
            head.owed_mm3,
            head.start_volume,
        ])
        || !finite(&head.wheel_axis)
        || head.h <= 0.0
    {
        return Err(err("a distance or a figure is not finite".into()));
    }
    let grid = Grid {
        origin: head.origin.into(),
        h: head.h,
        n: head.n,
        phi,
    };
    let mut clay = VolumeClay::from_grid(head.config, grid, head.wheel_axis);
    clay.wheel_deg_per_step = head.wheel_deg_per_step;
    clay.angle_deg = head.angle_deg;
    clay.owed_mm3 = head.owed_mm3;
    clay.start_volume = head.start_volume;
    Ok(clay)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::Primitive;
    use handclay_geometry::mesh::Point;

    fn sculpted() -> VolumeClay {
        let mut c = VolumeClay::new(ClayConfig::default()).unwrap();
        c.wheel_deg_per_step = 1.5;
        let top = c.config.lattice.centre[2] + c.config.lattice.half_size;
        let at = |x: f64, z: f64| Primitive::Sphere {
            c: Point::new(x, 0.0, z),
            r: 6.0,
        };
        let first = c.step(&[at(-20.0, top + 8.0)], &[at(-10.0, top - 3.0)]);
        let second = c.step(&[at(-10.0, top - 3.0)], &[at(10.0, top - 3.0)]);
        let cut = first.unwrap().points_cut + second.unwrap().points_cut;
        assert!(cut > 0, "the steps sculpt");
        c
    }

    #[test]
    fn a_loaded_clay_is_the_saved_one_and_steps_the_same() {
        let mut a = sculpted();
        let mut b = from_bytes(&to_bytes(&a), "test").unwrap();
        assert_eq!(a.fingerprint(), b.fingerprint());
        let top = a.config.lattice.centre[2] + a.config.lattice.half_size;
        let s = |x: f64| Primitive::Sphere {
            c: Point::new(x, 5.0, top - 2.0),
            r: 5.0,
        };
        a.step(&[s(0.0)], &[s(15.0)]).unwrap();
        b.step(&[s(0.0)], &[s(15.0)]).unwrap();
        assert_eq!(a.fingerprint(), b.fingerprint());
        assert_eq!(a.volume(), b.volume());
    }

    #[test]
    fn a_torn_or_damaged_session_is_refused_with_a_reason() {
        let bytes = to_bytes(&sculpted());
        let torn = from_bytes(&bytes[..bytes.len() - 100], "torn").unwrap_err();
        assert!(torn.to_string().contains("torn"), "{torn}");
        let mut bad = bytes.clone();
        let at = bad.len() / 2;
        bad[at] ^= 0x40;
        let e = from_bytes(&bad, "bad").unwrap_err();
        assert!(e.to_string().contains("checksum"), "{e}");
        assert!(from_bytes(b"{\"format\":1}", "json").is_err());
    }
}
