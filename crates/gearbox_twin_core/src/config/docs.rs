//! What each config field means and which simple rule it obeys, for tools that describe the
//! configuration (the node's parameter descriptors, `describe_parameters`).
//!
//! Nothing here is written twice. A field's description is its doc comment in the config
//! types, read from their JSON Schema (derived with `schemars`). Its rule is what the
//! validation ([`GearboxConfig::validate`]) checks: the rule helpers of the validation
//! report each interval they test ([`Bound`]) while a recording ([`field_rules`]) runs, so
//! rules that depend on other fields (the load torque within `max_load_torque_n_m`, a local
//! mode below the Nyquist frequency) come out for the configuration they are recorded on.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde_json::Value;

use super::GearboxConfig;

/// An interval rule on one numeric field, as the validation tests it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `lo <= v <= hi`, `v` finite.
    Closed {
        /// Lower end (included).
        lo: f64,
        /// Upper end (included).
        hi: f64,
    },
    /// `lo < v < hi`, `v` finite.
    Open {
        /// Lower end (excluded).
        lo: f64,
        /// Upper end (excluded).
        hi: f64,
    },
    /// `v > 0`, `v` finite.
    Positive,
    /// `v >= 0`, `v` finite.
    NonNegative,
    /// An integer `lo <= v <= hi`.
    Integer {
        /// Smallest allowed value.
        lo: i64,
        /// Largest allowed value.
        hi: i64,
    },
}

impl Bound {
    /// The rule as the validation's error message states it ("must be in [0, 2]").
    pub fn rule_text(&self) -> String {
        match *self {
            Bound::Closed { lo, hi } => format!("must be in [{lo}, {hi}]"),
            Bound::Open { lo, hi } => format!("must be in ({lo}, {hi})"),
            Bound::Positive => "must be finite and > 0".into(),
            Bound::NonNegative => "must be finite and >= 0".into(),
            Bound::Integer { lo, hi } if hi == i64::from(u32::MAX) => format!("must be >= {lo}"),
            Bound::Integer { lo, hi } => format!("must be in {lo}..={hi}"),
        }
    }

    /// Does `v` obey the rule?
    pub fn admits(&self, v: f64) -> bool {
        v.is_finite()
            && match *self {
                Bound::Closed { lo, hi } => v >= lo && v <= hi,
                Bound::Open { lo, hi } => v > lo && v < hi,
                Bound::Positive => v > 0.0,
                Bound::NonNegative => v >= 0.0,
                Bound::Integer { lo, hi } => v.fract() == 0.0 && v >= lo as f64 && v <= hi as f64,
            }
    }

    /// The rule as the closed interval of doubles it admits (`Open` and `Positive` become
    /// the neighbouring representable doubles, so the interval is exact), for
    /// `floating_point_range`; `None` for an integer rule.
    pub fn closed_f64(&self) -> Option<(f64, f64)> {
        match *self {
            Bound::Closed { lo, hi } => Some((lo, hi)),
            Bound::Open { lo, hi } => Some((lo.next_up(), hi.next_down())),
            Bound::Positive => Some((0.0f64.next_up(), f64::MAX)),
            Bound::NonNegative => Some((0.0, f64::MAX)),
            Bound::Integer { .. } => None,
        }
    }
}

thread_local! {
    /// The rules seen while a [`field_rules`] recording runs on this thread.
    static RECORDING: RefCell<Option<Vec<(String, Bound)>>> = const { RefCell::new(None) };
}

/// Called by the rule helpers of the validation: the rule `bound` is tested on `path`.
pub(super) fn note(path: &str, bound: Bound) {
    RECORDING.with(|r| {
        if let Some(v) = r.borrow_mut().as_mut() {
            v.push((path.to_string(), bound));
        }
    });
}

/// The interval rules the validation tests on `cfg`, by dotted field path (the last one
/// tested wins where a field is tested twice). A rule that is checked only when another
/// field has some value appears only for configs where it is checked.
pub fn field_rules(cfg: &GearboxConfig) -> BTreeMap<String, Bound> {
    RECORDING.with(|r| *r.borrow_mut() = Some(Vec::new()));
    // the outcome does not matter here: every rule before the first failure is recorded,
    // and a valid config records them all
    let _ = cfg.validate();
    let seen = RECORDING
        .with(|r| r.borrow_mut().take())
        .unwrap_or_default();
    seen.into_iter().collect()
}

/// The JSON Schema of [`GearboxConfig`] (from the doc comments of the config types).
fn schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        serde_json::to_value(schemars::schema_for!(GearboxConfig)).expect("schema serializes")
    })
}

/// Follows `$ref`, and takes the non-null branch of an optional (`anyOf` with `null`).
fn resolve<'a>(root: &'a Value, mut node: &'a Value) -> &'a Value {
    for _ in 0..16 {
        if let Some(r) = node.get("$ref").and_then(Value::as_str) {
            let Some(name) = r.strip_prefix("#/$defs/") else {
                return node;
            };
            match root.get("$defs").and_then(|d| d.get(name)) {
                Some(n) => node = n,
                None => return node,
            }
        } else if let Some(branches) = node
            .get("anyOf")
            .or_else(|| node.get("oneOf"))
            .and_then(Value::as_array)
        {
            let non_null: Vec<&Value> = branches
                .iter()
                .filter(|b| b.get("type").and_then(Value::as_str) != Some("null"))
                .collect();
            match non_null.as_slice() {
                [one] if one.get("properties").is_some() || one.get("$ref").is_some() => node = one,
                _ => return node,
            }
        } else {
            return node;
        }
    }
    node
}

/// A doc comment as one line: newlines joined, intra-doc links reduced to their text.
fn one_line(doc: &str) -> String {
    let mut s = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    for (from, to) in [("[`", "`"), ("`]", "`")] {
        s = s.replace(from, to);
    }
    s
}

