//! `handclay carve`: octree shape-from-silhouette from PNG silhouettes.

use crate::inputs::load_rig;
use crate::preview::view_camera;
use anyhow::{Context, Result};
use clap::Args;
use handclay_carve::{boundary_mesh, mesh_centre, CarveConfig, Carver, Variant, VoxelModel};
use handclay_geometry::image::{Mask, Rgb};
use handclay_geometry::raster::{quads_to_triangles, ShadedView};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum VariantArg {
    Plain,
    Maps,
    Tables,
    Both,
    /// Summed-area tables (ours; the default).
    Sums,
    /// Summed-area tables and the projection table.
    SumsTables,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Variant {
        match v {
            VariantArg::Plain => Variant::Plain,
            VariantArg::Maps => Variant::Maps,
            VariantArg::Tables => Variant::Tables,
            VariantArg::Both => Variant::MapsTables,
            VariantArg::Sums => Variant::Sums,
            VariantArg::SumsTables => Variant::SumsTables,
        }
    }
}

#[derive(Args)]
#[command(after_help = "\
Semantics (thesis §3.3): an octant is BLACK when its projection lies inside the silhouette in \
every view, WHITE when outside in any view, GRAY otherwise; GRAY octants are split down to \
--level and stay GRAY there. Inner model = BLACK, outer model = BLACK + GRAY. Pixel convention: \
pixel (i, j) covers [i, i+1) x [j, j+1), row 0 at the top; a silhouette pixel has luminance >= 128.

Silhouettes: <camera>.png per camera, each of its camera's size (else refused, naming the file and both sizes); any PNG colour type and bit depth (luminance 0.3 R + 0.6 G + 0.1 B, composited over black by its alpha; 16-bit samples by their high byte). An all-white silhouette is refused; an all-black one empties the model (\"empty model: camera 'X' sees nothing\" on stdout, exit 0).

--out layout (little-endian): 8 bytes magic \"HCOCTRE1\"; u32 level L; u32 flags (bit 0 = \
unknown-outside); f64 x3 origin (minimum corner of the root cube, mm); f64 side (mm); u64 n; then n \
leaves of 8 bytes: u16 x, u16 y, u16 z, u8 level l, u8 color (2 BLACK, 1 GRAY). A leaf covers \
origin + [x, x+1) x [y, y+1) x [z, z+1) * side / 2^l. WHITE space has no leaves.

--dense OUT.raw: one byte per finest cell (0 WHITE, 1 GRAY, 2 BLACK), x fastest, then y, then z, over \
the outer model's bounding box (or --dense-box); OUT.json gives origin, cell size, dims and the pixel \
convention.")]
pub struct CarveArgs {
    /// Rig: a shipped rig name (see `handclay rigs list`) or a rig file.
    #[arg(long, default_value = "thesis4")]
    pub rig: String,
    /// Folder with <camera name>.png per camera of the rig.
    #[arg(long)]
    pub silhouettes: PathBuf,
    /// Finest octree level (root 512 mm: 6 = 8 mm, 7 = 4 mm, 8 = 2 mm, 9 = 1 mm, 10 = 0.5 mm).
    #[arg(long, default_value_t = 8)]
    pub level: u8,
    /// Octree file to write (layout below).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the finest cells, one byte each, and OUT.json describing them.
    #[arg(long)]
    pub dense: Option<PathBuf>,
    /// Sub-box of --dense in finest cells: x0 y0 z0 nx ny nz (default: the outer model's box).
    #[arg(long, num_args = 6, value_names = ["X0", "Y0", "Z0", "NX", "NY", "NZ"])]
    pub dense_box: Option<Vec<i64>>,
    /// Space projecting outside an image (or behind its camera) is unknown, not empty (§6.4.1).
    #[arg(long)]
    pub unknown_outside: bool,
    /// Shaded views of the outer (grey) and inner (dark) model through each rig camera and a
    /// perspective view, beside the silhouettes.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Root cube side (mm).
    #[arg(long, default_value_t = 512.0)]
    pub side: f64,
    /// Root cube centre (mm).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], default_values_t = [0.0, 0.0, 0.0], allow_negative_numbers = true)]
    pub centre: Vec<f64>,
    /// Carving variant (all give the same octree; see `handclay bench carve`).
    #[arg(long, value_enum, default_value = "sums")]
    pub variant: VariantArg,
}

/// `<camera>.png` of every camera in `dir`, each refused unless it is its camera's size.
pub fn read_silhouettes(
    dir: &std::path::Path,
    rig: &str,
    cams: &[handclay_geometry::camera::Camera],
) -> Result<Vec<Mask>> {
    cams.iter()
        .map(|c| {
            let p = dir.join(format!("{}.png", c.name));
            Mask::read_png_sized(&p, c.width, c.height)
                .with_context(|| format!("camera '{}' of rig {rig}", c.name))
        })
        .collect()
}

