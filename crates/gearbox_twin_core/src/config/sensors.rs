//! The serde types of the virtual sensors (`sensors:`) and their validation; the sensor
//! models are in [`crate::sensors`].

use serde::{Deserialize, Serialize};

use crate::config::docs::Bound;
use crate::config::{ConfigError, GearboxConfig};

/// One structural resonance of the housing, excited locally through the path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HousingMode {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Damping ratio, 0 < ζ < 1.
    pub damping_ratio: f64,
    /// Modal mass seen at the sensor [kg] (smaller = more responsive).
    pub modal_mass_kg: f64,
}

/// The housing (transmission path) model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HousingConfig {
    /// Casing mass [kg]; default 150 (cast aluminium casing of a 3.6 MW star gearbox).
    pub mass_kg: f64,
    /// Casing polar inertia [kg m²]; default 12 (shell of radius 0.3 m: ≈ m r²·0.9).
    pub polar_inertia_kg_m2: f64,
    /// Casing diametral inertia [kg m²]; default 9.
    pub diametral_inertia_kg_m2: f64,
    /// Mount stiffness `[kx, ky, kz, krx, kry, krz]` [N/m, N m/rad]; default gives rigid-body
    /// modes of 120, 120, 150, 100, 100, 80 Hz (soft-mounted aero gearbox).
    pub mount_stiffness: [f64; 6],
    /// Mount damping ratio (all six rigid modes), 0 < ζ < 1; default 0.05.
    pub mount_damping_ratio: f64,
    /// Radius at which the accelerometers sit [m]; default 0.30.
    pub sensor_radius_m: f64,
    /// Width σ of the local path window around the sensor [deg]; default 40.
    pub path_width_deg: f64,
    /// Path weight of a source diametrically opposite the sensor (0-1); default 0.1.
    pub path_floor: f64,
    /// Local housing modes; default 2.8 kHz (ζ 0.02, 25 kg) and 8.6 kHz (ζ 0.03, 40 kg).
    pub local_modes: Vec<HousingMode>,
}

impl Default for HousingConfig {
    fn default() -> Self {
        let w = |f: f64| (std::f64::consts::TAU * f).powi(2);
        HousingConfig {
            mass_kg: 150.0,
            polar_inertia_kg_m2: 12.0,
            diametral_inertia_kg_m2: 9.0,
            mount_stiffness: [
                150.0 * w(120.0),
                150.0 * w(120.0),
                150.0 * w(150.0),
                9.0 * w(100.0),
                9.0 * w(100.0),
                12.0 * w(80.0),
            ],
            mount_damping_ratio: 0.05,
            sensor_radius_m: 0.30,
            path_width_deg: 40.0,
            path_floor: 0.1,
            local_modes: vec![
                HousingMode {
                    frequency_hz: 2800.0,
                    damping_ratio: 0.02,
                    modal_mass_kg: 25.0,
                },
                HousingMode {
                    frequency_hz: 8600.0,
                    damping_ratio: 0.03,
                    modal_mass_kg: 40.0,
                },
            ],
        }
    }
}

/// Measuring direction of an accelerometer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Radial (outward from the gear axis).
    Radial,
    /// Tangential (counter-clockwise about +z).
    Tangential,
    /// Axial (+z).
    Axial,
    /// Three channels: `<name>_radial`, `<name>_tangential`, `<name>_axial`.
    Triaxial,
}

fn one() -> f64 {
    1.0
}
fn default_range() -> f64 {
    500.0 * 9.80665
}
fn default_noise() -> f64 {
    5e-4
}
fn default_cutoff() -> f64 {
    20_000.0
}
fn default_order() -> u32 {
    4
}
fn default_ppr() -> u32 {
    1
}

