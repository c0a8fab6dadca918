//! The rig's capture process (started by `handclay rig`).

fn main() {
    handclay_rig_node::stage_main(handclay_ipc_types::Stage::Capture);
}
