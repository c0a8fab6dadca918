//! Message layouts for the rig's processes (issue 5).