/// The head of a record's doc comment, as context for its fields: up to the first
/// parenthesis, colon or sentence end ("Sun gear (with its share …" gives "Sun gear").
fn head(doc: &str) -> String {
    let line = one_line(doc);
    let end = [" (", ": ", ". ", ", "]
        .iter()
        .filter_map(|sep| line.find(sep))
        .min()
        .unwrap_or(line.len());
    line[..end].trim_end_matches('.').to_string()
}

/// The first sentence of a doc comment, on one line (a full stop followed by a capital ends
/// it, except after an abbreviation).
fn first_sentence(doc: &str) -> String {
    let line = one_line(doc);
    let bytes = line.as_bytes();
    for (i, _) in line.match_indices(". ") {
        let next_is_capital = bytes.get(i + 2).is_some_and(|b| b.is_ascii_uppercase());
        let word = line[..i].rsplit(' ').next().unwrap_or("");
        let abbreviation = ["e.g", "i.e", "Eq", "Eqs", "cf", "Fig", "Figs", "vs"].contains(&word);
        if next_is_capital && !abbreviation {
            return line[..=i].to_string();
        }
    }
    line
}

/// The description of the field at a dotted path (`supports.sun.stiffness.2`), from the
/// doc comments of the config types: the first sentence of the field's own comment, after
/// the head of its parent's comment when the field is nested (which support, body or mesh
/// it belongs to). `None` for a path the schema does not have.
pub fn description(path: &str) -> Option<String> {
    let root = schema();
    let mut node = root;
    let mut docs: Vec<String> = Vec::new();
    for seg in path.split('.') {
        let here = resolve(root, node);
        let next = if seg.parse::<usize>().is_ok() {
            here.get("items")?
        } else {
            here.get("properties")?.get(seg)?
        };
        if let Some(d) = next.get("description").and_then(Value::as_str) {
            docs.push(d.to_string());
        } else if let Some(d) = resolve(root, next)
            .get("description")
            .and_then(Value::as_str)
        {
            docs.push(d.to_string());
        }
        node = next;
    }
    let leaf = first_sentence(&docs.pop()?);
    match docs.pop() {
        Some(parent) if path.split('.').count() > 2 => Some(format!("{}: {leaf}", head(&parent))),
        _ => Some(leaf),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptions_come_from_the_doc_comments_of_the_config_types() {
        // the doc comment of `GearsConfig::normal_module_m`
        assert_eq!(
            description("gears.normal_module_m").as_deref(),
            Some("Normal module [m].")
        );
        // a field of a record used in several places names the record first
        let d = description("bodies.sun.mass_kg").unwrap();
        assert!(d.ends_with("Mass [kg]."), "{d}");
        assert_ne!(d, description("bodies.ring.mass_kg").unwrap());
        // sequence elements take the sequence's comment
        assert!(
            description("gears.planet_angles_deg.3")
                .unwrap()
                .contains("[deg]")
        );
        assert_eq!(description("gears.no_such_field"), None);
        assert_eq!(description("gears.normal_module_m.0"), None);
        // every scalar leaf of the default has one, on one line
        for (path, _) in GearboxConfig::embedded_default().leaf_paths() {
            let d = description(&path).unwrap_or_else(|| panic!("{path}: no description"));
            assert!(!d.is_empty() && !d.contains('\n'), "{path}: {d:?}");
        }
    }

    #[test]
    fn rules_are_recorded_as_the_validation_tests_them() {
        let cfg = GearboxConfig::embedded_default();
        let rules = field_rules(&cfg);
        assert_eq!(
            rules.get("gears.normal_pressure_angle_deg"),
            Some(&Bound::Closed { lo: 10.0, hi: 35.0 })
        );
        assert_eq!(rules.get("bodies.sun.mass_kg"), Some(&Bound::Positive));
        assert_eq!(
            rules.get("supports.sun.stiffness.5"),
            Some(&Bound::NonNegative)
        );
        // a rule that depends on another field follows it
        let max = cfg.operating.max_load_torque_n_m;
        assert_eq!(
            rules.get("operating.load_torque_n_m"),
            Some(&Bound::Closed { lo: -max, hi: max })
        );
        // and what the recording says is what the validation enforces: a value just
        // outside each closed interval is refused, naming the field
        for (path, bound) in &rules {
            let Some((lo, hi)) = bound.closed_f64() else {
                continue;
            };
            for bad in [lo.next_down(), hi.next_up()] {
                if bad.is_finite() {
                    let mut c = cfg.clone();
                    if c.set_path(path, &format!("{bad:e}")).is_err() {
                        continue; // an integer field: a fractional value does not parse
                    }
                    let e = c.validate().expect_err(path);
                    assert!(e.to_string().contains(path.as_str()), "{path}: {e}");
                }
            }
        }
        // no recording runs outside `field_rules`
        assert!(RECORDING.with(|r| r.borrow().is_none()));
    }

    #[test]
    fn closed_intervals_are_exact() {
        let (lo, hi) = Bound::Open { lo: 0.0, hi: 1.0 }.closed_f64().unwrap();
        assert!(lo > 0.0 && hi < 1.0);
        assert!(Bound::Open { lo: 0.0, hi: 1.0 }.admits(lo));
        assert!(!Bound::Open { lo: 0.0, hi: 1.0 }.admits(0.0));
        assert_eq!(Bound::Positive.closed_f64().unwrap().0, f64::from_bits(1));
        assert!(Bound::Integer { lo: 1, hi: 20 }.admits(20.0));
        assert!(!Bound::Integer { lo: 1, hi: 20 }.admits(1.5));
    }
}
