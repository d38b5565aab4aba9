//! Parsing of the ROS 2 command line (`--ros-args ... [--]`) as launch_ros and `ros2 run`
//! pass it, and resolution of topic and service names with the node's namespace and the
//! remapping rules.
//!
//! Supported inside `--ros-args`: `-r/--remap [node:]from:=to` (including `__ns:=` and
//! `__node:=`/`__name:=`), `-p/--param name:=value` (value parsed as YAML, as rcl does),
//! `--params-file FILE` (repeatable, applied in order), `--log-level [name:=]LEVEL`, and the
//! logging on/off flags, `--enclave` (DDS Security), `--log-config-file` (accepted and ignored,
//! with a note).

use std::fmt;

/// Severity of a log line, in rcutils order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    /// Parse `debug`, `info`, `warn`/`warning`, `error`, `fatal` (any case).
    pub fn parse(s: &str) -> Option<LogLevel> {
        match s.to_ascii_lowercase().as_str() {
            "debug" => Some(LogLevel::Debug),
            "info" => Some(LogLevel::Info),
            "warn" | "warning" => Some(LogLevel::Warn),
            "error" => Some(LogLevel::Error),
            "fatal" => Some(LogLevel::Fatal),
            _ => None,
        }
    }

    /// Upper-case name as printed by rcutils.
    pub fn name(self) -> &'static str {
        match self {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
            LogLevel::Fatal => "FATAL",
        }
    }

    /// The `rcl_interfaces/msg/Log` level byte.
    pub fn rosout_byte(self) -> u8 {
        match self {
            LogLevel::Debug => 10,
            LogLevel::Info => 20,
            LogLevel::Warn => 30,
            LogLevel::Error => 40,
            LogLevel::Fatal => 50,
        }
    }
}

/// One `-r from:=to` rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// `Some(node)` for a rule written `node:from:=to`, which applies to that node only.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// The ROS part of the command line, parsed but not yet validated against the config.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// From `-r __node:=` (or `__name:=`).
    pub node_name: Option<String>,
    /// From `-r __ns:=`.
    pub namespace: Option<String>,
    /// Topic and service remappings, in command-line order.
    pub remaps: Vec<Remap>,
    /// `-p name:=value`, value as written (YAML).
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<String>,
    /// `--log-level LEVEL` (or `--log-level <this node>:=LEVEL`).
    pub log_level: Option<LogLevel>,
    /// `--disable-rosout-logs` given.
    pub disable_rosout: bool,
    /// `--disable-stdout-logs` given.
    pub disable_stdout: bool,
    /// Arguments outside `--ros-args` sections (the program's own).
    pub user_args: Vec<String>,
    /// Notes about accepted-but-ignored options, for the log.
    pub notes: Vec<String>,
    /// `--enclave NAME` (`-e`): the DDS Security enclave ([`crate::security`]).
    pub enclave: Option<String>,
}

/// A command line that cannot be parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArgError(pub String);

impl fmt::Display for ArgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArgError {}

fn split_assign(s: &str) -> Option<(&str, &str)> {
    s.split_once(":=")
}

