//! What the node does once at start: the configuration (embedded default, parameter files,
//! `-p` overrides), the DDS participant (ROS environment variables), and the process-level
//! real-time settings (memory locking, thread priorities).

use std::net::{IpAddr, Ipv4Addr};

use anyhow::anyhow;
use rustdds::DomainParticipantBuilder;

use gearbox_twin_core::model::Model;

use super::Logger;
use crate::args::{NameResolver, RosArgs};
use crate::params::{NodeConfig, parameters_from_file_text, yaml_to_parameter};
use crate::security::SecurityDecision;

/// Load the configuration: embedded default, then the parameter files, then `-p` overrides.
/// Problems are collected (and the offending entries skipped), never fatal.
pub(super) fn load_config(args: &RosArgs, resolver: &NameResolver) -> (NodeConfig, Vec<String>) {
    let mut cfg = NodeConfig::embedded_default();
    let mut warnings = Vec::new();
    let fq = resolver.fully_qualified_node_name();
    let apply = |cfg: &mut NodeConfig,
                 warnings: &mut Vec<String>,
                 origin: &str,
                 name: &str,
                 v: &gearbox_twin_core::config::path::Value| {
        if name == "use_sim_time" {
            return;
        }
        match yaml_to_parameter(v) {
            None => warnings.push(format!("{origin}: {name}: unsupported value {v:?}")),
            Some(p) => {
                if let Err(e) = cfg.apply(name, &p, false) {
                    warnings.push(format!("{origin}: {e}"));
                }
            }
        }
    };
    for file in &args.params_files {
        match std::fs::read_to_string(file) {
            Err(e) => warnings.push(format!("cannot read parameter file {file}: {e}")),
            Ok(text) => match parameters_from_file_text(&text, &fq, &resolver.node_name) {
                Err(e) => warnings.push(format!("parameter file {file} ignored: {e}")),
                Ok(params) => {
                    for (name, v) in params {
                        apply(&mut cfg, &mut warnings, file, &name, &v);
                    }
                }
            },
        }
    }
    for (name, text) in &args.params {
        match serde_saphyr::from_str::<gearbox_twin_core::config::path::Value>(text) {
            Ok(v) => apply(&mut cfg, &mut warnings, "-p", name, &v),
            Err(e) => warnings.push(format!("-p {name}:={text}: not valid YAML: {e}")),
        }
    }
    // Entries are validated one by one; check the whole once more.
    if let Err(e) = Model::new(&cfg.gearbox) {
        warnings.push(format!(
            "configuration as a whole refused ({e}); using the embedded default"
        ));
        cfg.gearbox = gearbox_twin_core::config::ValidConfig::embedded_default();
    }
    (cfg, warnings)
}

/// Build the DDS participant honouring ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE
/// (ros2-client's `Context::new` ignores both), and DDS Security as `security` decided it
/// ([`crate::security::decide`]).
pub(super) fn participant(
    log: &Logger,
    security: &SecurityDecision,
) -> anyhow::Result<rustdds::DomainParticipant> {
    let domain_id = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => d,
            _ => {
                log.warn(&format!(
                    "ROS_DOMAIN_ID = '{s}' is not a domain id 0..=232; using 0"
                ));
                0
            }
        },
        _ => 0,
    };
    let range = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").unwrap_or_default();
    let localhost_only = std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v.trim() == "1");
    let mut b = DomainParticipantBuilder::new(domain_id);
    match range.trim() {
        "LOCALHOST" => {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        "OFF" => {
            log.warn(
                "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF is not supported by RustDDS; using LOCALHOST",
            );
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        "" | "SUBNET" | "SYSTEM_DEFAULT" => {
            if localhost_only {
                b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
            }
        }
        other => log.warn(&format!(
            "ROS_AUTOMATIC_DISCOVERY_RANGE = '{other}' not understood; using SUBNET"
        )),
    }
    if std::env::var("ROS_STATIC_PEERS").is_ok_and(|v| !v.trim().is_empty()) {
        log.warn("ROS_STATIC_PEERS is not supported by this node and is ignored");
    }
    log.info(&format!(
        "DDS domain {domain_id}, discovery range {}",
        if range.is_empty() {
            "SUBNET (default)"
        } else {
            range.as_str()
        }
    ));
    match security {
        SecurityDecision::Unsecured(None) => {}
        SecurityDecision::Unsecured(Some(warning)) => log.warn(warning),
        SecurityDecision::Secured {
            enclave_dir,
            enclave,
            enforce,
        } => {
            log.info(&format!(
                "DDS Security: enclave {enclave} ({}), {}",
                enclave_dir.display(),
                if *enforce { "Enforce" } else { "Permissive" }
            ));
            b = secured(b, enclave_dir)?;
        }
    }
    b.build().map_err(|e| match security {
        SecurityDecision::Secured { enclave_dir, .. } => anyhow!(
            "cannot create the secured DDS participant with the files of {} (a certificate, key, \
             governance or permissions document that does not verify?): {e:?}",
            enclave_dir.display()
        ),
        _ => anyhow!("cannot create the DDS participant: {e:?}"),
    })
}

/// The participant builder with RustDDS's builtin security plugins on the SROS2 files of
/// `enclave_dir` (unencrypted private key, as `ros2 security create_enclave` writes it).
#[cfg(feature = "security")]
fn secured(
    b: DomainParticipantBuilder,
    enclave_dir: &std::path::Path,
) -> anyhow::Result<DomainParticipantBuilder> {
    Ok(b.builtin_security(
        rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
            enclave_dir,
            String::new(),
        ),
    ))
}

