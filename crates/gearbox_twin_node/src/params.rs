//! The node's parameters: the engine configuration under `gearbox.*` (every scalar leaf of
//! [`GearboxConfig`]) and the node's own settings ([`NodeSettings`]), loaded from ROS parameter
//! YAML files (`<node>: ros__parameters: ...`) and `-p` overrides over the embedded default,
//! and validated again on every run-time set.

use gearbox_twin_core::config::docs::{self, Bound};
use gearbox_twin_core::config::path::Value;
use ros2_client::ParameterValue;
use ros2_client::parameters::{NumericRange, ParameterDescriptor};

use gearbox_twin_core::config::{GearboxConfig, ValidConfig};
use gearbox_twin_core::model::Model;

/// Prefix of the parameters that map onto the engine configuration.
pub const GEARBOX_PREFIX: &str = "gearbox.";

/// How simulated time relates to the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeMode {
    /// Paced to the wall clock; stamps are wall-clock time (the default).
    Realtime,
    /// As fast as the machine allows; stamps are simulated time, published on `/clock`.
    Fast,
    /// Follow a `/clock` (rosgraph_msgs/msg/Clock) that someone else publishes.
    External,
}

impl TimeMode {
    pub fn parse(s: &str) -> Option<TimeMode> {
        match s {
            "realtime" => Some(TimeMode::Realtime),
            "fast" => Some(TimeMode::Fast),
            "external" => Some(TimeMode::External),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TimeMode::Realtime => "realtime",
            TimeMode::Fast => "fast",
            TimeMode::External => "external",
        }
    }
}

/// One node setting as a ROS parameter: its name, what it means (with its unit), its range,
/// and whether it can change at run time. [`SETTINGS`] lists them all; the node's
/// `describe_parameters` answers from it and [`NodeSettings::set`] checks its ranges.
#[derive(Debug, Clone, Copy)]
pub struct SettingDoc {
    /// ROS parameter name.
    pub name: &'static str,
    /// One line: meaning, unit and default.
    pub description: &'static str,
    /// The admitted values of a numeric setting.
    pub bound: Option<Bound>,
    /// Applied at start only: refused at run time (unless set to the value in force).
    pub read_only: bool,
}

const fn setting(name: &'static str, description: &'static str, lo: f64, hi: f64) -> SettingDoc {
    SettingDoc {
        name,
        description,
        bound: Some(Bound::Closed { lo, hi }),
        read_only: false,
    }
}

