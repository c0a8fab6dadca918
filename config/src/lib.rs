//! handclay's file formats. Every format rejects unknown keys, and every error names the file
//! and what was expected. The shipped defaults are embedded so the binary runs with no files.

pub mod hand;
pub mod pose;
pub mod rig;
pub mod target;

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}: {err}")]
    Toml { path: String, err: toml::de::Error },
    #[error("{path}: {key}: {msg}")]
    Invalid {
        path: String,
        key: String,
        msg: String,
    },
}

impl ConfigError {
    pub fn invalid(path: &str, key: impl Into<String>, msg: impl Into<String>) -> Self {
        ConfigError::Invalid {
            path: path.to_string(),
            key: key.into(),
            msg: msg.into(),
        }
    }
}

/// Reads and parses a TOML file; `origin` names it in errors.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|err| ConfigError::Toml {
        path: origin.to_string(),
        err,
    })
}

/// Largest file [`read_text`] reads: config files are kilobytes, and a path naming a device
/// (`/dev/zero`) or a recording by mistake must be an error, not all of memory.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let io = |err| ConfigError::Io {
        path: path.display().to_string(),
        err,
    };
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_TEXT_BYTES + 1).read_to_string(&mut text))
        .map_err(io)?;
    if text.len() as u64 > MAX_TEXT_BYTES {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than {} MiB: not a config file",
                MAX_TEXT_BYTES >> 20
            ),
        )));
    }
    Ok(text)
}

/// Shipped data files, embedded at build time (`embedded:NAME` in messages).
pub mod embedded {
    pub const HAND: &str = include_str!("../hands/adult.toml");
    pub const THESIS_POSES: &str = include_str!("../poses/thesis.toml");
    pub const RIG_THESIS4: &str = include_str!("../rigs/thesis4.toml");
    pub const MANIPULATION: &str = include_str!("../sequences/manipulation.toml");

    /// Shipped rigs by name, for `--rig NAME` without a path.
    pub fn rig(name: &str) -> Option<&'static str> {
        RIGS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    pub const RIGS: &[(&str, &str)] = &[
        ("thesis4", include_str!("../rigs/thesis4.toml")),
        ("ortho3", include_str!("../rigs/ortho3.toml")),
        ("poly4", include_str!("../rigs/poly4.toml")),
        ("poly6", include_str!("../rigs/poly6.toml")),
        ("poly8", include_str!("../rigs/poly8.toml")),
        ("poly12", include_str!("../rigs/poly12.toml")),
        ("poly20", include_str!("../rigs/poly20.toml")),
        ("fourth01", include_str!("../rigs/fourth01.toml")),
        ("fourth02", include_str!("../rigs/fourth02.toml")),
        ("fourth03", include_str!("../rigs/fourth03.toml")),
        ("fourth04", include_str!("../rigs/fourth04.toml")),
        ("fourth05", include_str!("../rigs/fourth05.toml")),
        ("fourth06", include_str!("../rigs/fourth06.toml")),
        ("fourth07", include_str!("../rigs/fourth07.toml")),
        ("fourth08", include_str!("../rigs/fourth08.toml")),
        ("fourth09", include_str!("../rigs/fourth09.toml")),
        ("fourth10", include_str!("../rigs/fourth10.toml")),
        ("fourth11", include_str!("../rigs/fourth11.toml")),
        ("fourth12", include_str!("../rigs/fourth12.toml")),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endless_files_are_refused_not_read() {
        // A rig config's `cameras = "/dev/zero"` read until memory ran out (fuzzing's path
        // replacements). Reading stops one byte past the limit.
        let e = read_text(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("larger than 16 MiB"),
            "{e}"
        );
        assert!(read_text(Path::new("/")).is_err());
        assert_eq!(read_text(Path::new("/dev/null")).unwrap(), "");
    }
}
