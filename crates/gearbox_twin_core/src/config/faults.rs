//! The serde types of the configured faults (`faults:`) and their validation; the fault
//! models that act on the physics are in [`crate::faults`].

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, GearboxConfig};

/// A member of the gear set, written `sun`, `ring`, `carrier` or `planet1` … `planetN`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(try_from = "String", into = "String")]
pub enum Member {
    /// The sun gear.
    Sun,
    /// Planet by 0-based index (written 1-based: `planet1`).
    Planet(usize),
    /// The ring gear.
    Ring,
    /// The carrier.
    Carrier,
}

impl TryFrom<String> for Member {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "sun" => Ok(Member::Sun),
            "ring" => Ok(Member::Ring),
            "carrier" => Ok(Member::Carrier),
            p => p
                .strip_prefix("planet")
                .and_then(|n| n.parse::<usize>().ok())
                .filter(|n| *n >= 1)
                .map(|n| Member::Planet(n - 1))
                .ok_or_else(|| format!("unknown member `{s}` (sun, ring, carrier, planet1..)")),
        }
    }
}

impl From<Member> for String {
    fn from(m: Member) -> String {
        m.name()
    }
}

impl Member {
    /// Text form (`planet3`).
    pub fn name(self) -> String {
        match self {
            Member::Sun => "sun".into(),
            Member::Ring => "ring".into(),
            Member::Carrier => "carrier".into(),
            Member::Planet(i) => format!("planet{}", i + 1),
        }
    }
}

/// Fault kinds (see the module table for the meaning of `severity`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Tooth root crack: local mesh stiffness loss while the tooth is in contact.
    ToothCrack,
    /// Spall / pitting: local transmission-error impulse and contact loss.
    Spall,
    /// Missing (severity 1) or chipped (< 1) tooth.
    MissingTooth,
    /// Uniform wear: growing transmission error and backlash.
    Wear,
    /// Eccentricity / run-out of a gear.
    Eccentricity,
    /// Planet pin-hole position error.
    PinPositionError,
    /// Additional rotating unbalance.
    Unbalance,
    /// Backlash change.
    BacklashChange,
}

impl FaultKind {
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::ToothCrack => "tooth_crack",
            FaultKind::Spall => "spall",
            FaultKind::MissingTooth => "missing_tooth",
            FaultKind::Wear => "wear",
            FaultKind::Eccentricity => "eccentricity",
            FaultKind::PinPositionError => "pin_position_error",
            FaultKind::Unbalance => "unbalance",
            FaultKind::BacklashChange => "backlash_change",
        }
    }
    /// Whether the fault sits on one tooth (`tooth` is used).
    pub fn is_local(self) -> bool {
        matches!(
            self,
            FaultKind::ToothCrack | FaultKind::Spall | FaultKind::MissingTooth
        )
    }
}

fn default_extent() -> f64 {
    0.3
}

/// One configured fault (an entry of the `faults:` list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Label used in the ground truth; default `kind@member[#tooth]`.
    #[serde(default)]
    pub name: Option<String>,
    /// Fault kind.
    pub kind: FaultKind,
    /// Member carrying the fault (`sun`, `ring`, `planet1` …).
    pub member: Member,
    /// Tooth index (0-based) for local faults; tooth 0 is at the body-fixed angle 0. Default 0.
    #[serde(default)]
    pub tooth: u32,
    /// Severity, unit per kind (module docs).
    pub severity: f64,
    /// Onset time [s]; default 0.
    #[serde(default)]
    pub onset_s: f64,
    /// Linear ramp from 0 to full severity after the onset [s]; default 0 (step).
    #[serde(default)]
    pub ramp_s: f64,
    /// Angle [deg] of an eccentricity, unbalance (in the body) or pin error (from the radial
    /// direction); default 0.
    #[serde(default)]
    pub phase_deg: f64,
    /// Spall extent along the path of contact [mesh periods]; default 0.3.
    #[serde(default = "default_extent")]
    pub extent_mesh_periods: f64,
}

impl FaultConfig {
    /// The ground-truth label.
    pub fn label(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            if self.kind.is_local() {
                format!("{}@{}#{}", self.kind.name(), self.member.name(), self.tooth)
            } else {
                format!("{}@{}", self.kind.name(), self.member.name())
            }
        })
    }

    /// Level 0..1 at time `t`.
    pub fn level(&self, t: f64) -> f64 {
        if t < self.onset_s {
            0.0
        } else if self.ramp_s > 0.0 {
            ((t - self.onset_s) / self.ramp_s).min(1.0)
        } else {
            1.0
        }
    }
}