impl RosArgs {
    /// Parse the arguments after the program name.
    pub fn parse<I, S>(args: I) -> Result<RosArgs, ArgError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let args: Vec<String> = args.into_iter().map(Into::into).collect();
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut i = 0;
        let need = |i: usize, opt: &str| -> Result<String, ArgError> {
            args.get(i + 1)
                .cloned()
                .ok_or_else(|| ArgError(format!("option {opt} needs a value")))
        };
        while i < args.len() {
            let a = args[i].as_str();
            if a == "--ros-args" {
                in_ros = true;
                i += 1;
                continue;
            }
            if !in_ros {
                out.user_args.push(a.to_string());
                i += 1;
                continue;
            }
            match a {
                "--" => {
                    in_ros = false;
                }
                "-r" | "--remap" => {
                    let v = need(i, a)?;
                    out.add_remap(&v)?;
                    i += 1;
                }
                "-p" | "--param" => {
                    let v = need(i, a)?;
                    let (name, value) = split_assign(&v)
                        .ok_or_else(|| ArgError(format!("-p expects name:=value, got '{v}'")))?;
                    if name.is_empty() {
                        return Err(ArgError(format!("-p with an empty parameter name: '{v}'")));
                    }
                    // `-p node:name:=value` is rcl's node-specific form; we keep the name part.
                    let name = name.rsplit(':').next().unwrap_or(name);
                    out.params.push((name.to_string(), value.to_string()));
                    i += 1;
                }
                "--params-file" => {
                    out.params_files.push(need(i, a)?);
                    i += 1;
                }
                "--log-level" => {
                    let v = need(i, a)?;
                    let level_text = match split_assign(&v) {
                        Some((_logger, level)) => level,
                        None => v.as_str(),
                    };
                    let level = LogLevel::parse(level_text)
                        .ok_or_else(|| ArgError(format!("unknown log level '{level_text}'")))?;
                    out.log_level = Some(level);
                    i += 1;
                }
                "-e" | "--enclave" => {
                    out.enclave = Some(need(i, a)?);
                    i += 1;
                }
                "--log-config-file" | "--log-file-name" => {
                    let v = need(i, a)?;
                    out.notes.push(format!("ignored option {a} {v}"));
                    i += 1;
                }
                "--disable-rosout-logs" => out.disable_rosout = true,
                "--enable-rosout-logs" => out.disable_rosout = false,
                "--disable-stdout-logs" => out.disable_stdout = true,
                "--enable-stdout-logs" => out.disable_stdout = false,
                "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
                other => {
                    return Err(ArgError(format!("unknown ROS argument '{other}'")));
                }
            }
            i += 1;
        }
        Ok(out)
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), ArgError> {
        let (lhs, to) = split_assign(rule)
            .ok_or_else(|| ArgError(format!("-r expects from:=to, got '{rule}'")))?;
        if to.is_empty() {
            return Err(ArgError(format!("-r with an empty target: '{rule}'")));
        }
        let (node, from) = match lhs.split_once(':') {
            Some((node, from)) => (Some(node.to_string()), from),
            None => (None, lhs),
        };
        match from {
            "__node" | "__name" => self.node_name = Some(to.to_string()),
            "__ns" => self.namespace = Some(to.to_string()),
            "" => return Err(ArgError(format!("-r with an empty source: '{rule}'"))),
            _ => self.remaps.push(Remap {
                node,
                from: from.to_string(),
                to: to.to_string(),
            }),
        }
        Ok(())
    }
}

/// Node identity and remappings, used to turn the node's relative names into absolute ones.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NameResolver {
    /// Namespace, absolute, without trailing slash unless it is `/`.
    pub namespace: String,
    /// Base name of the node.
    pub node_name: String,
    remaps: Vec<Remap>,
}

impl NameResolver {
    /// Build from parsed arguments and the default node name. Validates both names.
    pub fn new(args: &RosArgs, default_node_name: &str) -> Result<NameResolver, ArgError> {
        let node_name = args
            .node_name
            .clone()
            .unwrap_or_else(|| default_node_name.to_string());
        if node_name.is_empty()
            || !node_name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            || node_name.starts_with(|c: char| c.is_ascii_digit())
        {
            return Err(ArgError(format!(
                "invalid node name '{node_name}' (letters, digits and '_', not starting with a digit)"
            )));
        }
        let mut ns = args.namespace.clone().unwrap_or_else(|| "/".to_string());
        if !ns.starts_with('/') {
            ns.insert(0, '/');
        }
        while ns.len() > 1 && ns.ends_with('/') {
            ns.pop();
        }
        if ns.contains("//")
            || !ns
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
            || ns
                .split('/')
                .any(|t| t.starts_with(|c: char| c.is_ascii_digit()))
        {
            return Err(ArgError(format!("invalid namespace '{ns}'")));
        }
        Ok(NameResolver {
            namespace: ns,
            node_name,
            remaps: args.remaps.clone(),
        })
    }

