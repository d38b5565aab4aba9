//! `std_srvs` service types of the node's `~/reset` (Trigger) and `~/pause` (SetBool): the
//! request and response halves, CDR-serialized by ros2-client. They live here, not in the
//! core's `messages`, because only the node serves them (and `ros2_client::Message`, which a
//! service needs, can be implemented only in this crate for types of this crate).

use ros2_client::Message;
use serde::{Deserialize, Serialize};

/// `std_srvs/srv/Trigger` request. The request has no fields; ROS 2's IDL mapping adds
/// this one-byte placeholder, which is therefore on the wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// `std_srvs/srv/Trigger` response.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

/// `std_srvs/srv/SetBool` request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetBoolRequest {
    pub data: bool,
}

/// `std_srvs/srv/SetBool` response.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetBoolResponse {
    pub success: bool,
    pub message: String,
}

impl Message for TriggerRequest {}
impl Message for TriggerResponse {}
impl Message for SetBoolRequest {}
impl Message for SetBoolResponse {}
