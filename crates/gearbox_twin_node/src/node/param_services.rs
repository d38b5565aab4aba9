//! The six rcl_interfaces parameter services of the node, served here rather than by
//! ros2-client's spinner (`start_parameter_services(false)`): ros2-client 0.12 answers
//! `describe_parameters` with a placeholder for every parameter and has no way to register
//! descriptors. The values stay in ros2-client's parameter store (a set goes through
//! [`Node::set_parameter`], hence through the validator and set action of
//! [`super::parameters::ParamHandler`], and publishes `/parameter_events`); what is served
//! here is what rclcpp serves:
//!
//! - `get_parameters`, `describe_parameters`: all or nothing, an empty answer when one name
//!   is not a parameter (rclcpp catches `ParameterNotDeclaredException` the same way);
//! - `get_parameter_types`: `PARAMETER_NOT_SET` for a name that is not a parameter;
//! - `list_parameters`: rclcpp's prefix and depth rules;
//! - `set_parameters`: one result per parameter;
//! - `set_parameters_atomically`: all parameters are first applied in order to a copy of the
//!   configuration in force; only when every one applies are they set.

use std::pin::pin;

use futures::StreamExt;
use ros2_client::parameters::{NumericRange, Parameter, ParameterDescriptor, ParameterValue, raw};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, ListParametersResult, SetParametersAtomicallyResponse,
    SetParametersRequest, SetParametersResponse,
};
use ros2_client::{Node, Server, ServiceMapping, ServiceTypeName};

use super::Tasks;
use super::endpoints::{abs_name, qos_reliable};
use super::parameters::ParamEvent;
use crate::args::NameResolver;

/// The largest service reply that is sent without a warning [bytes of CDR]: RustDDS 0.15.1
/// never delivered a reply above 64 kB to rclpy (a describe of 290 parameters).
pub(super) const REPLY_LIMIT_BYTES: usize = 60_000;

/// The servers of the six parameter services.
pub(super) struct ParameterServers {
    get: Server<GetParametersRequest, GetParametersResponse>,
    get_types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    list: Server<ListParametersRequest, ListParametersResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
}

impl ParameterServers {
    /// Creates the servers `~/get_parameters`, … with the rcl_interfaces service types.
    pub(super) fn create(node: &mut Node, resolver: &NameResolver) -> anyhow::Result<Self> {
        fn server<Req, Resp>(
            node: &mut Node,
            resolver: &NameResolver,
            service: &str,
            type_name: &str,
        ) -> anyhow::Result<Server<Req, Resp>>
        where
            Req: ros2_client::Message + Clone + 'static,
            Resp: ros2_client::Message + 'static,
        {
            let name = abs_name(&resolver.resolve(&format!("~/{service}")))?;
            let qos = qos_reliable(10);
            node.create_server(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", type_name),
                qos.clone(),
                qos,
            )
            .map_err(|e| anyhow::anyhow!("{service} service: {e:?}"))
        }
        Ok(ParameterServers {
            get: server(node, resolver, "get_parameters", "GetParameters")?,
            get_types: server(node, resolver, "get_parameter_types", "GetParameterTypes")?,
            set: server(node, resolver, "set_parameters", "SetParameters")?,
            set_atomically: server(
                node,
                resolver,
                "set_parameters_atomically",
                "SetParametersAtomically",
            )?,
            list: server(node, resolver, "list_parameters", "ListParameters")?,
            describe: server(node, resolver, "describe_parameters", "DescribeParameters")?,
        })
    }
}

/// Serves the six services until one of their request streams ends (then `None`).
pub(super) async fn serve(t: &Tasks<'_>, node: &Node, s: &ParameterServers) -> Option<()> {
    let mut get = pin!(s.get.receive_request_stream());
    let mut get_types = pin!(s.get_types.receive_request_stream());
    let mut set = pin!(s.set.receive_request_stream());
    let mut set_atomically = pin!(s.set_atomically.receive_request_stream());
    let mut list = pin!(s.list.receive_request_stream());
    let mut describe = pin!(s.describe.receive_request_stream());
    loop {
        // A request that cannot be read is dropped (its client times out); the stream goes on.
        let sent = tokio::select! {
            r = get.next() => match r? {
                Ok((id, req)) => s.get.async_send_response(id, get_values(node, &req.names)).await,
                Err(_) => Ok(()),
            },
            r = get_types.next() => match r? {
                Ok((id, req)) => {
                    let values = req
                        .names
                        .iter()
                        .map(|n| {
                            let v = node.get_parameter(n).unwrap_or(ParameterValue::NotSet);
                            ParameterValue::to_parameter_type_raw(&v)
                        })
                        .collect();
                    s.get_types
                        .async_send_response(id, GetParameterTypesResponse { values })
                        .await
                }
                Err(_) => Ok(()),
            },
            r = set.next() => match r? {
                Ok((id, req)) => {
                    let results = req
                        .parameter
                        .into_iter()
                        .map(|p| {
                            let Parameter { name, value } = Parameter::from(p);
                            raw::SetParametersResult::from(node.set_parameter(&name, value))
                        })
                        .collect();
                    s.set.async_send_response(id, SetParametersResponse { results }).await
                }
                Err(_) => Ok(()),
            },
            r = set_atomically.next() => match r? {
                Ok((id, req)) => {
                    let params = req.parameter.into_iter().map(Parameter::from).collect();
                    let result = set_atomically_in(t, node, params).into();
                    s.set_atomically
                        .async_send_response(id, SetParametersAtomicallyResponse { result })
                        .await
                }
                Err(_) => Ok(()),
            },
            r = list.next() => match r? {
                Ok((id, req)) => {
                    let result = list_names(&node.list_parameters(), &req.prefixes, req.depth);
                    s.list.async_send_response(id, ListParametersResponse { result }).await
                }
                Err(_) => Ok(()),
            },
            r = describe.next() => match r? {
                Ok((id, req)) => {
                    let values = describe_all(t, node, &req.names)
                        .unwrap_or_default()
                        .into_iter()
                        .map(raw::ParameterDescriptor::from)
                        .collect();
                    let response = DescribeParametersResponse { values };
                    let bytes = gearbox_twin_core::messages::to_cdr_le(&response)
                        .map_or(0, |b| b.len());
                    if bytes > REPLY_LIMIT_BYTES {
                        t.log.warn(&format!(
                            "describe_parameters: the answer for {} names is {bytes} bytes, \
                             more than RustDDS delivers in one reply (64 kB); ask for fewer \
                             names per request",
                            req.names.len()
                        ));
                    }
                    s.describe.async_send_response(id, response).await
                }
                Err(_) => Ok(()),
            },
        };
        if let Err(e) = sent {
            t.log
                .warn(&format!("parameter service response failed: {e:?}"));
        }
    }
}

