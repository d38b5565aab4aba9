//! Grids of config overrides, shards of grids, and config files written as overrides of
//! the embedded default.

use crate::config::path::{self, Value};
use serde::{Deserialize, Serialize};

use super::StudyError;
use crate::config::{ConfigError, GearboxConfig, ValidConfig};

/// One swept parameter: a dotted config path and the values it takes, as YAML text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// Dotted config path (`meshes.sun_planet.backlash_m`, `unbalance.planets.0.phase_deg`).
    pub path: String,
    /// Values as YAML text, in sweep order.
    pub values: Vec<String>,
}

impl Axis {
    /// Parses `PATH=V1,V2,...`. Commas inside `[...]` or `{...}` do not split, so
    /// `meshes.sun_planet.transmission_error=[],[{order: 1, amplitude: 2e-5, phase_deg: 0}]`
    /// is two values. `PATH=lin(START,STOP,COUNT)` and `PATH=log(START,STOP,COUNT)` expand to
    /// COUNT evenly (geometrically) spaced numbers including both ends. Whitespace around
    /// values is dropped. Checks the syntax only; [`Grid::new`] checks the path.
    pub fn parse(spec: &str) -> Result<Axis, StudyError> {
        let bad = |reason: &str| StudyError::BadSet {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        let (path, rhs) = spec
            .split_once('=')
            .ok_or_else(|| bad("expected PATH=V1,V2,..."))?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(|k| k.trim().is_empty()) {
            return Err(bad("empty parameter path or path component"));
        }
        let rhs = rhs.trim();
        let values = if let Some(args) = range_args(rhs, "lin(").or_else(|| range_args(rhs, "log("))
        {
            let log = rhs.starts_with("log(");
            let parts: Vec<&str> = args.split(',').map(str::trim).collect();
            if parts.len() != 3 {
                return Err(bad("lin/log take (START, STOP, COUNT)"));
            }
            let a: f64 = parts[0].parse().map_err(|_| bad("START is not a number"))?;
            let b: f64 = parts[1].parse().map_err(|_| bad("STOP is not a number"))?;
            let n: usize = parts[2]
                .parse()
                .map_err(|_| bad("COUNT is not a non-negative integer"))?;
            if !(a.is_finite() && b.is_finite()) {
                return Err(bad("START and STOP must be finite"));
            }
            if log && (a <= 0.0 || b <= 0.0) {
                return Err(bad("log() needs START > 0 and STOP > 0"));
            }
            if n > 1_000_000 {
                return Err(bad("COUNT must be <= 1000000"));
            }
            (0..n)
                .map(|i| {
                    let t = if n == 1 {
                        0.0
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    let v = if log {
                        (a.ln() + t * (b.ln() - a.ln())).exp()
                    } else {
                        a + t * (b - a)
                    };
                    // exact ends
                    let v = if i == 0 {
                        a
                    } else if i + 1 == n {
                        b
                    } else {
                        v
                    };
                    // integral values as integers, so integer fields (substeps) can be swept
                    if v.fract() == 0.0 && v.abs() < 1e15 {
                        format!("{}", v as i64)
                    } else {
                        format!("{v:?}")
                    }
                })
                .collect()
        } else {
            split_top_level(rhs)?
                .into_iter()
                .map(|v| v.trim().to_string())
                .collect::<Vec<_>>()
        };
        if values.iter().any(|v| v.is_empty()) {
            return Err(bad("empty value in the list"));
        }
        if values.is_empty() {
            return Err(StudyError::EmptyGrid(format!("--set {spec} has no values")));
        }
        Ok(Axis {
            path: path.to_string(),
            values,
        })
    }
}

fn range_args<'a>(rhs: &'a str, head: &str) -> Option<&'a str> {
    rhs.strip_prefix(head)?.strip_suffix(')')
}