/// Without the security plugins nothing is secured; `decide` never asks for it.
#[cfg(not(feature = "security"))]
fn secured(
    _b: DomainParticipantBuilder,
    _enclave_dir: &std::path::Path,
) -> anyhow::Result<DomainParticipantBuilder> {
    Err(anyhow!(
        "DDS Security needs a gearbox_twin_node built with the cargo feature `security`"
    ))
}

/// Lock the pages mapped now (the executable's code, the model, the threads' stacks) in RAM.
/// Without it the kernel may page out code the physics thread runs only now and then (this
/// VM's DAMON reclaim does), and the next run stalls on reading it back. MCL_CURRENT only:
/// later allocations are not locked, so a small `ulimit -l` can never make them fail.
pub(super) fn lock_memory(log: &Logger) {
    // SAFETY: plain syscall without pointers.
    if unsafe { libc::mlockall(libc::MCL_CURRENT) } == 0 {
        log.info("memory locked (mlockall MCL_CURRENT)");
    } else {
        log.warn(&format!(
            "cannot lock memory ({}; needs CAP_IPC_LOCK or a larger `ulimit -l`): pages may be \
             paged out and stall the physics thread; set realtime.lock_memory: false to silence",
            std::io::Error::last_os_error()
        ));
    }
}

/// Raise the calling thread's nice value by `by` (a lower priority; needs no privilege).
pub(super) fn lower_own_priority(by: i32, log: &Logger) {
    // SAFETY: plain syscalls on the calling thread (gettid; setpriority on that thread id).
    let rc = unsafe {
        let tid = libc::gettid();
        let now = libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t);
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, (now + by).min(19))
    };
    if rc != 0 {
        log.warn(&format!(
            "cannot lower the features thread's priority ({}); it runs at normal priority",
            std::io::Error::last_os_error()
        ));
    }
}

/// Put every thread of this process except the physics thread under SCHED_FIFO `priority`.
pub(super) fn fifo_other_threads(priority: i64, log: &Logger) {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        log.warn("cannot list /proc/self/task: output threads keep normal scheduling");
        return;
    };
    let mut done = Vec::new();
    for t in tasks.flatten() {
        let Some(tid) = t
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<libc::pid_t>().ok())
        else {
            continue;
        };
        let comm = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
        let comm = comm.trim();
        if comm == "gearbox_physics" || comm == "gearbox_feat" {
            // the physics has its own priority; the features stay in the background
            continue;
        }
        let param = libc::sched_param {
            sched_priority: priority as libc::c_int,
        };
        // SAFETY: syscall on a thread id of this process with a valid sched_param.
        if unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) } == 0 {
            done.push(comm.to_string());
        }
    }
    log.info(&format!(
        "SCHED_FIFO priority {priority} for threads {done:?}"
    ));
}
