//! Recordings, the pure part: engine samples → the node's messages, shared by the node and the
//! offline recorder. Bags (files) are front-end code in the offline program crate
//! (`gearbox_twin::recording::bag`).
//!
//! - [`batch`]: engine samples → the node's messages ([`batch::Batcher`]).
//! - [`ground_truth`]: the `fault_state` message and when to republish it, the `features`
//!   windows.

pub mod batch;
pub mod ground_truth;
