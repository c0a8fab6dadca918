//! A deliberately slow consumer for the load figures (scripts/load.sh): it attaches to a
//! running rig's frame sets and poses, takes one sample of each, holds it for `--sleep-ms`
//! (default 1000: a consumer that sleeps a second per sample), and repeats. The rig's rate must
//! not move; what this consumer misses is counted (sequence gaps) and printed when it stops.
//!
//! `cargo run --release -p handclay-ipc-types --example slow_consumer -- [--rig-id ID] [--sleep-ms MS]`

use handclay_ipc_types::{ports, running};
use std::time::{Duration, Instant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rig_id = None;
    let mut sleep_ms = 1000u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--rig-id" => rig_id = args.next(),
            "--sleep-ms" => sleep_ms = args.next().ok_or("--sleep-ms needs a value")?.parse()?,
            other => return Err(format!("unknown argument '{other}'").into()),
        }
    }
    let rig = running::find(rig_id.as_deref())?;
    let iox = ports::iox_config(&rig.run_id)?;
    let node = ports::node(
        &iox,
        &format!("{}-slow{}", rig.run_id, std::process::id()),
        true,
    )?;
    let frames = ports::frames(&node, &rig.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("frames subscriber: {e:?}"))?;
    let poses = ports::pose(&node, &rig.run_id)?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("pose subscriber: {e:?}"))?;
    let (mut taken, mut missed, mut last) = (0u64, 0u64, None::<u64>);
    let t0 = Instant::now();
    eprintln!(
        "slow consumer on rig {}: one sample per {sleep_ms} ms",
        rig.run_id
    );
    while node.wait(Duration::from_millis(10)).is_ok() && running::pid_alive(rig.pid) {
        let f = frames.receive().map_err(|e| format!("receive: {e:?}"))?;
        let p = poses.receive().map_err(|e| format!("receive: {e:?}"))?;
        if let Some(f) = &f {
            let seq = f.user_header().sequence;
            if let Some(l) = last {
                missed += seq.saturating_sub(l + 1);
            }
            last = Some(seq);
            taken += 1;
        }
        if f.is_some() || p.is_some() {
            // Holding the samples while "working": the worst a consumer can do to the pools.
            std::thread::sleep(Duration::from_millis(sleep_ms));
        }
    }
    println!(
        "{{\"seconds\": {:.1}, \"frames_taken\": {taken}, \"frames_missed\": {missed}}}",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
