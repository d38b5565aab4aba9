//! DDS Security (SROS2) from the standard ROS 2 environment, decided before any DDS entity
//! exists, the way rcl decides it:
//!
//! - `ROS_SECURITY_ENABLE=true` (exactly) turns security on;
//! - `ROS_SECURITY_STRATEGY=Enforce` (exactly) refuses to start without valid security files;
//!   anything else is Permissive: without the files the node runs unsecured, with a WARN;
//! - the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave NAME`, else
//!   `/`; its files are in `$ROS_SECURITY_KEYSTORE/enclaves<enclave>/` with the names of
//!   [`ENCLAVE_FILES`] (the SROS2 keystore layout, `ros2 security create_enclave`).
//!
//! Security needs the cargo feature `security` (RustDDS's builtin plugins: PKI-DH
//! authentication, permissions access control, AES-GCM-GMAC crypto). Without it the node
//! refuses to start under Enforce, and says that it runs unsecured under Permissive. It fails
//! closed: a file that is found but cannot be used (a bad certificate, a signature that does not
//! verify) makes the participant fail to build, and the node exits with that error.

use std::path::{Path, PathBuf};

/// The files of an enclave, as SROS2 names them (and RustDDS's
/// `DomainParticipantSecurityConfigFiles::with_ros_default_names` reads them).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// What the environment asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecurityRequest {
    /// `ROS_SECURITY_ENABLE == "true"`.
    pub enabled: bool,
    /// `ROS_SECURITY_STRATEGY == "Enforce"`.
    pub enforce: bool,
    /// `ROS_SECURITY_KEYSTORE`, if set and not empty.
    pub keystore: Option<PathBuf>,
    /// The enclave name (absolute, `/` by default).
    pub enclave: String,
}

impl SecurityRequest {
    /// Reads the request from environment variables (`var`) and the `--enclave` argument.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>, enclave_arg: Option<&str>) -> Self {
        let enclave = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
            .filter(|s| !s.is_empty())
            .or_else(|| enclave_arg.map(str::to_string))
            .unwrap_or_else(|| "/".to_string());
        SecurityRequest {
            enabled: var("ROS_SECURITY_ENABLE").as_deref() == Some("true"),
            enforce: var("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce"),
            keystore: var("ROS_SECURITY_KEYSTORE")
                .filter(|s| !s.is_empty())
                .map(PathBuf::from),
            enclave,
        }
    }

    /// Reads the request from the process environment.
    pub fn from_env(enclave_arg: Option<&str>) -> Self {
        Self::from_vars(|k| std::env::var(k).ok(), enclave_arg)
    }
}

/// How the node opens DDS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SecurityDecision {
    /// Without security; the text is a WARN to log (security was asked for in Permissive).
    Unsecured(Option<String>),
    /// With the builtin security plugins and the files of this enclave directory.
    Secured {
        /// `<keystore>/enclaves<enclave>`.
        enclave_dir: PathBuf,
        /// The enclave name.
        enclave: String,
        /// Enforce (`true`) or Permissive.
        enforce: bool,
    },
}

/// The enclave directory of `enclave` in `keystore`, or why there is none.
fn enclave_dir(keystore: &Path, enclave: &str) -> Result<PathBuf, String> {
    if !enclave.starts_with('/') || enclave.split('/').any(|s| s == "..") {
        return Err(format!(
            "the enclave name '{enclave}' must be absolute (start with '/') and must not contain '..'"
        ));
    }
    let dir = keystore
        .join("enclaves")
        .join(enclave.trim_start_matches('/'));
    if !dir.is_dir() {
        return Err(format!(
            "no enclave directory {} (keystore {}, enclave {enclave})",
            dir.display(),
            keystore.display()
        ));
    }
    let missing: Vec<&str> = ENCLAVE_FILES
        .iter()
        .copied()
        .filter(|f| !dir.join(f).is_file())
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "the enclave directory {} lacks {}",
            dir.display(),
            missing.join(", ")
        ));
    }
    Ok(dir)
}