/// The node's own settings, in the order [`NodeSettings::parameters`] declares them.
pub const SETTINGS: &[SettingDoc] = &[
    SettingDoc {
        name: "time_mode",
        description: "How simulated time relates to the wall clock: realtime (paced to the wall \
                      clock, wall-clock stamps), fast (as fast as possible, simulated time \
                      published on /clock) or external (follows someone else's /clock). \
                      Default realtime.",
        bound: None,
        read_only: true,
    },
    SettingDoc {
        name: "frame_id",
        description: "Header frame of the batches. Default gearbox_housing.",
        bound: None,
        read_only: false,
    },
    setting(
        "publish.vibration_batch_s",
        "Length of one vibration batch [s]. Default 0.02.",
        1e-3,
        1.0,
    ),
    setting(
        "publish.mesh_force_rate_hz",
        "Sample rate of the published mesh forces [Hz]; the engine's samples are decimated by \
         round(sample_rate / this). Default 5120.",
        1.0,
        1e6,
    ),
    setting(
        "publish.mesh_force_batch_s",
        "Length of one mesh-force batch [s]. Default 0.01 (a load change shows sooner; offline \
         bags keep 0.02, where latency does not matter).",
        1e-3,
        1.0,
    ),
    setting(
        "publish.energy_rate_hz",
        "Rate of the energies messages [Hz]. Default 10.",
        0.1,
        1000.0,
    ),
    setting(
        "publish.joint_state_rate_hz",
        "Rate of the joint_states messages [Hz]. Default 50.",
        0.1,
        1000.0,
    ),
    setting(
        "publish.features_window_s",
        "Window of one features message (condition indicators of the acceleration channels) \
         [s]; one message per window. Default 1.",
        0.05,
        60.0,
    ),
    setting(
        "realtime.chunk_s",
        "Simulated time advanced between two looks at commands and the clock [s]; bounds the \
         input-to-output latency. Default 0.005.",
        1e-4,
        0.1,
    ),
    setting(
        "realtime.max_lag_s",
        "In realtime mode, the lag behind the wall clock beyond which the node stops catching \
         up and re-anchors its clock (a slip) [s]; in external mode, with the last clock steps, \
         how far /clock may jump forward before the jump is treated as a slip. Default 0.25.",
        0.01,
        60.0,
    ),
    setting(
        "realtime.lead_s",
        "In realtime mode, how far ahead of the wall clock the physics computes [s]; its data \
         is still published only when it has happened, so a stall shorter than the lead delays \
         nothing, and an input change takes effect up to the lead later. Default 0.02.",
        0.0,
        0.2,
    ),
    SettingDoc {
        name: "realtime.sched_fifo_priority",
        description: "0: normal scheduling (default); 1-99: run the physics thread under \
                      SCHED_FIFO at this priority (needs root or CAP_SYS_NICE; a warning \
                      otherwise). Read at start.",
        bound: Some(Bound::Integer { lo: 0, hi: 99 }),
        read_only: true,
    },
    SettingDoc {
        name: "realtime.lock_memory",
        description: "Lock the process's pages in RAM (mlockall) at start, so that the kernel \
                      cannot page out what the physics thread touches (needs CAP_IPC_LOCK or a \
                      large enough ulimit -l; a warning otherwise). Default false. Read at start.",
        bound: None,
        read_only: true,
    },
    setting(
        "inputs.max_rate_hz",
        "Input message rate per topic beyond which a flood is reported [1/s] (only the latest \
         value per physics chunk takes effect anyway). Default 200.",
        1.0,
        1e6,
    ),
];

/// The entry of [`SETTINGS`] named `name`.
pub fn setting_doc(name: &str) -> Option<&'static SettingDoc> {
    SETTINGS.iter().find(|d| d.name == name)
}

/// The node's own settings (everything that is not engine physics). Each field is the
/// setting of [`SETTINGS`] named in brackets, where its meaning, unit and range are.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    /// [`time_mode`]
    pub time_mode: TimeMode,
    /// [`frame_id`]
    pub frame_id: String,
    /// [`publish.vibration_batch_s`]
    pub vibration_batch_s: f64,
    /// [`publish.mesh_force_rate_hz`]
    pub mesh_force_rate_hz: f64,
    /// [`publish.mesh_force_batch_s`]
    pub mesh_force_batch_s: f64,
    /// [`publish.energy_rate_hz`]
    pub energy_rate_hz: f64,
    /// [`publish.joint_state_rate_hz`]
    pub joint_state_rate_hz: f64,
    /// [`publish.features_window_s`]
    pub features_window_s: f64,
    /// [`realtime.chunk_s`]
    pub chunk_s: f64,
    /// [`realtime.max_lag_s`]
    pub max_lag_s: f64,
    /// [`realtime.lead_s`]
    pub lead_s: f64,
    /// [`realtime.sched_fifo_priority`]
    pub sched_fifo_priority: i64,
    /// [`realtime.lock_memory`]
    pub lock_memory: bool,
    /// [`inputs.max_rate_hz`]
    pub max_input_rate_hz: f64,
}

