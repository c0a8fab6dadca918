//! The hand's shape in the rig's summary: what fit's online calibration reached.

use serde::Serialize;

/// The online calibration's last shape, for the summary.
#[derive(Debug, Clone, Serialize)]
pub struct HandReport {
    pub version: u32,
    pub settled: bool,
    /// Frames the calibration was offered before it settled (0: not settled).
    pub settled_after_frames: u64,
    pub keyframes: u32,
    pub batches: u32,
    pub dimensions: Vec<HandDimension>,
}

#[derive(Debug, Clone, Serialize)]
pub struct HandDimension {
    pub name: &'static str,
    pub value: f64,
    pub sigma: f64,
    pub start: f64,
    pub constrained: bool,
}

impl HandReport {
    pub fn of(
        m: &handclay_ipc_types::HandShapeMsg,
        base: &handclay_config::hand::HandSpec,
    ) -> Self {
        use handclay_geometry::hand::shape::{dimensions, SHAPE_NAMES};
        let start = dimensions(base, base);
        HandReport {
            version: m.version,
            settled: m.settled != 0,
            settled_after_frames: m.settled_at,
            keyframes: m.keyframes,
            batches: m.batches,
            dimensions: (0..SHAPE_NAMES.len())
                .map(|j| HandDimension {
                    name: SHAPE_NAMES[j],
                    value: m.dimensions[j],
                    sigma: m.sigma[j],
                    start: start[j],
                    constrained: m.constrained & (1 << j) != 0,
                })
                .collect(),
        }
    }
}

/// The hand's shape the online calibration reached.
pub fn print(h: &HandReport) {
    let d = |name: &str| h.dimensions.iter().find(|d| d.name == name);
    let open: Vec<&str> = h
        .dimensions
        .iter()
        .filter(|d| !d.constrained)
        .map(|d| d.name)
        .collect();
    let fmt = |name: &str| {
        d(name)
            .map(|d| format!("{:.1} ± {:.1}", d.value, d.sigma))
            .unwrap_or_default()
    };
    println!(
        "hand: shape version {} ({}), scale {:.3} ± {:.3}; palm length {} mm, width {} mm, thickness {} mm",
        h.version,
        if h.settled {
            format!("settled after {} frames, {} keyframes", h.settled_after_frames, h.keyframes)
        } else {
            format!("not settled yet: {} keyframes, {} batches", h.keyframes, h.batches)
        },
        d("scale").map_or(f64::NAN, |d| d.value),
        d("scale").map_or(f64::NAN, |d| d.sigma),
        fmt("palm.length"),
        fmt("palm.width"),
        fmt("palm.thickness"),
    );
    let bones: Vec<String> = ["thumb", "index", "middle", "ring", "little"]
        .iter()
        .map(|c| {
            let parts: Vec<String> = ["metacarpal", "proximal", "middle", "distal"]
                .iter()
                .filter_map(|b| d(&format!("{c}.{b}")))
                .map(|d| format!("{:.1}", d.value))
                .collect();
            format!("{c} {}", parts.join("/"))
        })
        .collect();
    println!(
        "      bones (metacarpal/proximal/middle/distal mm): {}",
        bones.join(", ")
    );
    if h.settled {
        println!(
            "      not constrained by the frames (kept the hand file's proportion): {}",
            if open.is_empty() {
                "none".into()
            } else {
                open.join(", ")
            }
        );
        if open.contains(&"palm.length") {
            // Only an arm in view hides it (whole views constrain it to ~0.3 mm).
            println!(
                "      the palm's length was not seen (the forearm cut hides where it ends): it \
                 follows the scale at the hand file's proportion, and a hand of other proportions \
                 is tracked some millimetres off; calibrate it offline from frames without the \
                 arm (`handclay hand calibrate`) and pass the file (`--hand`)"
            );
        }
    }
}