/// Decides how to open DDS for `request`, for a build with (`compiled`) or without the
/// security plugins. `Err` is the reason the node refuses to start.
pub fn decide(request: &SecurityRequest, compiled: bool) -> Result<SecurityDecision, String> {
    if !request.enabled {
        return Ok(SecurityDecision::Unsecured(None));
    }
    let refuse_or_warn = |why: String| {
        if request.enforce {
            Err(format!(
                "DDS Security is enforced (ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce) \
                 but {why}; refusing to start"
            ))
        } else {
            Ok(SecurityDecision::Unsecured(Some(format!(
                "DDS Security is enabled in Permissive mode but {why}: running WITHOUT security"
            ))))
        }
    };
    if !compiled {
        return refuse_or_warn(
            "this gearbox_twin_node was built without the cargo feature `security`".into(),
        );
    }
    let Some(keystore) = &request.keystore else {
        return refuse_or_warn("ROS_SECURITY_KEYSTORE is not set".into());
    };
    match enclave_dir(keystore, &request.enclave) {
        Ok(dir) => Ok(SecurityDecision::Secured {
            enclave_dir: dir,
            enclave: request.enclave.clone(),
            enforce: request.enforce,
        }),
        Err(why) => refuse_or_warn(why),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn request(vars: &[(&str, &str)], enclave: Option<&str>) -> SecurityRequest {
        let m: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityRequest::from_vars(|k| m.get(k).cloned(), enclave)
    }

    /// A keystore with one enclave `/gb` holding the six files (empty: only their presence
    /// is decided here; their contents are checked by the security plugins).
    fn keystore(files: &[&str]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "gearbox_twin_keystore_{}_{}",
            std::process::id(),
            files.len()
        ));
        let enclave = dir.join("enclaves").join("gb");
        std::fs::create_dir_all(&enclave).unwrap();
        for f in files {
            std::fs::write(enclave.join(f), b"").unwrap();
        }
        dir
    }

    /// rcl's reading of the variables: only the exact words count.
    #[test]
    fn the_environment_is_read_as_rcl_reads_it() {
        let r = request(&[], None);
        assert!(!r.enabled && !r.enforce && r.keystore.is_none());
        assert_eq!(r.enclave, "/");
        let r = request(
            &[
                ("ROS_SECURITY_ENABLE", "True"),
                ("ROS_SECURITY_STRATEGY", "enforce"),
            ],
            None,
        );
        assert!(!r.enabled && !r.enforce, "only 'true' and 'Enforce' count");
        let r = request(
            &[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "Enforce"),
                ("ROS_SECURITY_KEYSTORE", "/ks"),
            ],
            Some("/a"),
        );
        assert!(r.enabled && r.enforce);
        assert_eq!(r.keystore.as_deref(), Some(Path::new("/ks")));
        assert_eq!(r.enclave, "/a");
        let r = request(&[("ROS_SECURITY_ENCLAVE_OVERRIDE", "/b")], Some("/a"));
        assert_eq!(r.enclave, "/b", "the override wins over --enclave");
    }

    /// Issue 17 item 9: fail closed. Under Enforce a missing keystore, enclave or file, or a
    /// build without the plugins, refuses to start; under Permissive it runs unsecured with a
    /// WARN; with everything present it is secured.
    #[test]
    fn enforce_fails_closed_and_permissive_warns() {
        let all = keystore(&ENCLAVE_FILES);
        let ks = all.to_str().unwrap();
        let enforce = |extra: &[(&str, &str)], enclave| {
            let mut v = vec![
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "Enforce"),
            ];
            v.extend_from_slice(extra);
            request(&v, enclave)
        };
        // everything there
        let ok = enforce(&[("ROS_SECURITY_KEYSTORE", ks)], Some("/gb"));
        match decide(&ok, true).unwrap() {
            SecurityDecision::Secured {
                enclave_dir,
                enforce,
                ..
            } => {
                assert_eq!(enclave_dir, all.join("enclaves/gb"));
                assert!(enforce);
            }
            d => panic!("{d:?}"),
        }
        // built without the feature: refused under Enforce
        let e = decide(&ok, false).unwrap_err();
        assert!(e.contains("without the cargo feature `security`"), "{e}");
        // no keystore, an unknown enclave, a relative or escaping enclave name
        for (r, why) in [
            (enforce(&[], Some("/gb")), "ROS_SECURITY_KEYSTORE"),
            (
                enforce(&[("ROS_SECURITY_KEYSTORE", ks)], Some("/other")),
                "no enclave directory",
            ),
            (
                enforce(&[("ROS_SECURITY_KEYSTORE", ks)], Some("gb")),
                "must be absolute",
            ),
            (
                enforce(&[("ROS_SECURITY_KEYSTORE", ks)], Some("/gb/../gb")),
                "'..'",
            ),
        ] {
            let e = decide(&r, true).unwrap_err();
            assert!(e.contains(why) && e.contains("refusing to start"), "{e}");
        }
        // one file missing
        let partial = keystore(&ENCLAVE_FILES[..5]);
        let r = enforce(
            &[("ROS_SECURITY_KEYSTORE", partial.to_str().unwrap())],
            Some("/gb"),
        );
        let e = decide(&r, true).unwrap_err();
        assert!(e.contains("lacks permissions.p7s"), "{e}");
        // Permissive: the same cases run unsecured, with a warning
        let permissive = request(
            &[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_KEYSTORE", partial.to_str().unwrap()),
            ],
            Some("/gb"),
        );
        match decide(&permissive, true).unwrap() {
            SecurityDecision::Unsecured(Some(w)) => assert!(w.contains("WITHOUT security"), "{w}"),
            d => panic!("{d:?}"),
        }
        // not enabled: unsecured, nothing to say
        assert_eq!(
            decide(&request(&[], None), false).unwrap(),
            SecurityDecision::Unsecured(None)
        );
        let _ = std::fs::remove_dir_all(all);
        let _ = std::fs::remove_dir_all(partial);
    }
}
