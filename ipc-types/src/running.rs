//! Finding a running rig: each supervisor keeps its run folder (`$TMPDIR/handclay-RUN/`) with
//! its resolved config (`rig.toml`) and its pid (`supervisor.pid`); a rig is running while that
//! pid is alive.

use std::path::{Path, PathBuf};

pub const PID_FILE: &str = "supervisor.pid";
pub const CONFIG_FILE: &str = "rig.toml";

/// The run folder of a run id.
pub fn run_dir(run_id: &str) -> PathBuf {
    std::env::temp_dir().join(format!("handclay-{run_id}"))
}

#[derive(Clone, Debug, PartialEq)]
pub struct RunningRig {
    pub run_id: String,
    pub pid: u32,
    pub dir: PathBuf,
}

impl RunningRig {
    /// The rig's resolved config, as its processes read it.
    pub fn config_text(&self) -> std::io::Result<String> {
        std::fs::read_to_string(self.dir.join(CONFIG_FILE))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FindError {
    #[error("no running rig found (no live supervisor under {0}/handclay-*): start one with `handclay rig`")]
    None(String),
    #[error("rig '{0}' is not running (no live supervisor in {1})")]
    NotRunning(String, String),
    #[error("{} rigs are running ({}): name one with --rig-id", .0.len(), .0.join(", "))]
    Several(Vec<String>),
}

pub fn pid_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    pid > 0 && unsafe { libc::kill(pid as libc::pid_t, 0) } == 0
}

fn read_rig(dir: &Path, run_id: &str) -> Option<RunningRig> {
    let pid: u32 = std::fs::read_to_string(dir.join(PID_FILE))
        .ok()?
        .trim()
        .parse()
        .ok()?;
    pid_alive(pid).then(|| RunningRig {
        run_id: run_id.to_string(),
        pid,
        dir: dir.to_path_buf(),
    })
}

/// Every rig with a live supervisor.
pub fn running_rigs() -> Vec<RunningRig> {
    let mut v = Vec::new();
    let Ok(rd) = std::fs::read_dir(std::env::temp_dir()) else {
        return v;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if let Some(id) = name.strip_prefix("handclay-") {
            if let Some(r) = read_rig(&e.path(), id) {
                v.push(r);
            }
        }
    }
    v.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    v
}

/// The rig named, or the only one running.
pub fn find(run_id: Option<&str>) -> Result<RunningRig, FindError> {
    match run_id {
        Some(id) => read_rig(&run_dir(id), id).ok_or_else(|| {
            FindError::NotRunning(id.to_string(), run_dir(id).display().to_string())
        }),
        None => {
            let mut v = running_rigs();
            match v.len() {
                0 => Err(FindError::None(std::env::temp_dir().display().to_string())),
                1 => Ok(v.remove(0)),
                _ => Err(FindError::Several(
                    v.into_iter().map(|r| r.run_id).collect(),
                )),
            }
        }
    }
}
