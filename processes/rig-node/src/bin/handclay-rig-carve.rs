//! The rig's carve process (started by `handclay rig`).

fn main() {
    handclay_rig_node::stage_main(handclay_ipc_types::Stage::Carve);
}