/// A housing accelerometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AccelerometerConfig {
    /// Channel name (unique).
    pub name: String,
    /// TF frame id; default the name.
    #[serde(default)]
    pub frame_id: Option<String>,
    /// Position angle around the housing, from +x toward +y [deg] (housing frame).
    pub angle_deg: f64,
    /// Axial station [m]; default 0 (mid-plane between the helix halves).
    #[serde(default)]
    pub axial_m: f64,
    /// Measuring direction.
    pub direction: Direction,
    /// Gain relative to the nominal sensitivity (1 = calibrated); output is in m/s².
    #[serde(default = "one")]
    pub sensitivity: f64,
    /// Measuring range: the output clips at ±range [m/s²]; default 4903 (500 g).
    #[serde(default = "default_range")]
    pub range_m_s2: f64,
    /// White noise density (one-sided) [m/s²/√Hz]; default 5e-4 (≈ 50 µg/√Hz).
    #[serde(default = "default_noise")]
    pub noise_density_m_s2_rthz: f64,
    /// Constant bias [m/s²]; default 0.
    #[serde(default)]
    pub bias_m_s2: f64,
    /// Anti-aliasing low-pass cut-off (−3 dB) [Hz]; default 20 000; 0 = no filter.
    #[serde(default = "default_cutoff")]
    pub cutoff_hz: f64,
    /// Butterworth order of the low-pass (even, 2-8); default 4.
    #[serde(default = "default_order")]
    pub filter_order: u32,
}

/// Which shaft a tachometer watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Shaft {
    /// The input (sun) shaft.
    Input,
    /// The output shaft (ring in star, carrier in planetary).
    Output,
}

/// What a tachometer delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TachSignal {
    /// 1.0 on the sample at or just after each pulse mark passes, else 0.
    Pulse,
    /// The shaft's absolute angle, wrapped to [0, 2π) [rad].
    Angle,
}

/// A tachometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TachometerConfig {
    /// Channel name (unique).
    pub name: String,
    /// TF frame id; default the name.
    #[serde(default)]
    pub frame_id: Option<String>,
    /// Shaft.
    pub shaft: Shaft,
    /// Signal type.
    pub signal: TachSignal,
    /// Pulses per revolution (pulse signal); default 1.
    #[serde(default = "default_ppr")]
    pub pulses_per_rev: u32,
}

/// The `sensors:` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SensorsConfig {
    /// Noise seed; default 0.
    #[serde(default)]
    pub seed: u64,
    /// Housing / transmission path.
    #[serde(default)]
    pub housing: HousingConfig,
    /// Accelerometers; default none.
    #[serde(default)]
    pub accelerometers: Vec<AccelerometerConfig>,
    /// Tachometers; default none.
    #[serde(default)]
    pub tachometers: Vec<TachometerConfig>,
}

/// Checks the `sensors` section (called by [`GearboxConfig::validate`]).
pub fn validate(cfg: &GearboxConfig) -> Result<(), ConfigError> {
    let s = &cfg.sensors;
    let fs = cfg.solver.sample_rate_hz;
    validate_housing(&s.housing, fs)?;
    // sensor names are unique over accelerometers and tachometers together
    let mut names: Vec<&str> = Vec::new();
    validate_accelerometers(&s.accelerometers, fs, &mut names)?;
    validate_tachometers(&s.tachometers, &mut names)
}

/// The error for `value` at `path` breaking `rule`.
fn inv(path: String, value: String, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        path,
        value,
        rule: rule.to_string(),
    }
}

/// `v` finite and > 0.
fn pos(p: String, v: f64) -> Result<(), ConfigError> {
    super::rules::bounded(&p, v, Bound::Positive)
}

/// `v` finite and in the open interval `(lo, hi)`.
fn ratio(p: String, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    super::rules::bounded(&p, v, Bound::Open { lo, hi })
}

