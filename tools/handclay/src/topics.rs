//! `handclay topics`: the running rig's services — their type names, publishers, subscribers
//! and, for the streams, the rate measured over `--seconds`.

use anyhow::Result;
use clap::Args;
use handclay_ipc_types::{ports, running, service};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use serde::Serialize;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct TopicsArgs {
    /// The rig; default: the only one running.
    #[arg(long)]
    pub rig_id: Option<String>,
    /// Measure rates over this many seconds (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
pub struct Topic {
    pub service: String,
    pub pattern: String,
    /// User header and payload type names (publish-subscribe), as the ports check them.
    pub types: Vec<String>,
    pub publishers: Option<usize>,
    pub subscribers: Option<usize>,
    pub nodes: usize,
    pub rate_hz: Option<f64>,
}

/// Publishers and subscribers of a known publish-subscribe service (None for others).
fn counts(node: &Node<ports::Srv>, run: &str, name: &str) -> Option<(usize, usize)> {
    macro_rules! ports_of {
        ($factory:expr) => {{
            let f = $factory.ok()?;
            let d = f.dynamic_config();
            Some((d.number_of_publishers(), d.number_of_subscribers()))
        }};
    }
    match name {
        n if n == service::frames(run) => ports_of!(ports::frames(node, run)),
        n if n == service::pose(run) => ports_of!(ports::pose(node, run)),
        n if n == service::octree(run) => ports_of!(ports::octree(node, run)),
        n if n == service::silhouettes(run) => ports_of!(ports::silhouettes(node, run)),
        n if n == service::clay_surface(run) => ports_of!(ports::clay_surface(node, run)),
        n if n == service::clay_topology(run) => ports_of!(ports::clay_topology(node, run)),
        n if n == service::stats(run) => ports_of!(ports::stats(node, run)),
        _ => None,
    }
}

/// Rates of the frame and pose streams, from their sequence numbers over `secs`.
fn rates(node: &Node<ports::Srv>, run: &str, secs: f64) -> Result<(f64, f64)> {
    let frames = ports::frames(node, run)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("frames subscriber: {e:?}"))?;
    let poses = ports::pose(node, run)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("pose subscriber: {e:?}"))?;
    let (mut f0, mut f1, mut p0, mut p1) = (None, 0u64, None, 0u64);
    let t = Instant::now();
    while t.elapsed().as_secs_f64() < secs {
        while let Ok(Some(s)) = frames.receive() {
            f0.get_or_insert(s.user_header().sequence);
            f1 = s.user_header().sequence;
        }
        while let Ok(Some(s)) = poses.receive() {
            p0.get_or_insert(s.sequence);
            p1 = s.sequence;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let el = t.elapsed().as_secs_f64();
    let r = |a: Option<u64>, b: u64| a.map(|a| b.saturating_sub(a) as f64 / el).unwrap_or(0.0);
    Ok((r(f0, f1), r(p0, p1)))
}

pub fn run(a: TopicsArgs) -> Result<()> {
    let rig = running::find(a.rig_id.as_deref())?;
    let run = rig.run_id.as_str();
    let iox = ports::iox_config(run)?;
    let node = ports::node(&iox, &format!("{run}-topics-{}", std::process::id()), false)?;
    let mut topics = Vec::new();
    ports::Srv::list(&iox, |d| {
        let s = &d.static_details;
        let (pattern, types) = match s.messaging_pattern() {
            MessagingPattern::PublishSubscribe(p) => {
                let t = p.message_type_details();
                let mut v = vec![t.payload.type_name().to_string()];
                let h = t.user_header.type_name().to_string();
                if h != "()" {
                    v.insert(0, h);
                }
                ("publish-subscribe", v)
            }
            MessagingPattern::Event(_) => ("event", vec![]),
            _ => ("other", vec![]),
        };
        topics.push(Topic {
            service: s.name().to_string(),
            pattern: pattern.into(),
            types,
            publishers: None,
            subscribers: None,
            nodes: d
                .dynamic_details
                .as_ref()
                .map(|n| n.nodes.len())
                .unwrap_or(0),
            rate_hz: None,
        });
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing the rig's services: {e:?}"))?;
    topics.sort_by(|a, b| a.service.cmp(&b.service));
    for t in &mut topics {
        if let Some((p, s)) = counts(&node, run, &t.service) {
            (t.publishers, t.subscribers) = (Some(p), Some(s));
        }
    }
    if a.seconds > 0.0 {
        let (fr, pr) = rates(&node, run, a.seconds.min(60.0))?;
        for t in &mut topics {
            if t.service == service::frames(run) {
                t.rate_hz = Some(fr);
            } else if t.service == service::pose(run) {
                t.rate_hz = Some(pr);
            }
        }
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"rig": run, "topics": topics}))?
        );
        return Ok(());
    }
    println!("rig {run} (supervisor pid {})", rig.pid);
    println!(
        "{:<40} {:<18} {:>4} {:>4} {:>5} {:>8}  types",
        "service", "pattern", "pub", "sub", "nodes", "Hz"
    );
    for t in &topics {
        let o = |v: Option<usize>| v.map(|v| v.to_string()).unwrap_or("-".into());
        println!(
            "{:<40} {:<18} {:>4} {:>4} {:>5} {:>8}  {}",
            t.service,
            t.pattern,
            o(t.publishers),
            o(t.subscribers),
            t.nodes,
            t.rate_hz.map(|r| format!("{r:.1}")).unwrap_or_default(),
            t.types.join(" + ")
        );
    }
    Ok(())
}
