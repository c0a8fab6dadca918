//! Meshes read back for checking (`handclay clay check`): OBJ (tobj), PLY (ply-rs, ASCII or
//! binary, any numeric type) and binary or ASCII STL (stl_io, identical corners merged) into
//! the polygons `handclay_geometry::solid` checks — any exporter's file, not only ours.

use crate::export::Format;
use crate::ClayError;
use handclay_geometry::solid::Polygons;
use handclay_geometry::Point;
use std::path::Path;

/// The mesh in `path`, its format from the extension (obj, ply, stl).
pub fn read(path: &Path) -> Result<Polygons, ClayError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .and_then(Format::parse)
        .ok_or_else(|| ClayError::io(path, "not a .obj, .ply or .stl file"))?;
    let bad = |e: &dyn std::fmt::Display| ClayError::io(path, e);
    match ext {
        Format::Obj => {
            let opts = tobj::LoadOptions {
                single_index: true,
                ..Default::default()
            };
            let (models, _) = tobj::load_obj(path, &opts).map_err(|e| bad(&e))?;
            let mut out = Polygons::default();
            for m in models {
                let m = m.mesh;
                let base = out.positions.len() as u32;
                out.positions.extend(
                    m.positions
                        .chunks_exact(3)
                        .map(|v| Point::new(v[0] as f64, v[1] as f64, v[2] as f64)),
                );
                // No arities: every face a triangle.
                let arities = if m.face_arities.is_empty() {
                    vec![3; m.indices.len() / 3]
                } else {
                    m.face_arities
                };
                let mut at = 0;
                for a in arities {
                    let a = a as usize;
                    let Some(f) = m.indices.get(at..at + a) else {
                        return Err(bad(&"a face runs past the index list"));
                    };
                    out.faces.push(f.iter().map(|i| i + base).collect());
                    at += a;
                }
            }
            Ok(out)
        }
        Format::Ply => {
            use ply_rs::ply::Property;
            let mut f = std::fs::File::open(path).map_err(|e| bad(&e))?;
            let ply = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new()
                .read_ply(&mut f)
                .map_err(|e| bad(&e))?;
            let num = |p: &Property| -> Option<f64> {
                Some(match *p {
                    Property::Float(v) => v as f64,
                    Property::Double(v) => v,
                    Property::Int(v) => v as f64,
                    Property::UInt(v) => v as f64,
                    Property::Short(v) => v as f64,
                    Property::UShort(v) => v as f64,
                    Property::Char(v) => v as f64,
                    Property::UChar(v) => v as f64,
                    _ => return None,
                })
            };
            let list = |p: &Property| -> Option<Vec<u32>> {
                Some(match p {
                    Property::ListInt(v) => v.iter().map(|&i| i.max(-1) as u32).collect(),
                    Property::ListUInt(v) => v.clone(),
                    Property::ListShort(v) => v.iter().map(|&i| i.max(-1) as u32).collect(),
                    Property::ListUShort(v) => v.iter().map(|&i| i as u32).collect(),
                    Property::ListUChar(v) => v.iter().map(|&i| i as u32).collect(),
                    Property::ListChar(v) => v.iter().map(|&i| i.max(-1) as u32).collect(),
                    _ => return None,
                })
            };
            let mut out = Polygons::default();
            for e in ply.payload.get("vertex").into_iter().flatten() {
                let c = ["x", "y", "z"].map(|k| e.get(k).and_then(num));
                let [Some(x), Some(y), Some(z)] = c else {
                    return Err(bad(&"a vertex without numeric x, y and z"));
                };
                out.positions.push(Point::new(x, y, z));
            }
            for e in ply.payload.get("face").into_iter().flatten() {
                let f = ["vertex_indices", "vertex_index"]
                    .iter()
                    .find_map(|k| e.get(*k).and_then(list))
                    .ok_or_else(|| bad(&"a face without a vertex_indices list"))?;
                out.faces.push(f);
            }
            Ok(out)
        }
        Format::Stl => {
            let mut f = std::fs::File::open(path).map_err(|e| bad(&e))?;
            let m = stl_io::read_stl(&mut f).map_err(|e| bad(&e))?;
            Ok(Polygons {
                positions: m
                    .vertices
                    .iter()
                    .map(|v| Point::new(v[0] as f64, v[1] as f64, v[2] as f64))
                    .collect(),
                faces: m
                    .faces
                    .iter()
                    .map(|t| t.vertices.iter().map(|&i| i as u32).collect())
                    .collect(),
            })
        }
    }
}
