//! `handclay relearn-background`: tells a running rig's capture stage to learn its background
//! again (the scene or the light changed): it takes the next `[capture.segment]
//! relearn_frames` frame sets as the empty scene, so keep the hand out of view for a moment.

use anyhow::{Context, Result};
use clap::Args;
use handclay_ipc_types::{control, ports, running, service};
use iceoryx2::prelude::*;

#[derive(Args)]
pub struct RelearnArgs {
    /// The rig (its run id, printed when it starts); default: the only one running.
    #[arg(long)]
    pub rig_id: Option<String>,
}

pub fn run(a: RelearnArgs) -> Result<()> {
    let rig = running::find(a.rig_id.as_deref())?;
    // The rig's own iceoryx2 config (its file prefix): services of another config are others.
    let node = ports::node(&ports::iox_config(&rig.run_id)?, "handclay-relearn", false)?;
    let notifier = ports::event(&node, &service::control(&rig.run_id))
        .with_context(|| format!("rig {}: its control service", rig.run_id))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("control notifier: {e:?}"))?;
    let listeners = notifier
        .notify_with_custom_event_id(EventId::new(control::RELEARN_BACKGROUND))
        .map_err(|e| anyhow::anyhow!("notify: {e:?}"))?;
    println!(
        "rig {}: background to be learnt again from the next frame sets ({listeners} processes told; only a colour capture acts on it) — keep the hand out of view for a moment",
        rig.run_id
    );
    Ok(())
}