pub fn run(a: CarveArgs) -> Result<()> {
    let (rig, cams) = load_rig(&a.rig)?;
    let masks = read_silhouettes(&a.silhouettes, &rig.name, &cams)?;
    // A view that is all silhouette constrains nothing: carved, the model would be the
    // cameras' common field of view, not a hand (an inverted or blank-white mask).
    if let Some((c, _)) = cams
        .iter()
        .zip(&masks)
        .find(|(_, m)| m.count() == m.data.len())
    {
        anyhow::bail!(
            "camera '{}': {}: every pixel is inside the silhouette (all white), which would carve \
             the whole view as hand; expected a silhouette (is the mask inverted?)",
            c.name,
            a.silhouettes.join(format!("{}.png", c.name)).display()
        );
    }
    let blind: Vec<&str> = cams
        .iter()
        .zip(&masks)
        .filter(|(_, m)| m.count() == 0)
        .map(|(c, _)| c.name.as_str())
        .collect();
    let cfg = CarveConfig {
        centre: [a.centre[0], a.centre[1], a.centre[2]],
        side: a.side,
        level: a.level,
        variant: a.variant.into(),
        unknown_outside: a.unknown_outside,
        ..Default::default()
    };
    let mut carver = Carver::new(&cams, cfg.clone())?;
    let t = Instant::now();
    carver.set_silhouettes(&masks)?;
    let maps_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let mut octree = handclay_carve::Octree::default();
    let stats = carver.carve_into(&mut octree)?;
    let carve_ms = t.elapsed().as_secs_f64() * 1e3;
    std::fs::write(&a.out, octree.to_bytes())
        .with_context(|| format!("writing {}", a.out.display()))?;
    let (vin, vout) = octree.volumes();
    println!(
        "rig {} ({} cameras), level {} ({:.3} mm cells): {} BLACK + {} GRAY leaves, {} octants tested; \
inner {:.1} cm³, outer {:.1} cm³; maps {maps_ms:.2} ms, carve {carve_ms:.2} ms (first run, cold) -> {}",
        rig.name,
        cams.len(),
        a.level,
        octree.cell(),
        stats.black,
        stats.gray,
        stats.tested,
        vin / 1e3,
        vout / 1e3,
        a.out.display()
    );
    if octree.leaves.is_empty() {
        // Said on stdout: an empty model is this command's "lost", not a failure.
        if blind.is_empty() {
            println!("empty model: no space is inside every silhouette");
        } else {
            let names: Vec<String> = blind.iter().map(|n| format!("'{n}'")).collect();
            println!(
                "empty model: {} {} nothing (all-black silhouette)",
                if names.len() == 1 {
                    "camera"
                } else {
                    "cameras"
                },
                names.join(", ") + if names.len() == 1 { " sees" } else { " see" }
            );
        }
    }
    let model = VoxelModel::new(octree)?;
    if let Some(path) = &a.dense {
        let (lo, dims) = match &a.dense_box {
            Some(b) => {
                anyhow::ensure!(
                    b[3] > 0 && b[4] > 0 && b[5] > 0,
                    "--dense-box: sizes must be positive"
                );
                let cells = (b[3] * b[4] * b[5]) as u64;
                anyhow::ensure!(cells <= 1 << 31, "--dense-box: {cells} cells is too many");
                ([b[0], b[1], b[2]], [b[3] as u32, b[4] as u32, b[5] as u32])
            }
            None => (model.lo.map(|v| v as i64), model.dims),
        };
        std::fs::write(path, model.dense_bytes(lo, dims))
            .with_context(|| format!("writing {}", path.display()))?;
        let s = model.cell_size();
        let o = cfg.origin();
        let meta = json!({
            "file": path.display().to_string(),
            "encoding": "u8 per cell: 0 WHITE (empty), 1 GRAY (undecided at the finest level; outer model), 2 BLACK (inner model)",
            "order": "x fastest, then y, then z",
            "dims": dims,
            "cell_mm": s,
            "origin_mm": [o[0] + lo[0] as f64 * s, o[1] + lo[1] as f64 * s, o[2] + lo[2] as f64 * s],
            "origin_is": "minimum corner of cell (0, 0, 0); cell (x, y, z) covers origin + [x, x+1) x [y, y+1) x [z, z+1) * cell_mm",
            "first_cell_in_root_cube": lo,
            "root_cube": {"origin_mm": o, "side_mm": cfg.side, "level": a.level},
            "unknown_outside": a.unknown_outside,
            "rig": rig.name,
            "pixel_convention": "pixel (i,j) covers [i,i+1)x[j,j+1), row 0 at the top; silhouette where luminance >= 128",
        });
        let jp = path.with_extension("json");
        std::fs::write(&jp, serde_json::to_string_pretty(&meta)?)?;
        println!(
            "dense grid {:?} -> {}, {}",
            dims,
            path.display(),
            jp.display()
        );
    }
    if let Some(path) = &a.png {
        picture(&model, &cams, &masks).write_png(path)?;
        println!("views -> {}", path.display());
    }
    Ok(())
}

/// Rows: the silhouettes, the outer model (grey) and the inner model (red-brown), shaded, seen
/// through each rig camera plus one perspective view.
pub fn picture(
    model: &VoxelModel,
    cams: &[handclay_geometry::camera::Camera],
    masks: &[Mask],
) -> Rgb {
    let outer = boundary_mesh(model, false);
    let inner = boundary_mesh(model, true);
    let centre = mesh_centre(&outer).unwrap_or_else(handclay_geometry::Point::zeros);
    let mut views: Vec<handclay_geometry::camera::Camera> = cams.to_vec();
    views.push(view_camera(centre, 35.0, 40.0, 450.0));
    let mut tiles: Vec<Rgb> = masks
        .iter()
        .map(|m| Rgb::from_mask(m, [240, 240, 240], [40, 60, 110]))
        .collect();
    tiles.push(Rgb::new(cams[0].width, cams[0].height, [20, 20, 20]));
    for (mesh, color) in [(&outer, [175, 175, 185]), (&inner, [170, 80, 60])] {
        let tri = quads_to_triangles(&mesh.faces);
        for cam in &views {
            let mut v = ShadedView::new(cam, [250, 250, 245]);
            v.draw(cam, &mesh.positions, &tri, |_| color);
            tiles.push(v.image);
        }
    }
    Rgb::tile(&tiles, views.len(), 6, [20, 20, 20])
}
