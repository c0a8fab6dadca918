//! `handclay clay set`: changes a running rig's clay tool or potter's wheel. It reads the
//! settings the clay publishes (history), changes what it is told to, and publishes them as the
//! next version; the clay takes them from its next step on, journals each step with them (a
//! restarted clay resumes the same), and names them in every clay message (a replay steps the
//! same way).

use anyhow::{bail, Context, Result};
use clap::Args;
use handclay_ipc_types::{clay_tool, ports, running, ClaySettingsMsg};
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Tool {
    /// Fingertip spheres and finger cylinders.
    Fingers,
    /// The palm as a spatula (thesis §6.4.3).
    Palm,
}

#[derive(Args)]
pub struct SetArgs {
    /// The rig (its run id, printed when it starts); default: the only one running.
    #[arg(long)]
    pub rig_id: Option<String>,
    /// The tool the hand sculpts with from now on.
    #[arg(long, value_enum)]
    pub tool: Option<Tool>,
    /// The potter's wheel's speed (degrees a second, counter-clockwise from above; 0 stops it).
    #[arg(long, allow_negative_numbers = true)]
    pub wheel: Option<f64>,
}

/// How long to wait for the clay's current settings.
const WAIT: Duration = Duration::from_secs(3);

pub fn run(a: SetArgs) -> Result<()> {
    if a.tool.is_none() && a.wheel.is_none() {
        bail!("nothing to set: give --tool and/or --wheel");
    }
    if let Some(w) = a.wheel {
        if !w.is_finite() || w.abs() > 720.0 {
            bail!("--wheel {w}: expected a speed within ±720°/s (the clay's bound)");
        }
    }
    let rig = running::find(a.rig_id.as_deref())?;
    // The rig's own iceoryx2 config (its file prefix): services of another config are others.
    let node = ports::node(&ports::iox_config(&rig.run_id)?, "handclay-clay-set", false)?;
    let ports::ClaySettingsPorts {
        subscriber,
        publisher,
    } = ports::clay_settings_ports(&node, &rig.run_id)
        .with_context(|| format!("rig {}: its clay settings service", rig.run_id))?;
    // The clay hands its current settings to a new subscriber from its history.
    let t0 = Instant::now();
    let mut current: Option<ClaySettingsMsg> = None;
    while current.is_none() && t0.elapsed() < WAIT {
        while let Some(m) = subscriber
            .receive()
            .map_err(|e| anyhow::anyhow!("receive clay settings: {e:?}"))?
        {
            current = Some(*m);
        }
        if current.is_none() {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let Some(mut m) = current else {
        bail!(
            "rig {}: no clay answered within {} s (is its clay enabled?)",
            rig.run_id,
            WAIT.as_secs()
        );
    };
    m.version += 1;
    // The clay fills in the first pose it steps with them.
    m.from_sequence = 0;
    m.applied = 0;
    if let Some(t) = a.tool {
        m.tool = match t {
            Tool::Fingers => clay_tool::FINGERS,
            Tool::Palm => clay_tool::PALM,
        };
    }
    if let Some(w) = a.wheel {
        m.wheel_deg_per_s = w;
    }
    publisher
        .send_copy(m)
        .map_err(|e| anyhow::anyhow!("send clay settings: {e:?}"))?;
    let tool = if m.tool == clay_tool::PALM {
        "palm"
    } else {
        "fingers"
    };
    // The clay acknowledges at its next step (a pose must come): say which pose it applies from.
    let t1 = Instant::now();
    while t1.elapsed() < WAIT {
        while let Some(ack) = subscriber
            .receive()
            .map_err(|e| anyhow::anyhow!("receive clay settings: {e:?}"))?
        {
            if ack.version == m.version && ack.applied == 1 {
                println!(
                    "rig {}: clay tool {tool}, wheel {}°/s from pose {} (settings v{})",
                    rig.run_id, ack.wheel_deg_per_s, ack.from_sequence, ack.version
                );
                return Ok(());
            }
            if ack.version > m.version {
                bail!(
                    "rig {}: another setter's v{} came first; run again",
                    rig.run_id,
                    ack.version
                );
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "rig {}: clay tool {tool}, wheel {}°/s sent (settings v{}); not acknowledged within {} s \
         — the clay applies it at its next pose",
        rig.run_id,
        m.wheel_deg_per_s,
        m.version,
        WAIT.as_secs()
    );
    Ok(())
}