impl Default for NodeSettings {
    fn default() -> Self {
        NodeSettings {
            time_mode: TimeMode::Realtime,
            frame_id: "gearbox_housing".into(),
            vibration_batch_s: 0.02,
            mesh_force_rate_hz: 5120.0,
            mesh_force_batch_s: 0.01,
            energy_rate_hz: 10.0,
            joint_state_rate_hz: 50.0,
            features_window_s: 1.0,
            chunk_s: 0.005,
            max_lag_s: 0.25,
            lead_s: 0.02,
            sched_fifo_priority: 0,
            lock_memory: false,
            max_input_rate_hz: 200.0,
        }
    }
}

fn as_f64(v: &ParameterValue) -> Option<f64> {
    match v {
        ParameterValue::Double(d) => Some(*d),
        ParameterValue::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl NodeSettings {
    /// Names and current values of all settings, as ROS parameters.
    pub fn parameters(&self) -> Vec<(String, ParameterValue)> {
        use ParameterValue::{Double, String as S};
        vec![
            ("time_mode".into(), S(self.time_mode.name().into())),
            ("frame_id".into(), S(self.frame_id.clone())),
            (
                "publish.vibration_batch_s".into(),
                Double(self.vibration_batch_s),
            ),
            (
                "publish.mesh_force_rate_hz".into(),
                Double(self.mesh_force_rate_hz),
            ),
            (
                "publish.mesh_force_batch_s".into(),
                Double(self.mesh_force_batch_s),
            ),
            ("publish.energy_rate_hz".into(), Double(self.energy_rate_hz)),
            (
                "publish.joint_state_rate_hz".into(),
                Double(self.joint_state_rate_hz),
            ),
            (
                "publish.features_window_s".into(),
                Double(self.features_window_s),
            ),
            ("realtime.chunk_s".into(), Double(self.chunk_s)),
            ("realtime.max_lag_s".into(), Double(self.max_lag_s)),
            ("realtime.lead_s".into(), Double(self.lead_s)),
            (
                "realtime.sched_fifo_priority".into(),
                ParameterValue::Integer(self.sched_fifo_priority),
            ),
            (
                "realtime.lock_memory".into(),
                ParameterValue::Boolean(self.lock_memory),
            ),
            ("inputs.max_rate_hz".into(), Double(self.max_input_rate_hz)),
        ]
    }

    /// Does `name` belong to the node settings?
    pub fn is_setting(name: &str) -> bool {
        setting_doc(name).is_some()
    }

    /// Set one setting from a parameter value, checking its type and its range in
    /// [`SETTINGS`].
    pub fn set(&mut self, name: &str, value: &ParameterValue) -> Result<(), String> {
        let doc = setting_doc(name).ok_or_else(|| format!("unknown parameter '{name}'"))?;
        let num = || -> Result<f64, String> {
            let v =
                as_f64(value).ok_or_else(|| format!("{name} must be a number, got {value:?}"))?;
            if !v.is_finite() {
                return Err(format!("{name} = {v} must be finite"));
            }
            match doc.bound {
                Some(b) if !b.admits(v) => Err(format!("{name} = {v} {}", b.rule_text())),
                _ => Ok(v),
            }
        };
        match name {
            "time_mode" => match value {
                ParameterValue::String(s) => {
                    self.time_mode = TimeMode::parse(s).ok_or_else(|| {
                        format!("time_mode = '{s}' must be one of realtime, fast, external")
                    })?
                }
                _ => return Err(format!("time_mode must be a string, got {value:?}")),
            },
            "frame_id" => match value {
                ParameterValue::String(s) => self.frame_id = s.clone(),
                _ => return Err(format!("frame_id must be a string, got {value:?}")),
            },
            "publish.vibration_batch_s" => self.vibration_batch_s = num()?,
            "publish.mesh_force_rate_hz" => self.mesh_force_rate_hz = num()?,
            "publish.mesh_force_batch_s" => self.mesh_force_batch_s = num()?,
            "publish.energy_rate_hz" => self.energy_rate_hz = num()?,
            "publish.joint_state_rate_hz" => self.joint_state_rate_hz = num()?,
            "publish.features_window_s" => self.features_window_s = num()?,
            "realtime.chunk_s" => self.chunk_s = num()?,
            "realtime.max_lag_s" => self.max_lag_s = num()?,
            "realtime.lead_s" => self.lead_s = num()?,
            "realtime.lock_memory" => match value {
                ParameterValue::Boolean(b) => self.lock_memory = *b,
                _ => return Err(format!("{name} must be a boolean, got {value:?}")),
            },
            "realtime.sched_fifo_priority" => match (value, doc.bound) {
                (ParameterValue::Integer(p), Some(b)) if b.admits(*p as f64) => {
                    self.sched_fifo_priority = *p
                }
                _ => {
                    return Err(format!(
                        "{name} must be an integer within [0, 99], got {value:?}"
                    ));
                }
            },
            "inputs.max_rate_hz" => self.max_input_rate_hz = num()?,
            _ => return Err(format!("unknown parameter '{name}'")),
        }
        Ok(())
    }
}

/// Engine configuration plus node settings: everything the parameters describe.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// The engine configuration (checked against every rule).
    pub gearbox: ValidConfig,
    /// The node's own settings.
    pub settings: NodeSettings,
}

/// A YAML scalar or scalar list as a ROS parameter value (`None` for null and maps).
pub fn yaml_to_parameter(v: &Value) -> Option<ParameterValue> {
    match v {
        Value::Bool(b) => Some(ParameterValue::Boolean(*b)),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Some(ParameterValue::Integer(i))
            } else {
                n.as_f64().map(ParameterValue::Double)
            }
        }
        Value::String(s) => Some(ParameterValue::String(s.clone())),
        Value::Array(seq) => {
            if seq.iter().all(|x| matches!(x, Value::Bool(_))) && !seq.is_empty() {
                Some(ParameterValue::BooleanArray(
                    seq.iter().filter_map(Value::as_bool).collect(),
                ))
            } else if seq.iter().all(|x| x.as_i64().is_some()) && !seq.is_empty() {
                Some(ParameterValue::IntegerArray(
                    seq.iter().filter_map(Value::as_i64).collect(),
                ))
            } else if seq.iter().all(|x| x.as_f64().is_some()) {
                Some(ParameterValue::DoubleArray(
                    seq.iter().filter_map(Value::as_f64).collect(),
                ))
            } else if seq.iter().all(|x| x.as_str().is_some()) {
                Some(ParameterValue::StringArray(
                    seq.iter()
                        .filter_map(|x| x.as_str().map(str::to_string))
                        .collect(),
                ))
            } else {
                None
            }
        }
        // A null leaf (e.g. "derive this value") is declared NOT_SET; any typed value may be
        // set later, the engine's validation decides.
        Value::Null => Some(ParameterValue::NotSet),
        Value::Object(_) => None,
    }
}

