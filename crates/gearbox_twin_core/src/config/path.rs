//! Dotted paths into the configuration tree: the one walker behind the CLI's `--set`, the
//! sweeps' grid axes and override files (`studies::grid`) and the node's `gearbox.<path>`
//! parameters.
//!
//! A path names a leaf or a subtree of the config as serialized: mapping keys joined by `.`,
//! sequence elements by their index (`gears.planet_angles_deg.2`). Values are
//! [`Value`]s, the dynamic tree of the YAML data model (maps, sequences, strings, numbers,
//! booleans, null). A path that does not exist is an error that names the nearest existing
//! path ("did you mean").

use super::ConfigError;

/// The dynamic tree of a config (maps, sequences and scalars). Maps are ordered by key.
pub type Value = serde_json::Value;

/// Largest edit distance (Levenshtein, on the whole dotted path) at which a suggestion is
/// offered for an unknown path.
const MAX_SUGGESTION_DISTANCE: usize = 4;

/// The subtree at `path`, if it exists.
pub fn get<'a>(root: &'a Value, path: &str) -> Option<&'a Value> {
    let mut cur = root;
    for key in path.split('.') {
        cur = match cur {
            Value::Object(m) => m.get(key)?,
            Value::Array(s) => s.get(key.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// The subtree at `path`, mutable; an unknown path is [`ConfigError::UnknownPath`] with the
/// nearest existing path as suggestion.
pub fn get_mut<'a>(root: &'a mut Value, path: &str) -> Result<&'a mut Value, ConfigError> {
    if get(root, path).is_none() {
        return Err(unknown(root, path));
    }
    let mut cur = root;
    for key in path.split('.') {
        cur = match cur {
            Value::Object(m) => m.get_mut(key).expect("checked above"),
            Value::Array(s) => s
                .get_mut(key.parse::<usize>().expect("checked above"))
                .expect("checked above"),
            _ => unreachable!("checked above"),
        };
    }
    Ok(cur)
}

/// Replaces the subtree at `path` by `new`.
pub fn set(root: &mut Value, path: &str, new: Value) -> Result<(), ConfigError> {
    *get_mut(root, path)? = new;
    Ok(())
}

/// Every scalar leaf as (dotted path, value), maps in key order, sequences by index.
pub fn leaves(root: &Value) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    collect_leaves("", root, &mut out);
    out
}

/// Every path of the tree (leaves and inner nodes), for suggestions.
fn all_paths(root: &Value) -> Vec<String> {
    fn walk(prefix: &str, v: &Value, out: &mut Vec<String>) {
        let children: Vec<(String, &Value)> = match v {
            Value::Object(m) => m.iter().map(|(k, c)| (k.clone(), c)).collect(),
            Value::Array(s) => s
                .iter()
                .enumerate()
                .map(|(i, c)| (i.to_string(), c))
                .collect(),
            _ => return,
        };
        for (k, c) in children {
            let p = join(prefix, &k);
            out.push(p.clone());
            walk(&p, c, out);
        }
    }
    let mut out = Vec::new();
    walk("", root, &mut out);
    out
}

/// The existing path nearest to `path` (Levenshtein distance at most
/// [`MAX_SUGGESTION_DISTANCE`], or the same last key under another parent), if any.
pub fn suggest(root: &Value, path: &str) -> Option<String> {
    let paths = all_paths(root);
    let best = paths
        .iter()
        .map(|p| (strsim::levenshtein(p, path), p))
        .min_by_key(|(d, _)| *d)
        .filter(|(d, _)| *d <= MAX_SUGGESTION_DISTANCE)
        .map(|(_, p)| p.clone());
    best.or_else(|| {
        // a right key under the wrong parent (`solver.backlash_m`): the unique path that
        // ends with the same key
        let last = path.rsplit('.').next()?;
        let mut same = paths.iter().filter(|p| p.rsplit('.').next() == Some(last));
        match (same.next(), same.next()) {
            (Some(p), None) => Some(p.clone()),
            _ => None,
        }
    })
}

fn unknown(root: &Value, path: &str) -> ConfigError {
    ConfigError::UnknownPath {
        path: path.to_string(),
        suggestion: suggest(root, path),
    }
}