/// `sensors.housing`: the casing, its mounts, the path and the local modes (below the
/// Nyquist frequency of `fs`).
fn validate_housing(h: &HousingConfig, fs: f64) -> Result<(), ConfigError> {
    pos("sensors.housing.mass_kg".into(), h.mass_kg)?;
    pos(
        "sensors.housing.polar_inertia_kg_m2".into(),
        h.polar_inertia_kg_m2,
    )?;
    pos(
        "sensors.housing.diametral_inertia_kg_m2".into(),
        h.diametral_inertia_kg_m2,
    )?;
    for (i, k) in h.mount_stiffness.iter().enumerate() {
        pos(format!("sensors.housing.mount_stiffness.{i}"), *k)?;
    }
    ratio(
        "sensors.housing.mount_damping_ratio".into(),
        h.mount_damping_ratio,
        0.0,
        1.0,
    )?;
    pos("sensors.housing.sensor_radius_m".into(), h.sensor_radius_m)?;
    ratio(
        "sensors.housing.path_width_deg".into(),
        h.path_width_deg,
        0.0,
        360.0,
    )?;
    super::rules::bounded(
        "sensors.housing.path_floor",
        h.path_floor,
        Bound::Closed { lo: 0.0, hi: 1.0 },
    )?;
    for (i, m) in h.local_modes.iter().enumerate() {
        let p = format!("sensors.housing.local_modes.{i}");
        ratio(format!("{p}.frequency_hz"), m.frequency_hz, 0.0, 0.5 * fs)?;
        ratio(format!("{p}.damping_ratio"), m.damping_ratio, 0.0, 1.0)?;
        pos(format!("{p}.modal_mass_kg"), m.modal_mass_kg)?;
    }
    Ok(())
}

/// `sensors.accelerometers`: names unique (recorded in `names`), placement and
/// electrical data, the anti-alias filter below the Nyquist frequency of `fs`.
fn validate_accelerometers<'a>(
    accelerometers: &'a [AccelerometerConfig],
    fs: f64,
    names: &mut Vec<&'a str>,
) -> Result<(), ConfigError> {
    for (i, a) in accelerometers.iter().enumerate() {
        let p = format!("sensors.accelerometers.{i}");
        if a.name.is_empty() || names.contains(&a.name.as_str()) {
            return Err(inv(
                format!("{p}.name"),
                a.name.clone(),
                "must be non-empty and unique",
            ));
        }
        names.push(&a.name);
        for (f, v) in [
            ("angle_deg", a.angle_deg),
            ("axial_m", a.axial_m),
            ("bias_m_s2", a.bias_m_s2),
        ] {
            if !v.is_finite() {
                return Err(inv(format!("{p}.{f}"), v.to_string(), "must be finite"));
            }
        }
        pos(format!("{p}.sensitivity"), a.sensitivity)?;
        pos(format!("{p}.range_m_s2"), a.range_m_s2)?;
        super::rules::bounded(
            &format!("{p}.noise_density_m_s2_rthz"),
            a.noise_density_m_s2_rthz,
            Bound::NonNegative,
        )?;
        // 0 is "no filter": the admitted values are [0, fs/2), one closed interval of doubles
        let nyquist = 0.5 * fs;
        let cutoff = format!("{p}.cutoff_hz");
        let cutoff_bound = Bound::Closed {
            lo: 0.0,
            hi: nyquist.next_down(),
        };
        super::docs::note(&cutoff, cutoff_bound);
        if !cutoff_bound.admits(a.cutoff_hz) {
            return Err(inv(
                cutoff,
                a.cutoff_hz.to_string(),
                &format!("must be 0 (no filter) or in (0, {nyquist})"),
            ));
        }
        // the filter's order matters only when there is a filter
        if a.cutoff_hz != 0.0
            && !(a.filter_order >= 2 && a.filter_order <= 8 && a.filter_order % 2 == 0)
        {
            return Err(inv(
                format!("{p}.filter_order"),
                a.filter_order.to_string(),
                "must be 2, 4, 6 or 8",
            ));
        }
    }
    Ok(())
}

/// `sensors.tachometers`: names unique (also against `names`), pulses per revolution.
fn validate_tachometers<'a>(
    tachometers: &'a [TachometerConfig],
    names: &mut Vec<&'a str>,
) -> Result<(), ConfigError> {
    for (i, t) in tachometers.iter().enumerate() {
        let p = format!("sensors.tachometers.{i}");
        if t.name.is_empty() || names.contains(&t.name.as_str()) {
            return Err(inv(
                format!("{p}.name"),
                t.name.clone(),
                "must be non-empty and unique",
            ));
        }
        names.push(&t.name);
        super::rules::int_range(&format!("{p}.pulses_per_rev"), t.pulses_per_rev, 1, 1024)?;
    }
    Ok(())
}