    /// `/ns/node`.
    pub fn fully_qualified_node_name(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.node_name)
        } else {
            format!("{}/{}", self.namespace, self.node_name)
        }
    }

    /// Expand a name (relative, absolute or `~/private`) without remapping.
    pub fn expand(&self, name: &str) -> String {
        if let Some(rest) = name.strip_prefix('~') {
            let rest = rest.trim_start_matches('/');
            if rest.is_empty() {
                return self.fully_qualified_node_name();
            }
            return format!("{}/{}", self.fully_qualified_node_name(), rest);
        }
        if name.starts_with('/') {
            return name.to_string();
        }
        if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{}", self.namespace, name)
        }
    }

    /// Expand and apply the first matching remap rule: the absolute name to use on the wire.
    pub fn resolve(&self, name: &str) -> String {
        let expanded = self.expand(name);
        for r in &self.remaps {
            if let Some(node) = &r.node
                && node != &self.node_name
            {
                continue;
            }
            if self.expand(&r.from) == expanded {
                return self.expand(&r.to);
            }
        }
        expanded
    }

    /// Split an absolute name into (namespace, base) as ros2-client's `Name::new` wants it.
    pub fn split(abs: &str) -> (String, String) {
        match abs.rsplit_once('/') {
            Some(("", base)) => ("/".to_string(), base.to_string()),
            Some((ns, base)) => (ns.to_string(), base.to_string()),
            None => ("/".to_string(), abs.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> RosArgs {
        RosArgs::parse(s.split_whitespace()).unwrap()
    }

    #[test]
    fn launch_ros_style_command_line_is_understood() {
        let a = parse(
            "--ros-args -r __node:=gb1 -r __ns:=/plant/a --params-file /tmp/p.yaml \
             -p time_mode:=fast -r vibration:=vib --log-level debug --",
        );
        assert_eq!(a.node_name.as_deref(), Some("gb1"));
        assert_eq!(a.namespace.as_deref(), Some("/plant/a"));
        assert_eq!(a.params_files, ["/tmp/p.yaml"]);
        assert_eq!(a.params, [("time_mode".to_string(), "fast".to_string())]);
        assert_eq!(a.log_level, Some(LogLevel::Debug));
        assert_eq!(a.remaps.len(), 1);
        assert!(a.user_args.is_empty());
    }

    #[test]
    fn the_enclave_is_taken_for_dds_security() {
        assert_eq!(
            parse("--ros-args --enclave /gearbox_twin")
                .enclave
                .as_deref(),
            Some("/gearbox_twin")
        );
        assert_eq!(parse("--ros-args -e /a").enclave.as_deref(), Some("/a"));
        assert_eq!(parse("--ros-args -p a:=1").enclave, None);
        assert!(RosArgs::parse(["--ros-args", "--enclave"]).is_err());
    }

    #[test]
    fn arguments_outside_ros_args_are_the_programs_own() {
        let a = parse("--foo --ros-args -p a:=1 -- --bar");
        assert_eq!(a.user_args, ["--foo", "--bar"]);
    }

    #[test]
    fn bad_ros_arguments_are_errors() {
        assert!(RosArgs::parse(["--ros-args", "--bogus"]).is_err());
        assert!(RosArgs::parse(["--ros-args", "-p", "novalue"]).is_err());
        assert!(RosArgs::parse(["--ros-args", "-r"]).is_err());
        assert!(RosArgs::parse(["--ros-args", "--log-level", "loud"]).is_err());
    }

    #[test]
    fn names_resolve_with_namespace_private_and_remaps() {
        let a = parse(
            "--ros-args -r __ns:=/gb2 -r vibration:=/sensors/vib -r gearbox_twin:mesh_forces:=mf -r other:energies:=e",
        );
        let r = NameResolver::new(&a, "gearbox_twin").unwrap();
        assert_eq!(r.fully_qualified_node_name(), "/gb2/gearbox_twin");
        assert_eq!(r.resolve("vibration"), "/sensors/vib");
        assert_eq!(r.resolve("mesh_forces"), "/gb2/mf");
        assert_eq!(r.resolve("energies"), "/gb2/energies");
        assert_eq!(r.resolve("/diagnostics"), "/diagnostics");
        assert_eq!(r.resolve("~/reset"), "/gb2/gearbox_twin/reset");
        let root = NameResolver::new(&parse("--ros-args"), "gearbox_twin").unwrap();
        assert_eq!(root.resolve("vibration"), "/vibration");
        assert_eq!(
            NameResolver::split("/vibration"),
            ("/".into(), "vibration".into())
        );
        assert_eq!(NameResolver::split("/a/b/c"), ("/a/b".into(), "c".into()));
    }

    #[test]
    fn invalid_names_are_refused() {
        assert!(NameResolver::new(&parse("--ros-args -r __node:=9x"), "g").is_err());
        assert!(NameResolver::new(&parse("--ros-args -r __ns:=/a//b"), "g").is_err());
        let r = NameResolver::new(&parse("--ros-args -r __ns:=relative/"), "g").unwrap();
        assert_eq!(r.namespace, "/relative");
    }
}
