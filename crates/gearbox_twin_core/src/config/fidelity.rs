//! The serde types of the model fidelity and the member shafts (`model:`) and their
//! validation; the flexible blocks built from them are in [`crate::flex`].

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Dof, DofSet, GearboxConfig};
use crate::geometry::Arrangement;
use crate::shaft::{
    DiskConfig, MaterialConfig, RayleighConfig, SegmentConfig, ShaftLine, ShaftLineConfig,
};

/// Which model of the gear bodies and their shafts the engine builds.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// Rigid bodies on lumped supports (the engine's lumped-parameter model).
    #[default]
    Rigid,
    /// Finite-element shafts reduced by Craig–Bampton (for real time).
    FlexibleReduced,
    /// Finite-element shafts, unreduced (the offline reference).
    FlexibleFull,
}

/// `model:` section of the gearbox config. Structural (it changes the state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// `rigid` (default), `flexible_reduced` or `flexible_full`.
    #[serde(default)]
    pub fidelity: Fidelity,
    /// Fixed-interface modes of each shaft kept below this frequency [Hz] (reduced fidelity);
    /// default 20000, > 0.
    #[serde(default = "default_cutoff")]
    pub cutoff_frequency_hz: f64,
    /// The member shafts; required unless `fidelity` is `rigid`.
    #[serde(default)]
    pub shafts: Option<MemberShaftsConfig>,
}

fn default_cutoff() -> f64 {
    20_000.0
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            fidelity: Fidelity::Rigid,
            cutoff_frequency_hz: default_cutoff(),
            shafts: None,
        }
    }
}

/// One shaft per member kind (every planet gets the planet shaft).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MemberShaftsConfig {
    /// Sun and its input (quill) shaft.
    pub sun: MemberShaftConfig,
    /// Planet gear with its journals.
    pub planet: MemberShaftConfig,
    /// Ring gear and the output shaft it is bolted to.
    pub ring: MemberShaftConfig,
}

/// A member's shaft line. Stations are segment ends (station 0 = the first segment's start);
/// the shaft axis is the gear axis (`+z`), and the gear node sits at the body centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MemberShaftConfig {
    /// Station of the gear: the body's mass and inertias (`bodies.*`) become a rigid disk
    /// there.
    pub gear_station: usize,
    /// Shaft material: the default of the segments.
    pub material: MaterialConfig,
    /// Uniform segments in order (see [`SegmentConfig`]).
    pub segments: Vec<SegmentConfig>,
    /// Bearings to the housing (star: the carrier is the housing's torsion bracket).
    #[serde(default)]
    pub bearings: Vec<ShaftBearingConfig>,
    /// Rayleigh damping of the shaft (`α M + β K_shaft`); default none.
    #[serde(default)]
    pub rayleigh: RayleighConfig,
}

/// Shaft bearing: between a shaft station and the housing, in the member's support frame (global
/// `x, y, z` for sun and ring; radial, tangential, axial for a planet, as the rigid planet
/// bearings).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShaftBearingConfig {
    /// Support name: as given for sun and ring (`sun_support`, `input_shaft`,
    /// `ring_support`, …), prefixed `planet<i>_` for planets (`bearing_left` →
    /// `planet1_bearing_left`). The housing path recognises the rigid model's names.
    pub name: String,
    /// Station index.
    pub station: usize,
    /// Stiffness on `[x, y, z, rx, ry, rz]` [N/m, N m/rad], each ≥ 0.
    pub stiffness: [f64; 6],
    /// Damping ratio ζ of each direction, `c = 2ζ√(k m)` with the gear body's mass or inertia
    /// (as the rigid supports); default 0, in [0, 2].
    #[serde(default)]
    pub damping_ratio: f64,
    /// Cross-coupled lateral stiffness `[k_xy, k_yx]` [N/m] (x force per y displacement and
    /// y per x); default 0.
    #[serde(default)]
    pub cross_stiffness_n_m: [f64; 2],
}

pub(crate) fn shaft_error(path: &str, e: crate::shaft::ShaftError) -> ConfigError {
    match e {
        crate::shaft::ShaftError::InvalidField { field, value, rule } => ConfigError::Invalid {
            path: format!("{path}.{}", field.replace('[', ".").replace(']', "")),
            value,
            rule: rule.to_string(),
        },
        other => ConfigError::Invalid {
            path: path.to_string(),
            value: "shaft line".into(),
            rule: other.to_string(),
        },
    }
}

pub(crate) fn invalid(path: String, value: impl std::fmt::Display, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        path,
        value: value.to_string(),
        rule: rule.to_string(),
    }
}