fn split_top_level(s: &str) -> Result<Vec<&str>, StudyError> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut start = 0;
    let mut quote: Option<char> = None;
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
        if depth < 0 {
            break;
        }
    }
    if depth != 0 || quote.is_some() {
        return Err(StudyError::BadSet {
            spec: s.to_string(),
            reason: "unbalanced brackets or quotes".into(),
        });
    }
    if !s.trim().is_empty() {
        out.push(&s[start..]);
    }
    Ok(out)
}

/// Applies `(path, value)` overrides to `base` at once and validates the result once (so a
/// combination may pass through states that alone would be invalid, e.g. changing
/// `sun_teeth` and `ring_teeth` together). The error names the first path that does not
/// exist, or the first rule the result breaks.
pub fn apply_overrides(
    base: &GearboxConfig,
    overrides: &[(String, Value)],
) -> Result<ValidConfig, ConfigError> {
    let mut root = base.to_tree();
    for (p, new) in overrides {
        path::set(&mut root, p, new.clone())?;
    }
    let (p, v) = match overrides {
        [(p, v)] => (p.clone(), path::value_text(v)),
        _ => ("(overrides)".to_string(), String::new()),
    };
    GearboxConfig::from_tree(root, &p, &v)?.validated()
}

/// The cartesian product of axes over a base config. Point `i` is decoded in mixed radix
/// with the **last axis varying fastest**, so the order is deterministic and independent of
/// how the grid is later sharded.
#[derive(Debug, Clone)]
pub struct Grid {
    base: GearboxConfig,
    axes: Vec<Axis>,
    parsed: Vec<Vec<Value>>,
    len: usize,
}