fn f64_yaml(d: f64) -> String {
    // `{:?}` keeps a decimal point or exponent, so YAML reads the text back as a float.
    format!("{d:?}")
}

/// Config path of the fault list. Its parameter `gearbox.faults` is one string holding the
/// list as YAML or JSON text, e.g.
/// `[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5}]` (docs/sensors.md).
pub const FAULTS_PATH: &str = "faults";

/// A ROS parameter value as YAML text for [`GearboxConfig::set_path`].
pub fn parameter_to_yaml(v: &ParameterValue) -> Result<String, String> {
    // a JSON string is a YAML double-quoted scalar
    let quote = |s: &str| serde_json::to_string(s).map_err(|e| e.to_string());
    Ok(match v {
        ParameterValue::NotSet => {
            return Err("a value is required (parameters cannot be unset)".into());
        }
        ParameterValue::Boolean(b) => b.to_string(),
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Double(d) => {
            if !d.is_finite() {
                return Err(format!("value {d} must be finite"));
            }
            f64_yaml(*d)
        }
        ParameterValue::String(s) => quote(s)?,
        ParameterValue::ByteArray(a) => format!("{a:?}"),
        ParameterValue::BooleanArray(a) => format!("{a:?}"),
        ParameterValue::IntegerArray(a) => format!("{a:?}"),
        ParameterValue::DoubleArray(a) => {
            if a.iter().any(|d| !d.is_finite()) {
                return Err("array values must be finite".into());
            }
            format!(
                "[{}]",
                a.iter()
                    .map(|d| f64_yaml(*d))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
        ParameterValue::StringArray(a) => {
            let items: Result<Vec<String>, String> = a.iter().map(|s| quote(s)).collect();
            format!("[{}]", items?.join(", "))
        }
    })
}

impl NodeConfig {
    /// Embedded engine default and default settings.
    pub fn embedded_default() -> NodeConfig {
        NodeConfig {
            gearbox: ValidConfig::embedded_default(),
            settings: NodeSettings::default(),
        }
    }

    /// Apply one parameter (from a file, `-p`, or a run-time set), validating it: an engine
    /// parameter gives the configuration with it ([`ValidConfig::with_path`]: every rule,
    /// once) and its model, built once ([`Model::new`]), which is returned for the physics
    /// thread; a node setting returns `None`. With `running`, structural engine parameters
    /// and `time_mode` are refused. On error nothing changes.
    pub fn apply(
        &mut self,
        name: &str,
        value: &ParameterValue,
        running: bool,
    ) -> Result<Option<Model>, String> {
        if let Some(path) = name.strip_prefix(GEARBOX_PREFIX) {
            if running && GearboxConfig::is_structural(path) {
                return Err(format!(
                    "{name} is structural (tooth counts, planet count, degrees of freedom): \
                     it cannot change at run time; restart the node with a new configuration"
                ));
            }
            let text = match (path, value) {
                // the fault list is one string parameter holding its YAML (or JSON) text
                (FAULTS_PATH, ParameterValue::String(s)) => s.clone(),
                _ => parameter_to_yaml(value).map_err(|e| format!("{name}: {e}"))?,
            };
            let trial = self
                .gearbox
                .with_path(path, &text)
                .map_err(|e| format!("{name}: {e}"))?;
            let model = Model::new(&trial).map_err(|e| format!("{name} = {text} refused: {e}"))?;
            self.gearbox = trial;
            Ok(Some(model))
        } else if NodeSettings::is_setting(name) {
            if running && Self::is_read_only(name) {
                return Err(format!(
                    "{name} is read-only at run time (it is applied at start); restart the node to change it"
                ));
            }
            let mut trial = self.settings.clone();
            trial.set(name, value)?;
            self.settings = trial;
            Ok(None)
        } else {
            Err(format!("unknown parameter '{name}'"))
        }
    }

    /// Is `name` applied at start only: a structural engine field (tooth counts, planet
    /// count, degrees of freedom) or a node setting read at start (`time_mode`, …)?
    pub fn is_read_only(name: &str) -> bool {
        match name.strip_prefix(GEARBOX_PREFIX) {
            Some(path) => GearboxConfig::is_structural(path),
            None => setting_doc(name).is_some_and(|d| d.read_only),
        }
    }

    /// Is `name` read-only and `value` its value in force? Such a set succeeds and changes
    /// nothing, so that a dumped parameter file (`ros2 param dump`) loads back.
    pub fn is_unchanged_read_only(&self, name: &str, value: &ParameterValue) -> bool {
        Self::is_read_only(name) && self.value_of(name).as_ref() == Some(value)
    }

    /// The value of parameter `name` in force.
    pub fn value_of(&self, name: &str) -> Option<ParameterValue> {
        self.parameters()
            .into_iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    /// The descriptors of `names` (`describe_parameters`), `None` for a name that is not a
    /// parameter of the configuration. The description and unit come from the config's doc comments
    /// ([`gearbox_twin_core::config::docs`]) or from [`SETTINGS`]; the range from the rule
    /// the validation tests on the configuration in force, as an exact closed interval.
    pub fn descriptors(&self, names: &[String]) -> Vec<Option<ParameterDescriptor>> {
        let values: std::collections::HashMap<String, ParameterValue> =
            self.parameters().into_iter().collect();
        let rules = docs::field_rules(&self.gearbox);
        names
            .iter()
            .map(|name| {
                let value = values.get(name)?;
                let (description, bound) = match name.strip_prefix(GEARBOX_PREFIX) {
                    Some(path) => {
                        let mut d = docs::description(path)?;
                        if path == FAULTS_PATH {
                            d.push_str(
                                " One string parameter: the fault list as YAML or JSON text.",
                            );
                        }
                        (d, rules.get(path).copied())
                    }
                    None => {
                        let doc = setting_doc(name)?;
                        (doc.description.to_string(), doc.bound)
                    }
                };
                let read_only = Self::is_read_only(name);
                // the range says a closed interval; the rules whose exact interval reads
                // oddly (5e-324 for "> 0") are also said in words
                let constraints = match bound {
                    Some(b @ (Bound::Positive | Bound::Open { .. })) => b.rule_text(),
                    _ => String::new(),
                };
                let range = match (bound, value) {
                    (Some(Bound::Integer { lo, hi }), ParameterValue::Integer(_)) => {
                        NumericRange::IntegerRange {
                            from_value: lo,
                            to_value: hi,
                            step: 1,
                        }
                    }
                    (Some(b), ParameterValue::Double(_)) => match b.closed_f64() {
                        Some((lo, hi)) => NumericRange::FloatingPointRange {
                            from_value: lo,
                            to_value: hi,
                            step: 0.0,
                        },
                        None => NumericRange::NotSpecified,
                    },
                    _ => NumericRange::NotSpecified,
                };
                Some(ParameterDescriptor {
                    name: name.clone(),
                    param_type: value.to_parameter_type(),
                    description,
                    additional_constraints: constraints,
                    read_only,
                    // a null field (`mean_stiffness_n_m: null`, …) takes its type when set
                    dynamic_typing: *value == ParameterValue::NotSet,
                    range,
                })
            })
            .collect()
    }

    /// All parameters with their current values: node settings, then engine leaves.
    pub fn parameters(&self) -> Vec<(String, ParameterValue)> {
        let mut out = self.settings.parameters();
        for (path, v) in self.gearbox.leaf_paths() {
            if path == FAULTS_PATH || path.starts_with("faults.") {
                continue;
            }
            if let Some(p) = yaml_to_parameter(&v) {
                out.push((format!("{GEARBOX_PREFIX}{path}"), p));
            }
        }
        out.push((
            format!("{GEARBOX_PREFIX}{FAULTS_PATH}"),
            ParameterValue::String(
                serde_json::to_string(&self.gearbox.faults).expect("faults serialize"),
            ),
        ));
        out
    }
}

/// Does a params-file key (`gearbox_twin`, `/ns/gearbox_twin`, `/**`, `/**/gearbox_twin`,
/// `ns/*`) select this node? Follows rcl's wildcard rules for `*` (one token) and `**` (any).
pub fn node_key_matches(key: &str, fq_node_name: &str, base_name: &str) -> bool {
    if !key.contains('/') {
        return key == base_name || key == "*" || key == "**";
    }
    let key_toks: Vec<&str> = key.trim_start_matches('/').split('/').collect();
    let name_toks: Vec<&str> = fq_node_name.trim_start_matches('/').split('/').collect();
    fn m(k: &[&str], n: &[&str]) -> bool {
        match (k.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => m(&k[1..], n) || (!n.is_empty() && m(k, &n[1..])),
            (Some(kt), Some(nt)) => (*kt == "*" || kt == nt) && m(&k[1..], &n[1..]),
            _ => false,
        }
    }
    m(&key_toks, &name_toks)
}

/// A parameter file as written: maps keep their document order (the dynamic config tree
/// [`Value`] orders keys), leaves are values.
#[derive(Debug, serde::Deserialize)]
#[serde(untagged)]
enum ParamTree {
    Map(indexmap::IndexMap<String, ParamTree>),
    Leaf(Value),
}

/// Flatten a `ros__parameters` map into dotted names, in document order.
fn flatten(prefix: &str, v: &ParamTree, out: &mut Vec<(String, Value)>) {
    match v {
        ParamTree::Map(map) => {
            for (key, v) in map {
                let name = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                flatten(&name, v, out);
            }
        }
        ParamTree::Leaf(other) => out.push((prefix.to_string(), other.clone())),
    }
}

/// Parse a ROS 2 parameter file and return the parameters that apply to this node, in order.
pub fn parameters_from_file_text(
    text: &str,
    fq_node_name: &str,
    base_name: &str,
) -> Result<Vec<(String, Value)>, String> {
    let doc: ParamTree =
        serde_saphyr::from_str(text).map_err(|e| format!("not valid YAML: {e}"))?;
    let ParamTree::Map(top) = doc else {
        return Err("top level must be a map of node names".into());
    };
    let mut out = Vec::new();
    for (key, v) in &top {
        if !node_key_matches(key, fq_node_name, base_name) {
            continue;
        }
        let ParamTree::Map(entry) = v else {
            return Err(format!("entry '{key}' has no 'ros__parameters' map"));
        };
        let params = entry
            .get("ros__parameters")
            .ok_or_else(|| format!("entry '{key}' has no 'ros__parameters' map"))?;
        if !matches!(params, ParamTree::Map(_)) {
            return Err(format!("'{key}: ros__parameters' must be a map"));
        }
        flatten("", params, &mut out);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_keys_match_like_rcl() {
        let fq = "/plant/gb1/gearbox_twin";
        assert!(node_key_matches("gearbox_twin", fq, "gearbox_twin"));
        assert!(node_key_matches("/**", fq, "gearbox_twin"));
        assert!(node_key_matches("/**/gearbox_twin", fq, "gearbox_twin"));
        assert!(node_key_matches(
            "/plant/*/gearbox_twin",
            fq,
            "gearbox_twin"
        ));
        assert!(node_key_matches(
            "/plant/gb1/gearbox_twin",
            fq,
            "gearbox_twin"
        ));
        assert!(!node_key_matches("/plant/gearbox_twin", fq, "gearbox_twin"));
        assert!(!node_key_matches("other", fq, "gearbox_twin"));
    }

    #[test]
    fn parameter_files_flatten_in_order_and_select_the_node() {
        let text = "
/**:
  ros__parameters:
    time_mode: fast
gearbox_twin:
  ros__parameters:
    publish:
      energy_rate_hz: 5.0
other_node:
  ros__parameters:
    time_mode: external
";
        let p = parameters_from_file_text(text, "/gearbox_twin", "gearbox_twin").unwrap();
        let names: Vec<&str> = p.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["time_mode", "publish.energy_rate_hz"]);
        assert!(parameters_from_file_text("gearbox_twin: [1", "/g", "g").is_err());
        assert!(
            parameters_from_file_text("gearbox_twin: {x: 1}", "/gearbox_twin", "gearbox_twin")
                .is_err()
        );
    }

    #[test]
    fn settings_validate_type_and_range() {
        let mut s = NodeSettings::default();
        assert!(
            s.set("publish.energy_rate_hz", &ParameterValue::Double(20.0))
                .is_ok()
        );
        assert_eq!(s.energy_rate_hz, 20.0);
        assert!(
            s.set("publish.energy_rate_hz", &ParameterValue::Double(f64::NAN))
                .is_err()
        );
        assert!(
            s.set("publish.energy_rate_hz", &ParameterValue::Double(-1.0))
                .is_err()
        );
        assert!(
            s.set(
                "publish.energy_rate_hz",
                &ParameterValue::String("x".into())
            )
            .is_err()
        );
        assert!(
            s.set("time_mode", &ParameterValue::String("warp".into()))
                .is_err()
        );
        assert!(s.set("nope", &ParameterValue::Double(1.0)).is_err());
    }

    #[test]
    fn parameter_values_become_yaml_the_config_reads_back() {
        assert_eq!(
            parameter_to_yaml(&ParameterValue::Double(5e-5)).unwrap(),
            "5e-5"
        );
        assert_eq!(
            parameter_to_yaml(&ParameterValue::Double(100.0)).unwrap(),
            "100.0"
        );
        assert_eq!(parameter_to_yaml(&ParameterValue::Integer(3)).unwrap(), "3");
        assert!(parameter_to_yaml(&ParameterValue::Double(f64::INFINITY)).is_err());
        assert!(parameter_to_yaml(&ParameterValue::NotSet).is_err());
        let v: Value =
            serde_saphyr::from_str(&parameter_to_yaml(&ParameterValue::Double(5e-5)).unwrap())
                .unwrap();
        assert_eq!(v.as_f64(), Some(5e-5));
        let s = parameter_to_yaml(&ParameterValue::String("a: b".into())).unwrap();
        let v: Value = serde_saphyr::from_str(&s).unwrap();
        assert_eq!(v.as_str(), Some("a: b"));
    }

    #[test]
    fn node_config_declares_every_leaf_and_refuses_structural_changes_at_run_time() {
        let mut c = NodeConfig::embedded_default();
        let params = c.parameters();
        assert!(params.iter().any(|(n, _)| n == "time_mode"));
        let leaves = c.gearbox.leaf_paths().len();
        assert!(
            params
                .iter()
                .filter(|(n, _)| n.starts_with(GEARBOX_PREFIX))
                .count()
                <= leaves + 1 // the fault list is one string parameter
        );
        // faults switch on at run time through the one string parameter
        let f = format!("{GEARBOX_PREFIX}{FAULTS_PATH}");
        assert!(
            params
                .iter()
                .any(|(n, v)| *n == f && *v == ParameterValue::String("[]".into()))
        );
        let crack = "[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5}]";
        c.apply(&f, &ParameterValue::String(crack.into()), true)
            .unwrap();
        assert_eq!(c.gearbox.faults.len(), 1);
        let back = c.parameters().into_iter().find(|(n, _)| *n == f).unwrap().1;
        let mut again = NodeConfig::embedded_default();
        again.apply(&f, &back, true).unwrap();
        assert_eq!(again.gearbox.faults, c.gearbox.faults);
        let bad = "[{kind: tooth_crack, member: sun, tooth: 99, severity: 0.5}]";
        let e = c
            .apply(&f, &ParameterValue::String(bad.into()), true)
            .unwrap_err();
        assert!(e.contains("faults.0.tooth"), "{e}");
        let structural = c
            .gearbox
            .leaf_paths()
            .into_iter()
            .map(|(p, _)| p)
            .find(|p| GearboxConfig::is_structural(p))
            .expect("some structural leaf");
        let name = format!("{GEARBOX_PREFIX}{structural}");
        let value = params.iter().find(|(n, _)| *n == name).unwrap().1.clone();
        assert!(c.apply(&name, &value, true).is_err());
        assert!(
            c.apply("time_mode", &ParameterValue::String("fast".into()), true)
                .is_err()
        );
        assert!(
            c.apply("time_mode", &ParameterValue::String("fast".into()), false)
                .is_ok()
        );
        assert!(
            c.apply("gearbox.no.such.leaf", &ParameterValue::Double(1.0), true)
                .is_err()
        );
    }
}