impl MemberShaftConfig {
    /// The validated shaft line with the gear disk (mass `m`, inertias `ip`, `id`) and
    /// without bearings (they are added by the engine as support rows).
    pub(crate) fn line(
        &self,
        path: &str,
        m: f64,
        ip: f64,
        id: f64,
    ) -> Result<ShaftLine, ConfigError> {
        let cfg = ShaftLineConfig {
            material: self.material.clone(),
            segments: self.segments.clone(),
            disks: vec![DiskConfig {
                station: self.gear_station,
                mass_kg: Some(m),
                polar_inertia_kg_m2: Some(ip),
                diametral_inertia_kg_m2: Some(id),
                outer_diameter_m: None,
                inner_diameter_m: None,
                width_m: None,
                density_kg_m3: None,
            }],
            bearings: Vec::new(),
            constraints: Vec::new(),
            rayleigh: self.rayleigh,
            analysis: Default::default(),
        };
        let line = cfg.validate().map_err(|e| shaft_error(path, e))?;
        let n_st = line.station_nodes.len();
        if self.gear_station >= n_st {
            return Err(invalid(
                format!("{path}.gear_station"),
                self.gear_station,
                &format!("must be a station index < {n_st}"),
            ));
        }
        let mut names: Vec<&str> = Vec::new();
        for (i, b) in self.bearings.iter().enumerate() {
            let p = format!("{path}.bearings.{i}");
            if b.name.is_empty() || names.contains(&b.name.as_str()) {
                return Err(invalid(
                    format!("{p}.name"),
                    format!("{:?}", b.name),
                    "must be non-empty and unique within the shaft",
                ));
            }
            names.push(&b.name);
            if b.station >= n_st {
                return Err(invalid(
                    format!("{p}.station"),
                    b.station,
                    &format!("must be a station index < {n_st}"),
                ));
            }
            for (k, s) in b.stiffness.iter().enumerate() {
                if !(s.is_finite() && *s >= 0.0) {
                    return Err(invalid(
                        format!("{p}.stiffness.{k}"),
                        s,
                        "must be finite and >= 0",
                    ));
                }
            }
            for (k, s) in b.cross_stiffness_n_m.iter().enumerate() {
                if !s.is_finite() {
                    return Err(invalid(
                        format!("{p}.cross_stiffness_n_m.{k}"),
                        s,
                        "must be finite",
                    ));
                }
            }
            if !(b.damping_ratio.is_finite() && (0.0..=2.0).contains(&b.damping_ratio)) {
                return Err(invalid(
                    format!("{p}.damping_ratio"),
                    b.damping_ratio,
                    "must be in [0, 2]",
                ));
            }
        }
        Ok(line)
    }
}

/// Checks the `model` section (called by [`GearboxConfig::validate`]).
pub fn validate(cfg: &GearboxConfig) -> Result<(), ConfigError> {
    let m = &cfg.model;
    if !(m.cutoff_frequency_hz.is_finite() && m.cutoff_frequency_hz > 0.0) {
        return Err(invalid(
            "model.cutoff_frequency_hz".into(),
            m.cutoff_frequency_hz,
            "must be finite and > 0",
        ));
    }
    if let Some(s) = &m.shafts {
        let b = &cfg.bodies;
        for (name, sh, body) in [
            ("sun", &s.sun, &b.sun),
            ("planet", &s.planet, &b.planet),
            ("ring", &s.ring, &b.ring),
        ] {
            sh.line(
                &format!("model.shafts.{name}"),
                body.mass_kg,
                body.polar_inertia_kg_m2,
                body.diametral_inertia_kg_m2,
            )?;
        }
    }
    if m.fidelity == Fidelity::Rigid {
        return Ok(());
    }
    let rule = |r: &str| {
        Err(invalid(
            "model.fidelity".into(),
            fidelity_name(m.fidelity),
            r,
        ))
    };
    if m.shafts.is_none() {
        return rule("needs model.shafts");
    }
    if cfg.gears.arrangement != Arrangement::Star {
        return rule("flexible shafts need gears.arrangement: star");
    }
    if cfg.supports.carrier.stiffness[5] > 0.0 {
        return rule(
            "flexible shafts need the star carrier held rigidly (supports.carrier.stiffness rz \
             0): their bearings are fixed in the housing",
        );
    }
    let b = &cfg.bodies;
    let full = |d: &Option<Vec<Dof>>| match d {
        Some(d) => Dof::ALL.iter().all(|x| d.contains(x)),
        None => b.dof_set == DofSet::Full,
    };
    if !(full(&b.sun.dofs) && full(&b.planet.dofs) && full(&b.ring.dofs)) {
        return rule("flexible shafts need all six DOFs on sun, planets and ring");
    }
    Ok(())
}

fn fidelity_name(f: Fidelity) -> &'static str {
    match f {
        Fidelity::Rigid => "rigid",
        Fidelity::FlexibleReduced => "flexible_reduced",
        Fidelity::FlexibleFull => "flexible_full",
    }
}
