//! `handclay grab`: colour frame sets from a rig config's cameras to PNG files — the empty
//! frames the background model learns from, and the images `handclay calibrate` reads. The
//! same sources as the capture stage (`[capture] source = "v4l"`, or "images" to replay a
//! folder), unsegmented.

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_capture::camera::images::ImageFolderSource;
use handclay_capture::camera::source::ColourFrames;
use handclay_rig_node::config::{RigConfig, SourceKind};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args)]
#[command(after_help = "\
Writes OUT/<camera>.png for the first set and OUT/<camera>-<k>.png for set k (the layout \
`[capture.segment] background` and `handclay segment --background` read). For a target for \
`handclay calibrate`, grab one set (--frames 1) with the target in view; for background \
frames, grab several with the scene empty.")]
pub struct GrabArgs {
    /// Rig config (TOML) whose [capture] source is "v4l" (or "images").
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Frame sets to write.
    #[arg(long, default_value_t = 1)]
    pub frames: usize,
    /// Time between the sets written (ms): empty frames a little apart model the sensor
    /// noise better than consecutive ones.
    #[arg(long, default_value_t = 200)]
    pub interval_ms: u64,
    /// Give up after this long without a complete set (s).
    #[arg(long, default_value_t = 10.0)]
    pub timeout: f64,
}

pub fn run(a: GrabArgs) -> Result<()> {
    if a.frames == 0 {
        bail!("--frames 0: expected at least one set");
    }
    if !(a.timeout.is_finite() && a.timeout > 0.0) {
        bail!("--timeout {}: expected seconds > 0", a.timeout);
    }
    let cfg = RigConfig::load(&a.config)?;
    let cams = cfg.cameras()?;
    let mut frames: Box<dyn ColourFrames> = match cfg.capture.source {
        SourceKind::V4l => {
            let (rig, notes) = cfg.capture.v4l.open(&cams)?;
            for n in notes {
                eprintln!("grab: {n}");
            }
            Box::new(rig)
        }
        SourceKind::Images => Box::new(ImageFolderSource::open(
            cfg.capture.folder.as_deref().context("capture.folder")?,
            &cams,
        )?),
        other => bail!(
            "{}: [capture] source = {other:?} has no camera images to grab (expected \"v4l\" \
             or \"images\")",
            a.config.display()
        ),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let timeout = Duration::from_secs_f64(a.timeout);
    let mut written = 0;
    let mut last_set = Instant::now();
    while written < a.frames {
        let Some(set) = frames.next_images()? else {
            if last_set.elapsed() > timeout {
                bail!(
                    "no complete frame set for {:.1} s ({written} of {} written)",
                    a.timeout,
                    a.frames
                );
            }
            continue;
        };
        for (cam, img) in cams.iter().zip(&set.images) {
            let Some(img) = img else {
                bail!("camera '{}' is gone (unplugged?)", cam.name);
            };
            let name = match written {
                0 => format!("{}.png", cam.name),
                k => format!("{}-{k}.png", cam.name),
            };
            img.write_png(&a.out.join(name))?;
        }
        written += 1;
        last_set = Instant::now();
        frames.seek(set.index + 1);
        if written < a.frames {
            std::thread::sleep(Duration::from_millis(a.interval_ms));
        }
    }
    println!(
        "{written} frame set(s) of {} cameras in {}",
        cams.len(),
        a.out.display()
    );
    Ok(())
}
