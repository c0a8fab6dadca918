//! A rig over camera images lit as real ones are (`sim --images --lighting real`), frames that
//! change (a sequence, not one still): the capture stage segments every frame with the
//! adaptive model, reports its cost per view and its views' confidence in the stats, and
//! learns its background again from frames of the empty scene, at the start
//! (`--relearn-background`) or on command (`handclay relearn-background`).
//!
//! The stage binaries must sit next to `handclay` (see tests/rig.rs).

mod harness;

use harness::*;
use std::path::Path;
use std::process::Command;

/// `handclay sim --images --lighting real` of `pose` through `rig` into `out`.
fn sim_lit(out: &Path, rig: &str, seed: u64, pose: &str) {
    let o = Command::new(handclay())
        .args([
            "sim",
            "--images",
            "--lighting",
            "real",
            "--rig",
            rig,
            "--pose",
            pose,
        ])
        .args(["--seed", &seed.to_string(), "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sim: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `seq/<camera>/NNNN.png`: `empty` frames of the empty scene, then each pose for `hold`
/// frames (hard links: the same image held); returns the cameras' background folder.
fn sequence(
    dir: &Path,
    rig: &str,
    poses: &[&str],
    empty: usize,
    hold: usize,
) -> std::path::PathBuf {
    let _ = std::fs::remove_dir_all(dir);
    let mut cams = Vec::new();
    for (p, pose) in poses.iter().enumerate() {
        let out = dir.join(format!("pose{p}"));
        sim_lit(&out, rig, 77, pose);
        if cams.is_empty() {
            cams = std::fs::read_dir(out.join("images"))
                .unwrap()
                .map(|e| {
                    e.unwrap()
                        .file_name()
                        .to_string_lossy()
                        .trim_end_matches(".png")
                        .to_string()
                })
                .collect();
        }
    }
    let bg = dir.join("pose0/background");
    for c in &cams {
        let cd = dir.join("seq").join(c);
        std::fs::create_dir_all(&cd).unwrap();
        let mut n = 0;
        for k in 0..empty {
            let name = match k % 3 {
                0 => format!("{c}.png"),
                j => format!("{c}-{j}.png"),
            };
            std::fs::hard_link(bg.join(name), cd.join(format!("{n:04}.png"))).unwrap();
            n += 1;
        }
        for p in 0..poses.len() {
            let img = dir.join(format!("pose{p}/images/{c}.png"));
            for _ in 0..hold {
                std::fs::hard_link(&img, cd.join(format!("{n:04}.png"))).unwrap();
                n += 1;
            }
        }
    }
    bg
}

fn config(path: &Path, folder: &Path, background: &Path, model: &str) {
    std::fs::write(
        path,
        format!(
            "[capture]\nsource = \"images\"\nfolder = \"{}\"\n\n[capture.segment]\nbackground = \"{}\"\nmodel = \"{model}\"\n\n[clay]\nenabled = false\n",
            folder.display(),
            background.display()
        ),
    )
    .unwrap();
}

#[test]
fn a_rig_over_changing_lit_images_segments_every_frame_and_relearns_its_background() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let id = run_id("lit");
    let dir = std::env::temp_dir().join(format!("{id}-scene"));
    // Each pose held 3 s: a test build finds the hand again in ~0.8 s of each, later on a
    // loaded machine (held 1 s, the tracked share swung between 8 and 27 % from run to run;
    // held 2 s, 21–29 % in four runs and then 8 % in a fresh clone's suite).
    let bg = sequence(&dir, "thesis4", &["Pose-A", "Pose-C", "Pose-E"], 6, 90);
    let cfg = std::env::temp_dir().join(format!("{id}.toml"));
    config(&cfg, &dir.join("seq"), &bg, "classic");
    let classic = json_of(spawn_rig(&id, &["--duration", "8", cfg.to_str().unwrap()]));
    let classic_tracking = classic["tracking_fraction"].as_f64().unwrap();
    config(&cfg, &dir.join("seq"), &bg, "adaptive");
    let d = json_of(spawn_rig(&id, &["--duration", "8", cfg.to_str().unwrap()]));
    let cap = &d["stages"]["capture"];
    let (sent, views) = (
        cap["sent"].as_u64().unwrap(),
        cap["segment_views"].as_u64().unwrap(),
    );
    let ms = cap["segment_ms_per_view"].as_f64().unwrap();
    let tracking = d["tracking_fraction"].as_f64().unwrap();
    eprintln!(
        "{} poses at {:.1} Hz, capture sent {sent}, dropped {}, {views} views segmented at {ms:.2} ms each, tracking {:.0} % (classic model: {:.0} %)",
        d["poses"], d["throughput_hz"].as_f64().unwrap(), cap["dropped"], tracking * 100.0, classic_tracking * 100.0
    );
    // Every frame set is segmented afresh (the frames change), four views each.
    assert!(sent >= 60, "capture sent {sent}");
    assert!(
        views >= 4 * (sent - 2),
        "{views} views for {sent} frame sets"
    );
    assert!(ms > 0.0 && ms.is_finite());
    // Measured 35–38 % in two runs of a release test build at 28 Hz with each pose held 3 s
    // (21–29 % held 2 s in four runs of these test builds at 17–23 Hz, then 8 % once); the
    // classic model on the same frames 0.
    assert!(
        tracking >= 0.1 && tracking > classic_tracking + 0.08,
        "tracking {tracking}, classic {classic_tracking}"
    );
    assert!(d["failure"].is_null(), "{}", d["failure"]);

    // A background of another scene (another seed's wall): the rig that keeps it sees junk;
    // learnt again from the sequence's first (empty) frames, it tracks as before.
    let other = dir.join("other");
    sim_lit(&other, "thesis4", 78, "flat");
    config(
        &cfg,
        &dir.join("seq"),
        &other.join("background"),
        "adaptive",
    );
    let wrong = json_of(spawn_rig(&id, &["--duration", "8", cfg.to_str().unwrap()]));
    let relearnt = json_of(spawn_rig(
        &id,
        &[
            "--duration",
            "8",
            "--relearn-background",
            cfg.to_str().unwrap(),
        ],
    ));
    let (tw, tr) = (
        wrong["tracking_fraction"].as_f64().unwrap(),
        relearnt["tracking_fraction"].as_f64().unwrap(),
    );
    eprintln!(
        "wrong background: tracking {:.0} %; relearnt at the start: {:.0} %",
        tw * 100.0,
        tr * 100.0
    );
    // Measured: relearnt 14–29 % (four runs, test builds), wrong 0 %.
    assert!(tr >= 0.1 && tr > tw + 0.08, "relearnt {tr}, wrong {tw}");

    // On command while it runs: the command reaches the rig's processes.
    let child = spawn_rig(&id, &["--duration", "3", cfg.to_str().unwrap()]);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let o = Command::new(handclay())
        .args(["relearn-background", "--rig-id", &id])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(said.contains("learnt again"), "{said}");
    // It reached the rig's processes (a node of another iceoryx2 config would reach none).
    assert!(!said.contains("(0 processes told"), "{said}");
    let d = json_of(child);
    assert!(d["failure"].is_null(), "{}", d["failure"]);

    let _ = std::fs::remove_file(&cfg);
    let _ = std::fs::remove_dir_all(&dir);
    cleanup(&id);
}
