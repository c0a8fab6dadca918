//! A robot-hand bridge (issue 10): a consumer process of its own that subscribes to the rig's
//! poses, maps the hand's joint angles to a robot hand or gripper with a documented TOML
//! mapping ([`mapping`]), and sends the commands on its own service and to a log
//! ([`run`]). It can be started and stopped while the rig runs; the rig never waits for it.

pub mod mapping;
pub mod message;
pub mod run;
