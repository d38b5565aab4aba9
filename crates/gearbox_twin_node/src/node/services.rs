//! The handlers of the node's services `~/reset` (std_srvs/Trigger) and `~/pause`
//! (std_srvs/SetBool); their message types are in [`crate::services`].

use std::pin::pin;

use futures::StreamExt;
use ros2_client::Server;

use super::Tasks;
use crate::physics::Command;
use crate::services::{SetBoolRequest, SetBoolResponse, TriggerRequest, TriggerResponse};

/// Serves `~/reset`: the simulation restarts from its initial state.
pub(super) async fn reset_loop(t: &Tasks<'_>, srv: &Server<TriggerRequest, TriggerResponse>) {
    let mut s = pin!(srv.receive_request_stream());
    while let Some(r) = s.next().await {
        if let Ok((id, _req)) = r {
            let ok = t.commands.send(Command::Reset).is_ok();
            t.log
                .info("reset requested: the simulation restarts from its initial state");
            let resp = TriggerResponse {
                success: ok,
                message: if ok {
                    "simulation reset".into()
                } else {
                    "physics thread not running".into()
                },
            };
            if let Err(e) = srv.async_send_response(id, resp).await {
                t.log.warn(&format!("reset response failed: {e:?}"));
            }
        }
    }
}

/// Serves `~/pause`: pause (`data: true`) or resume the simulation.
pub(super) async fn pause_loop(t: &Tasks<'_>, srv: &Server<SetBoolRequest, SetBoolResponse>) {
    let mut s = pin!(srv.receive_request_stream());
    while let Some(r) = s.next().await {
        if let Ok((id, req)) = r {
            let ok = t.commands.send(Command::Pause(req.data)).is_ok();
            let what = if req.data { "paused" } else { "resumed" };
            t.log.info(&format!("simulation {what}"));
            let resp = SetBoolResponse {
                success: ok,
                message: what.into(),
            };
            if let Err(e) = srv.async_send_response(id, resp).await {
                t.log.warn(&format!("pause response failed: {e:?}"));
            }
        }
    }
}