/// Deserializes YAML text as every config reader here does: YAML 1.2 booleans only
/// (`true`/`false`), so that `y`, `n`, `yes`, `no`, `on` and `off` are the strings they look
/// like, such as the DOF `y` in `dofs: [x, y, rz]`, not the booleans of YAML 1.1.
pub fn yaml_from_str<'de, T: serde::Deserialize<'de>>(
    text: &'de str,
) -> Result<T, serde_saphyr::Error> {
    let mut options = serde_saphyr::Options::default();
    options.strict_booleans = true;
    serde_saphyr::from_str_with_options(text, options)
}

/// A value written as YAML text (`5e-5`, `[1, 2]`, `null`, `{kind: spall}`). Non-finite
/// numbers (`.nan`, `.inf`) are refused here: the tree has no representation for them and no
/// config field accepts them.
pub fn parse_value(path: &str, text: &str) -> Result<Value, ConfigError> {
    if let Ok(x) = yaml_from_str::<f64>(text)
        && !x.is_finite()
    {
        return Err(ConfigError::Invalid {
            path: path.to_string(),
            value: text.trim().to_string(),
            rule: "must be finite".into(),
        });
    }
    yaml_from_str::<Value>(text).map_err(|e| ConfigError::Invalid {
        path: path.to_string(),
        value: text.to_string(),
        rule: format!("not YAML: {e}"),
    })
}

/// A value as one line of YAML-compatible text (flow style: `5e-05`, `[1, 2]`, `"text"`).
pub fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn join(prefix: &str, k: &str) -> String {
    if prefix.is_empty() {
        k.to_string()
    } else {
        format!("{prefix}.{k}")
    }
}

fn collect_leaves(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, val) in m {
                collect_leaves(&join(prefix, k), val, out);
            }
        }
        Value::Array(s) => {
            for (i, val) in s.iter().enumerate() {
                collect_leaves(&join(prefix, &i.to_string()), val, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GearboxConfig;

    fn default_tree() -> Value {
        serde_json::to_value(GearboxConfig::embedded_default()).unwrap()
    }

    #[test]
    fn get_set_and_leaves_agree() {
        let mut t = default_tree();
        let p = "meshes.sun_planet.backlash_m";
        set(&mut t, p, serde_json::json!(5e-5)).unwrap();
        assert_eq!(get(&t, p), Some(&serde_json::json!(5e-5)));
        let l = leaves(&t);
        assert!(
            l.iter()
                .any(|(k, v)| k == p && *v == serde_json::json!(5e-5))
        );
        // sequence elements by index
        assert!(get(&t, "gears.planet_angles_deg.2").is_some());
        assert!(get(&t, "gears.planet_angles_deg.99").is_none());
    }

    #[test]
    fn unknown_paths_name_the_nearest() {
        let mut t = default_tree();
        let e = set(&mut t, "meshes.sun_planet.backlsh_m", Value::Null).unwrap_err();
        assert_eq!(
            e,
            ConfigError::UnknownPath {
                path: "meshes.sun_planet.backlsh_m".into(),
                suggestion: Some("meshes.sun_planet.backlash_m".into()),
            }
        );
        assert!(
            e.to_string()
                .contains("did you mean `meshes.sun_planet.backlash_m`")
        );
        // the right key under a wrong parent
        assert_eq!(
            suggest(&t, "solver.input_speed_rpm").as_deref(),
            Some("operating.input_speed_rpm")
        );
        // nothing near
        assert_eq!(suggest(&t, "completely.different.thing"), None);
    }

    #[test]
    fn values_parse_as_yaml_and_non_finite_is_refused() {
        assert_eq!(parse_value("x", "5e-5").unwrap(), serde_json::json!(5e-5));
        assert_eq!(
            parse_value("x", "[1, 2]").unwrap(),
            serde_json::json!([1, 2])
        );
        assert_eq!(
            parse_value("x", "{kind: spall}").unwrap(),
            serde_json::json!({"kind": "spall"})
        );
        for bad in [".nan", ".inf", "-.inf"] {
            let e = parse_value("x", bad).unwrap_err();
            assert!(e.to_string().contains("must be finite"), "{bad}: {e}");
        }
    }
}