/// `describe_parameters`: the configuration's descriptors, and ros2-client's own
/// `use_sim_time`; `None` when one name is not a parameter.
fn describe_all(t: &Tasks<'_>, node: &Node, names: &[String]) -> Option<Vec<ParameterDescriptor>> {
    let ours = t.cfg.lock().expect("config lock").descriptors(names);
    names
        .iter()
        .zip(ours)
        .map(|(name, d)| {
            d.or_else(|| {
                let value = node.get_parameter(name)?;
                (name == "use_sim_time").then(|| ParameterDescriptor {
                    name: name.clone(),
                    param_type: value.to_parameter_type(),
                    description: "Take time from the /clock topic instead of the system clock \
                                  (the standard ROS parameter)."
                        .into(),
                    additional_constraints: String::new(),
                    read_only: false,
                    dynamic_typing: false,
                    range: NumericRange::NotSpecified,
                })
            })
        })
        .collect()
}

/// `get_parameters`: the values, or none when one name is not a parameter.
fn get_values(node: &Node, names: &[String]) -> GetParametersResponse {
    let values: Option<Vec<raw::ParameterValue>> = names
        .iter()
        .map(|n| node.get_parameter(n).map(raw::ParameterValue::from))
        .collect();
    GetParametersResponse {
        values: values.unwrap_or_default(),
    }
}

/// `set_parameters_atomically`: applies `params` in order to a copy of the configuration in
/// force; when one is refused nothing is set and the reason names it; otherwise all are set.
fn set_atomically_in(t: &Tasks<'_>, node: &Node, params: Vec<Parameter>) -> Result<(), String> {
    let mut trial = t.cfg.lock().expect("config lock").clone();
    for p in &params {
        if !trial.is_unchanged_read_only(&p.name, &p.value)
            && let Err(e) = trial.apply(&p.name, &p.value, true)
        {
            let reason = format!("nothing set: {e}");
            t.config_state
                .lock()
                .expect("config state lock")
                .record(ParamEvent::Refused(p.name.clone(), reason.clone()), t.log);
            return Err(reason);
        }
    }
    let mut done = Vec::new();
    for Parameter { name, value } in params {
        // the trial applied all of them: a refusal now means the configuration changed in
        // between, which is said as it is
        node.set_parameter(&name, value).map_err(|e| {
            format!(
                "refused after {} were set ({}): {e}",
                done.len(),
                done.join(", ")
            )
        })?;
        done.push(name);
    }
    Ok(())
}

/// `list_parameters` with rclcpp's rules (`NodeParameters::list_parameters`): without
/// prefixes, the names of fewer than `depth` dots; with prefixes, each name equal to one, or
/// `prefix.rest` where `rest` has fewer than `depth` levels; `depth` 0 means any. The
/// prefixes answered are the distinct namespaces (all but the last level) of the names.
pub(super) fn list_names(all: &[String], prefixes: &[String], depth: u64) -> ListParametersResult {
    let shallow = |levels: usize| depth == 0 || (levels as u64) < depth;
    let under = |name: &str, prefix: &str| match name.strip_prefix(prefix) {
        Some("") => true,
        Some(rest) => rest
            .strip_prefix('.')
            .is_some_and(|rest| shallow(rest.split('.').count())),
        None => false,
    };
    let names: Vec<String> = all
        .iter()
        .filter(|name| {
            if prefixes.is_empty() {
                shallow(name.split('.').count() - 1)
            } else {
                prefixes.iter().any(|p| under(name, p))
            }
        })
        .cloned()
        .collect();
    let mut namespaces: Vec<String> = Vec::new();
    for name in &names {
        if let Some((ns, _)) = name.rsplit_once('.')
            && !namespaces.iter().any(|p| p == ns)
        {
            namespaces.push(ns.to_string());
        }
    }
    ListParametersResult {
        names,
        prefixes: namespaces,
    }
}
