//! `handclay cameras`: the V4L2 devices (/dev/video*) with driver, card, bus, formats and frame
//! sizes — what `[capture.v4l]` can use. A node that is not a streaming camera (a UVC metadata
//! node, /dev/null) is listed with the reason; `--device` probes one and refuses it.

use anyhow::{bail, Result};
use clap::Args;
use handclay_capture::camera::v4l_device::{list_devices, probe, DeviceInfo};
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "\
Formats marked * are converted by the capture stage (GREY, YUYV, MJPG, RGB3). Exit status: 0 \
for a listing (also when there is no camera), 1 when --device is not a streaming V4L2 camera.")]
pub struct CamerasArgs {
    /// Probe this device only: an error (exit 1) unless it is a V4L2 camera with VIDEO_CAPTURE
    /// and STREAMING.
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
    /// Where the video nodes are (for tests).
    #[arg(long, default_value = "/dev", hide = true)]
    pub dev_dir: PathBuf,
}

fn info_json(d: &DeviceInfo) -> serde_json::Value {
    json!({
        "path": d.path,
        "driver": d.driver,
        "card": d.card,
        "bus": d.bus,
        "version": d.version,
        "formats": d.formats.iter().map(|f| json!({
            "fourcc": f.fourcc,
            "description": f.description,
            "supported": f.supported,
            "sizes": f.sizes,
        })).collect::<Vec<_>>(),
    })
}

fn print_info(d: &DeviceInfo) {
    println!(
        "{}: {} (driver {} {}, bus {})",
        d.path, d.card, d.driver, d.version, d.bus
    );
    if d.formats.is_empty() {
        println!("    no capture formats");
    }
    for f in &d.formats {
        println!(
            "    {}{} {:24} {}",
            f.fourcc,
            if f.supported { "*" } else { " " },
            f.description,
            f.sizes.join(" ")
        );
    }
}

pub fn run(a: CamerasArgs) -> Result<()> {
    if let Some(dev) = &a.device {
        let info = match probe(dev) {
            Ok(info) => info,
            Err(e) => bail!("{}: {e}", dev.display()),
        };
        if a.json {
            println!("{}", serde_json::to_string_pretty(&info_json(&info))?);
        } else {
            print_info(&info);
        }
        return Ok(());
    }
    let nodes = list_devices(&a.dev_dir);
    let pattern = a.dev_dir.join("video*");
    let probed: Vec<(PathBuf, Result<DeviceInfo, String>)> = nodes
        .into_iter()
        .map(|p| {
            let r = probe(&p).map_err(|e| e.to_string());
            (p, r)
        })
        .collect();
    if a.json {
        let devices: Vec<_> = probed
            .iter()
            .map(|(p, r)| match r {
                Ok(info) => info_json(info),
                Err(e) => json!({"path": p.display().to_string(), "error": e}),
            })
            .collect();
        let cameras = probed.iter().filter(|(_, r)| r.is_ok()).count();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({"cameras": cameras, "devices": devices}))?
        );
        return Ok(());
    }
    if probed.is_empty() {
        println!("no cameras found ({} is empty)", pattern.display());
        return Ok(());
    }
    for (p, r) in &probed {
        match r {
            Ok(info) => print_info(info),
            Err(e) => println!("{}: not a camera: {e}", p.display()),
        }
    }
    let cameras = probed.iter().filter(|(_, r)| r.is_ok()).count();
    println!("{cameras} camera(s) of {} video nodes", probed.len());
    Ok(())
}