/// Checks the `faults` list of a config (called by [`GearboxConfig::validate`]).
pub fn validate(cfg: &GearboxConfig) -> Result<(), ConfigError> {
    for (i, f) in cfg.faults.iter().enumerate() {
        let p = |field: &str| format!("faults.{i}.{field}");
        let teeth = validate_member(cfg, f, &p)?;
        if f.kind.is_local() && f.tooth >= teeth {
            return Err(inv(
                p("tooth"),
                f.tooth.to_string(),
                &format!("must be < {teeth} (teeth of {})", f.member.name()),
            ));
        }
        validate_severity(cfg, f, &p)?;
        validate_timing_and_shape(f, &p)?;
    }
    Ok(())
}

/// The error for `value` at `path` breaking `rule`.
fn inv(path: String, value: String, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        path,
        value,
        rule: rule.to_string(),
    }
}

/// The fault's member exists and suits its kind; returns the member's tooth count (0 for
/// the carrier). `p` names a field of the fault.
fn validate_member(
    cfg: &GearboxConfig,
    f: &FaultConfig,
    p: &dyn Fn(&str) -> String,
) -> Result<u32, ConfigError> {
    let n = cfg.gears.planet_angles_deg.len();
    let teeth = match f.member {
        Member::Sun => cfg.gears.sun_teeth,
        Member::Ring => cfg.gears.ring_teeth,
        Member::Planet(k) => {
            if k >= n {
                return Err(inv(
                    p("member"),
                    f.member.name(),
                    &format!("planet index must be in 1..={n}"),
                ));
            }
            cfg.gears.planet_teeth
        }
        Member::Carrier => 0,
    };
    let allowed = match f.kind {
        FaultKind::PinPositionError => matches!(f.member, Member::Planet(_)),
        _ => !matches!(f.member, Member::Carrier),
    };
    if !allowed {
        return Err(inv(
            p("member"),
            f.member.name(),
            &format!(
                "`{}` needs {}",
                f.kind.name(),
                if f.kind == FaultKind::PinPositionError {
                    "a planet"
                } else {
                    "the sun, the ring or a planet"
                }
            ),
        ));
    }
    Ok(teeth)
}

/// The severity within its kind's range (and a backlash change leaving the backlash ≥ 0).
fn validate_severity(
    cfg: &GearboxConfig,
    f: &FaultConfig,
    p: &dyn Fn(&str) -> String,
) -> Result<(), ConfigError> {
    let (lo, hi) = match f.kind {
        FaultKind::ToothCrack => (0.0, 0.9),
        FaultKind::MissingTooth => (0.0, 1.0),
        FaultKind::Spall | FaultKind::Wear => (0.0, 2e-4),
        FaultKind::Eccentricity | FaultKind::PinPositionError => (0.0, 1e-3),
        FaultKind::Unbalance => (0.0, 1.0),
        FaultKind::BacklashChange => (-1e-3, 1e-3),
    };
    let s = f.severity;
    if !(s.is_finite() && s >= lo && s <= hi) {
        return Err(inv(
            p("severity"),
            s.to_string(),
            &format!("must be in [{lo}, {hi}] for {}", f.kind.name()),
        ));
    }
    if f.kind == FaultKind::BacklashChange {
        let b = match f.member {
            Member::Sun => cfg.meshes.sun_planet.backlash_m,
            Member::Ring => cfg.meshes.ring_planet.backlash_m,
            _ => cfg
                .meshes
                .sun_planet
                .backlash_m
                .min(cfg.meshes.ring_planet.backlash_m),
        };
        if s < -b {
            return Err(inv(
                p("severity"),
                s.to_string(),
                &format!("must be >= -{b} so the backlash stays >= 0"),
            ));
        }
    }
    Ok(())
}

/// Onset, ramp, phase and extent.
fn validate_timing_and_shape(
    f: &FaultConfig,
    p: &dyn Fn(&str) -> String,
) -> Result<(), ConfigError> {
    for (field, v) in [("onset_s", f.onset_s), ("ramp_s", f.ramp_s)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(inv(p(field), v.to_string(), "must be finite and >= 0"));
        }
    }
    if !f.phase_deg.is_finite() {
        return Err(inv(
            p("phase_deg"),
            f.phase_deg.to_string(),
            "must be finite",
        ));
    }
    let e = f.extent_mesh_periods;
    if !(e.is_finite() && (0.05..=2.0).contains(&e)) {
        return Err(inv(
            p("extent_mesh_periods"),
            e.to_string(),
            "must be in [0.05, 2]",
        ));
    }
    Ok(())
}