impl Grid {
    /// A grid over `base`. Errors: no axes → [`StudyError::EmptyGrid`]; an axis without
    /// values → `EmptyGrid`; a path that does not exist in `base` →
    /// [`StudyError::UnknownParameter`]; the same path twice → [`StudyError::BadSet`]; a value
    /// that is not YAML → `BadSet`; more than 10⁷ points → `BadSet`. Values are not yet
    /// validated against the config rules: call [`Grid::validate_indices`].
    pub fn new(base: GearboxConfig, axes: Vec<Axis>) -> Result<Grid, StudyError> {
        if axes.is_empty() {
            return Err(StudyError::EmptyGrid(
                "no --set PATH=V1,V2,... axis given".into(),
            ));
        }
        let mut parsed = Vec::new();
        let mut len: usize = 1;
        for (i, a) in axes.iter().enumerate() {
            if a.values.is_empty() {
                return Err(StudyError::EmptyGrid(format!(
                    "axis `{}` has no values",
                    a.path
                )));
            }
            if axes[..i].iter().any(|b| b.path == a.path) {
                return Err(StudyError::BadSet {
                    spec: a.path.clone(),
                    reason: "the same parameter is swept twice".into(),
                });
            }
            if base.get_path(&a.path).is_none() {
                return Err(StudyError::UnknownParameter {
                    path: a.path.clone(),
                    suggestion: path::suggest(&base.to_tree(), &a.path),
                });
            }
            let vals = a
                .values
                .iter()
                .map(|t| {
                    path::parse_value(&a.path, t).map_err(|e| StudyError::BadSet {
                        spec: format!("{}={t}", a.path),
                        reason: e.to_string(),
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            len = len
                .checked_mul(vals.len())
                .filter(|&l| l <= 10_000_000)
                .ok_or_else(|| StudyError::BadSet {
                    spec: a.path.clone(),
                    reason: "the grid would exceed 10^7 points".into(),
                })?;
            parsed.push(vals);
        }
        Ok(Grid {
            base,
            axes,
            parsed,
            len,
        })
    }

    /// Number of points (≥ 1).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false (a grid has at least one point); for clippy.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The base config.
    pub fn base(&self) -> &GearboxConfig {
        &self.base
    }

    /// Value index per axis of point `index` (< `len`).
    pub fn coordinates(&self, index: usize) -> Vec<usize> {
        let mut rest = index;
        let mut c = vec![0; self.axes.len()];
        for (k, vals) in self.parsed.iter().enumerate().rev() {
            c[k] = rest % vals.len();
            rest /= vals.len();
        }
        c
    }

    /// The point `index` as (path, value text) per axis.
    pub fn point(&self, index: usize) -> Vec<(String, String)> {
        self.coordinates(index)
            .iter()
            .zip(&self.axes)
            .map(|(&i, a)| (a.path.clone(), a.values[i].clone()))
            .collect()
    }

    /// The config of point `index`.
    pub fn config_at(&self, index: usize) -> Result<ValidConfig, ConfigError> {
        let ov: Vec<(String, Value)> = self
            .coordinates(index)
            .iter()
            .zip(self.axes.iter().zip(&self.parsed))
            .map(|(&i, (a, vals))| (a.path.clone(), vals[i].clone()))
            .collect();
        apply_overrides(&self.base, &ov)
    }

    /// Run id of point `index`: `run_` and the index zero-padded to the width of `len − 1`.
    pub fn run_id(&self, index: usize) -> String {
        let w = (self.len.saturating_sub(1)).to_string().len().max(3);
        format!("run_{index:0w$}")
    }

    /// Checks that every listed point validates, before anything runs; the first failure is
    /// a [`StudyError::InvalidPoint`] (or `UnknownParameter` for a path that only fails to
    /// resolve at that point, e.g. an index beyond a list shortened by another axis).
    pub fn validate_indices(&self, indices: &[usize]) -> Result<(), StudyError> {
        for &i in indices {
            self.config_at(i).map_err(|e| match e {
                ConfigError::UnknownPath { path, suggestion } => {
                    StudyError::UnknownParameter { path, suggestion }
                }
                source => StudyError::InvalidPoint {
                    index: i,
                    point: self
                        .point(i)
                        .iter()
                        .map(|(p, v)| format!("{p}={v}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    source,
                },
            })?;
        }
        Ok(())
    }
}

/// Part `index` of `count` disjoint parts of a grid: the points `i` with
/// `i mod count == index` (round-robin, so neighbouring — similarly expensive — points spread
/// over the parts). 0-based like `SLURM_ARRAY_TASK_ID` and `JOB_COMPLETION_INDEX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This part, `0 <= index < count`.
    pub index: usize,
    /// Number of parts, ≥ 1.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0-based I, `0 <= I < N`, `1 <= N <= 10^6`).
    pub fn parse(spec: &str) -> Result<Shard, StudyError> {
        let bad = |reason: &str| StudyError::BadShard {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        let (i, n) = spec
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 0/4 (0-based I)"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("I is not a non-negative integer"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a positive integer"))?;
        if count == 0 || count > 1_000_000 {
            return Err(bad("N must be in 1..=1000000"));
        }
        if index >= count {
            return Err(bad("I must be < N (I is 0-based)"));
        }
        Ok(Shard { index, count })
    }

    /// This shard's grid indices among `total` points, ascending. May be empty when
    /// `count > total`.
    pub fn indices(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}

/// Loads a config file's text. Two forms are accepted:
/// - a full [`GearboxConfig`] (what `gearbox_twin config` prints);
/// - an *override file* of the embedded default, a mapping with `overrides` (dotted path →
///   YAML value) and optional `base: default` and a free-form `scenario` block (name, paper
///   figure, claim, duration) that the loader ignores:
///   ```yaml
///   scenario: {name: load_1pct, paper: "Fig. 6"}
///   overrides:
///     operating.load_torque_n_m: 98.4
///   ```
///
/// Errors: YAML that parses as neither → `Config(Parse)`; an unknown override path →
/// `UnknownParameter`; a rule broken → `Config(Invalid)`.
pub fn load_config_text(text: &str) -> Result<ValidConfig, StudyError> {
    let v: Value =
        crate::config::path::yaml_from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
    let is_override = matches!(&v, Value::Object(m) if m.contains_key("overrides"));
    if !is_override {
        return Ok(ValidConfig::from_yaml_str(text)?);
    }
    let Value::Object(m) = v else { unreachable!() };
    for (k, val) in &m {
        match k.as_str() {
            "overrides" | "scenario" => {}
            "base" => {
                if val.as_str() != Some("default") {
                    return Err(ConfigError::Parse(format!(
                        "override file: `base` must be `default` (the embedded config), got {}",
                        path::value_text(val)
                    ))
                    .into());
                }
            }
            other => {
                return Err(ConfigError::Parse(format!(
                    "override file: unknown top-level key {other:?} (allowed: base, scenario, overrides)"
                ))
                .into());
            }
        }
    }
    let ov = match m.get("overrides") {
        Some(Value::Object(o)) => o.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        Some(Value::Null) => Vec::new(),
        _ => {
            return Err(ConfigError::Parse(
                "override file: `overrides` must map dotted paths to values".into(),
            )
            .into());
        }
    };
    Ok(apply_overrides(&GearboxConfig::embedded_default(), &ov)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(s: &str) -> Axis {
        Axis::parse(s).unwrap()
    }

    #[test]
    fn axis_parsing_respects_brackets_and_ranges() {
        let a = axis("meshes.sun_planet.backlash_m = 2e-4, 4.9e-5 ,4e-5");
        assert_eq!(a.path, "meshes.sun_planet.backlash_m");
        assert_eq!(a.values, ["2e-4", "4.9e-5", "4e-5"]);
        let a = axis(
            "meshes.sun_planet.transmission_error=[],[{order: 1, amplitude: 2e-5, phase_deg: 0}]",
        );
        assert_eq!(a.values.len(), 2);
        assert_eq!(a.values[0], "[]");
        let a = axis("operating.load_torque_n_m=lin(0, 100, 5)");
        assert_eq!(a.values, ["0", "25", "50", "75", "100"]);
        let a = axis("operating.load_torque_n_m=lin(0, 1, 3)");
        assert_eq!(a.values, ["0", "0.5", "1"]);
        let a = axis("operating.load_torque_n_m=log(1, 100, 3)");
        assert_eq!(a.values[0], "1");
        assert!((a.values[1].parse::<f64>().unwrap() - 10.0).abs() < 1e-12);
        assert_eq!(a.values[2], "100");
        // integer fields can be swept with lin()
        let g = Grid::new(
            GearboxConfig::embedded_default(),
            vec![axis("solver.substeps=lin(1, 3, 3)")],
        )
        .unwrap();
        assert_eq!(g.config_at(2).unwrap().solver.substeps, 3);
        for bad in [
            "noequals",
            "=1,2",
            "a..b=1",
            "a=1,,2",
            "a=[1,2",
            "a=lin(1,2)",
        ] {
            assert!(
                matches!(Axis::parse(bad), Err(StudyError::BadSet { .. })),
                "{bad}"
            );
        }
        assert!(matches!(Axis::parse("a="), Err(StudyError::EmptyGrid(_))));
        assert!(matches!(
            Axis::parse("a=lin(1,2,0)"),
            Err(StudyError::EmptyGrid(_))
        ));
    }

    #[test]
    fn grid_order_is_row_major_with_the_last_axis_fastest() {
        let g = Grid::new(
            GearboxConfig::embedded_default(),
            vec![
                axis("operating.load_torque_n_m=98.4,984,19680"),
                axis("meshes.sun_planet.backlash_m=2e-4,4e-5"),
            ],
        )
        .unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g.coordinates(0), [0, 0]);
        assert_eq!(g.coordinates(1), [0, 1]);
        assert_eq!(g.coordinates(5), [2, 1]);
        let c = g.config_at(3).unwrap();
        assert_eq!(c.operating.load_torque_n_m, 984.0);
        assert_eq!(c.meshes.sun_planet.backlash_m, 4e-5);
        assert_eq!(g.run_id(3), "run_003");
        g.validate_indices(&(0..6).collect::<Vec<_>>()).unwrap();
    }

    #[test]
    fn bad_grids_are_typed_errors() {
        let d = GearboxConfig::embedded_default;
        assert!(matches!(
            Grid::new(d(), vec![]),
            Err(StudyError::EmptyGrid(_))
        ));
        assert!(matches!(
            Grid::new(d(), vec![axis("meshes.nope=1,2")]),
            Err(StudyError::UnknownParameter { path, .. }) if path == "meshes.nope"
        ));
        assert!(matches!(
            Grid::new(
                d(),
                vec![axis("gears.sun_teeth=48"), axis("gears.sun_teeth=50")]
            ),
            Err(StudyError::BadSet { .. })
        ));
        let g = Grid::new(d(), vec![axis("meshes.sun_planet.backlash_m=1e-4,-1")]).unwrap();
        let e = g.validate_indices(&[0, 1]).unwrap_err();
        assert!(
            matches!(&e, StudyError::InvalidPoint { index: 1, .. }),
            "{e}"
        );
        assert!(
            e.to_string().contains("meshes.sun_planet.backlash_m"),
            "{e}"
        );
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn overrides_apply_together_and_validate_once() {
        let d = GearboxConfig::embedded_default();
        // Z_s 48 -> 58 with Z_p 37 -> 32 keeps Z_r = Z_s + 2 Z_p = 122 and (Z_s + Z_r)/5 = 36;
        // either change alone breaks the coaxial condition
        let ov = vec![
            ("gears.sun_teeth".to_string(), Value::from(58)),
            ("gears.planet_teeth".to_string(), Value::from(32)),
        ];
        let e = apply_overrides(&d, &ov[..1]).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { path, .. } if path == "gears.ring_teeth"),
            "{e}"
        );
        let c = apply_overrides(&d, &ov).unwrap();
        assert_eq!((c.gears.sun_teeth, c.gears.planet_teeth), (58, 32));
    }

    #[test]
    fn shards_partition_the_grid() {
        for n in 1..7 {
            let mut all: Vec<usize> = (0..n)
                .flat_map(|i| Shard { index: i, count: n }.indices(17))
                .collect();
            all.sort();
            assert_eq!(all, (0..17).collect::<Vec<_>>());
        }
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
        for bad in ["5/5", "1", "a/3", "1/0", "-1/3", "1/x"] {
            assert!(
                matches!(Shard::parse(bad), Err(StudyError::BadShard { .. })),
                "{bad}"
            );
        }
        assert!(Shard { index: 3, count: 8 }.indices(2).is_empty());
    }

    #[test]
    fn override_files_and_full_configs_both_load() {
        let c = load_config_text(
            "scenario: {name: x}\nbase: default\noverrides:\n  operating.load_torque_n_m: 98.4\n",
        )
        .unwrap();
        assert_eq!(c.operating.load_torque_n_m, 98.4);
        let full = GearboxConfig::embedded_default().to_yaml_string();
        assert_eq!(
            load_config_text(&full).unwrap(),
            ValidConfig::embedded_default()
        );
        assert!(matches!(
            load_config_text("overrides:\n  meshes.bogus: 1\n"),
            Err(StudyError::UnknownParameter { .. })
        ));
        assert!(matches!(
            load_config_text("overrides: {}\nextra: 1\n"),
            Err(StudyError::Config(ConfigError::Parse(_)))
        ));
        assert!(matches!(
            load_config_text("overrides:\n  operating.load_torque_n_m: -1e9\n"),
            Err(StudyError::Config(ConfigError::Invalid { .. }))
        ));
    }
}
