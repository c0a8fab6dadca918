//! `handclay fit --start FILE`: a starting pose from a truth.json of `handclay sim`, the output
//! of `handclay fit --json` (one document, or JSON Lines of a sequence), or a pose TOML.

use anyhow::{bail, Context, Result};
use handclay_config::pose::{dof_index, PoseEntry, PoseFile, DOF_NAMES};
use handclay_geometry::hand::{HandModel, HandPose};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Start files are poses, not data sets: anything larger is not one.
const MAX_START_BYTES: u64 = 16 << 20;

/// The starting pose in `path`; `name` picks a pose of a TOML or a frame of JSON Lines.
pub fn load(path: &Path, name: Option<&str>, model: &HandModel) -> Result<HandPose> {
    let what = || format!("--start {}", path.display());
    let len = std::fs::metadata(path)
        .with_context(|| format!("{}: cannot read it", what()))?
        .len();
    if len > MAX_START_BYTES {
        bail!(
            "{}: {len} bytes is not a pose file (at most {MAX_START_BYTES})",
            what()
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: reading it", what()))?;
    let is_json = text.trim_start().starts_with('{');
    let entry = if is_json {
        json_entry(&text, name).with_context(what)?
    } else {
        toml_entry(&text, &path.display().to_string(), name).with_context(what)?
    };
    let pose = HandPose::from_entry(&model.spec, &entry, model.coupled);
    pose.check(&model.ranges)
        .with_context(|| format!("{}: pose '{}'", what(), entry.name))?;
    Ok(pose)
}

/// A pose TOML's only pose, or the one `name` names (its errors name file and key: a `nan`
/// value is refused by the pose file's own parser).
fn toml_entry(text: &str, origin: &str, name: Option<&str>) -> Result<PoseEntry> {
    let file = PoseFile::parse(text, origin)?;
    let names = || {
        file.pose
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match name {
        Some(n) => file
            .get(n)
            .cloned()
            .with_context(|| format!("no pose '{n}' in it (it has: {})", names())),
        None if file.pose.len() == 1 => Ok(file.pose[0].clone()),
        None => bail!(
            "it has {} poses ({}): pick one with --start-pose NAME",
            file.pose.len(),
            names()
        ),
    }
}

/// The "dof" object of a JSON document: the last of JSON Lines, or the one whose "frame" is
/// `name`.
fn json_entry(text: &str, name: Option<&str>) -> Result<PoseEntry> {
    let mut docs = Vec::new();
    for doc in serde_json::Deserializer::from_str(text).into_iter::<Value>() {
        match doc {
            Ok(d) => docs.push(d),
            // JSON has no NaN or infinity: a writer that emits them anyway made this file,
            // and the key is what to name.
            Err(e) => match non_finite_key(text) {
                Some((key, token)) => {
                    bail!("\"{key}\": {token} is not a number (a pose needs finite values)")
                }
                None => return Err(e).context("not valid JSON"),
            },
        }
    }
    let doc = match name {
        Some(n) => docs
            .iter()
            .find(|d| d["frame"].as_str() == Some(n))
            .with_context(|| format!("no frame \"{n}\" in it"))?,
        None => docs.last().context("no JSON document in it")?,
    };
    let Some(dof) = doc.get("dof").and_then(Value::as_object) else {
        bail!(
            "no \"dof\" object of joint values (expected a truth.json of `handclay sim` or the \
             output of `handclay fit --json`)"
        );
    };
    let mut values = BTreeMap::new();
    for (key, v) in dof {
        if dof_index(key).is_none() {
            bail!(
                "\"dof\".\"{key}\": unknown joint; expected one of: {}",
                DOF_NAMES.join(", ")
            );
        }
        let Some(x) = v.as_f64().filter(|x| x.is_finite()) else {
            bail!(
                "\"dof\".\"{key}\": {v} is not a number (a pose needs finite values; a NaN \
                 written by a JSON encoder becomes null)"
            );
        };
        values.insert(key.clone(), x);
    }
    let name = doc["frame"]
        .as_str()
        .or(doc["pose"].as_str())
        .unwrap_or("start")
        .to_string();
    Ok(PoseEntry {
        name,
        note: None,
        values,
    })
}

/// The key of the first `"key": NaN` (or Infinity, inf, nan, signed) in not-quite-JSON text,
/// with the token.
fn non_finite_key(text: &str) -> Option<(String, String)> {
    let mut from = 0;
    while let Some(off) = text[from..].find(':') {
        let colon = from + off;
        from = colon + 1;
        let token: String = text[colon + 1..]
            .trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '+' | '.'))
            .collect();
        let bare = token.trim_start_matches(['-', '+']).to_ascii_lowercase();
        if !matches!(bare.as_str(), "nan" | "inf" | "infinity") {
            continue;
        }
        let key = text[..colon].trim_end().strip_suffix('"')?;
        let open = key.rfind('"')?;
        return Some((key[open + 1..].to_string(), token));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_in_not_quite_json_is_named_by_its_key() {
        let text = "{\"dof\": {\"index_pip\": 1.0, \"middle_pip\": NaN}}";
        assert_eq!(
            non_finite_key(text),
            Some(("middle_pip".into(), "NaN".into()))
        );
        assert_eq!(
            non_finite_key("{\"a\": -Infinity}"),
            Some(("a".into(), "-Infinity".into()))
        );
        assert_eq!(non_finite_key("{\"a\": \"x: nana\"}"), None);
        let e = json_entry(text, None).unwrap_err().to_string();
        assert!(e.contains("middle_pip") && e.contains("NaN"), "{e}");
    }

    #[test]
    fn json_lines_give_their_last_frame_or_the_one_named() {
        let text = "{\"frame\": \"0000\", \"dof\": {\"index_pip\": 1.0}}\n\
                    {\"frame\": \"0001\", \"dof\": {\"index_pip\": 2.0}}\n";
        let last = json_entry(text, None).unwrap();
        assert_eq!(last.values["index_pip"], 2.0);
        assert_eq!(
            json_entry(text, Some("0000")).unwrap().values["index_pip"],
            1.0
        );
        assert!(json_entry(text, Some("7")).is_err());
        let null = json_entry("{\"dof\": {\"ring_dip\": null}}", None)
            .unwrap_err()
            .to_string();
        assert!(null.contains("ring_dip"), "{null}");
    }
}
