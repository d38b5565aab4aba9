//! The one validated configuration tree of a gearbox model.
//!
//! A [`GearboxConfig`] is plain serde data (YAML on disk, `deny_unknown_fields` everywhere).
//! [`GearboxConfig::validate`] checks every rule once and names the field path, the value
//! and the rule that failed; [`crate::model::Model::new`] turns a valid config into the
//! model. The embedded default is `config/default_gearbox.yaml` (the paper's star gearbox at
//! 9000 rpm and rated load), compiled into the binary.
//!
//! Units are SI and named in the field (`_m`, `_kg`, `_n_m`, `_rad_s`); angles that people
//! type by hand are in degrees and say so (`_deg`).

use serde::{Deserialize, Serialize};
use std::fmt;

use crate::geometry::Arrangement;

pub mod docs;
pub mod faults;
pub mod fidelity;
pub mod path;
mod rules;
pub mod sensors;

/// The embedded default configuration (YAML text).
pub const DEFAULT_YAML: &str = include_str!("../../../config/default_gearbox.yaml");

/// A configuration error: which field, which value, which rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The YAML text does not parse or does not match the schema.
    #[error("configuration does not parse: {0}")]
    Parse(String),
    /// A field has a value that breaks a rule.
    #[error("invalid value {value} for `{path}`: {rule}")]
    Invalid {
        /// Dotted field path, e.g. `meshes.sun_planet.backlash_m`.
        path: String,
        /// The offending value, as text.
        value: String,
        /// The rule that failed, e.g. `must be >= 0`.
        rule: String,
    },
    /// A dotted path (`--set`, a sweep axis, a node parameter) that does not exist; with the
    /// nearest existing path when one is close.
    #[error("unknown parameter `{path}`{}", suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default())]
    UnknownPath {
        /// The path as given.
        path: String,
        /// The nearest existing path, if any is close ([`path::suggest`]).
        suggestion: Option<String>,
    },
    /// A structural field (tooth counts, planet count, DOF set, arrangement) cannot change
    /// while a simulation runs.
    #[error("`{0}` is structural and cannot change at run time (restart with a new config)")]
    Structural(String),
}

impl ConfigError {
    fn invalid(path: &str, value: impl fmt::Display, rule: &str) -> Self {
        ConfigError::Invalid {
            path: path.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
        }
    }
}

/// Kind of gear teeth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GearType {
    /// Straight teeth (helix angle ignored, one mesh per gear pair).
    Spur,
    /// Single helical gear (one mesh per gear pair, axial thrust).
    Helical,
    /// Double helical: two opposite-hand helical halves, each its own mesh.
    Herringbone,
}

/// The hand of a helix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum HelixHand {
    /// Left hand: along the axis the tooth line turns clockwise, seen from its far end.
    Left,
    /// Right hand: the tooth line winds like a standard screw thread.
    Right,
}

impl HelixHand {
    /// `+1` for [`HelixHand::Left`], `−1` for [`HelixHand::Right`]: the sign of the axial
    /// component of the sun's mesh force on a planet in the half (docs/model.md §4).
    pub fn sign(self) -> f64 {
        match self {
            HelixHand::Left => 1.0,
            HelixHand::Right => -1.0,
        }
    }
}

/// Degrees of freedom of one body, in the order of the state vector.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Dof {
    /// Translation along x (transverse) [m].
    X,
    /// Translation along y (transverse) [m].
    Y,
    /// Translation along z (the gear axis) [m].
    Z,
    /// Tilt about x [rad].
    Rx,
    /// Tilt about y [rad].
    Ry,
    /// Rotation about the gear axis (spin, vibratory part) [rad].
    Rz,
}

impl Dof {
    /// All six, in state order.
    pub const ALL: [Dof; 6] = [Dof::X, Dof::Y, Dof::Z, Dof::Rx, Dof::Ry, Dof::Rz];
    /// Index 0..6 within a body.
    pub fn index(self) -> usize {
        self as usize
    }
    /// Short name.
    pub fn name(self) -> &'static str {
        ["x", "y", "z", "rx", "ry", "rz"][self as usize]
    }
}

/// Top-level configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GearboxConfig {
    /// Gear-set geometry.
    pub gears: GearsConfig,
    /// Rigid-body inertia data and the DOF set.
    pub bodies: BodiesConfig,
    /// Support (bearing) stiffness and damping.
    pub supports: SupportsConfig,
    /// Mesh stiffness, damping, transmission error, backlash.
    pub meshes: MeshesConfig,
    /// Rotating unbalance.
    pub unbalance: UnbalanceConfig,
    /// Operating point and input slew limits.
    pub operating: OperatingConfig,
    /// Time integration.
    pub solver: SolverConfig,
    /// Output processing.
    pub outputs: OutputsConfig,
    /// Injected faults (empty = healthy gearbox); see [`crate::faults`].
    #[serde(default)]
    pub faults: Vec<faults::FaultConfig>,
    /// Virtual sensors (housing accelerometers, tachometers); see [`crate::sensors`].
    #[serde(default)]
    pub sensors: sensors::SensorsConfig,
    /// Model fidelity (rigid or flexible shafts) and the member shafts; see [`crate::flex`].
    #[serde(default)]
    pub model: fidelity::ModelConfig,
}

/// Gear-set geometry (paper Table 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GearsConfig {
    /// Which member is held: `star` (carrier fixed) or `planetary` (ring fixed). Structural.
    pub arrangement: Arrangement,
    /// `spur`, `helical` or `herringbone`. Structural.
    pub gear_type: GearType,
    /// Sun teeth. Structural.
    pub sun_teeth: u32,
    /// Planet teeth. Structural.
    pub planet_teeth: u32,
    /// Ring teeth. Structural.
    pub ring_teeth: u32,
    /// Normal module [m].
    pub normal_module_m: f64,
    /// Normal pressure angle [deg].
    pub normal_pressure_angle_deg: f64,
    /// Reference helix angle [deg] (ignored for spur).
    pub helix_angle_deg: f64,
    /// Face width of one helix half (whole face for spur/helical) [m].
    pub face_width_m: f64,
    /// Axial gap between the two helix halves of a herringbone gear [m].
    pub herringbone_gap_m: f64,
    /// Herringbone: the hand of the sun's teeth in the left helix half (z > 0), `left` or
    /// `right` (the apex hand). The right half has the other hand, the planets the opposite
    /// of the sun's and the ring the planets'. With `left` the apexes of the sun's teeth point
    /// in its positive sense of rotation. It sets the direction of each half's axial force
    /// and tilting moment; the halves mesh in phase with either (docs/model.md §4).
    pub herringbone_sun_left_hand: HelixHand,
    /// Herringbone: how far the right half's teeth are turned from the left half's, as an
    /// arc on the pitch circle [m]. 0 is the mirror-symmetric gear with aligned apexes, whose
    /// halves mesh in phase; `π m_t / 2` (half a transverse pitch) staggers them by half a
    /// mesh period. Either sign.
    pub herringbone_apex_offset_m: f64,
    /// Addendum coefficient h_a* (addendum = h_a* m_n).
    pub addendum_coefficient: f64,
    /// Planet centre angles around the sun [deg], measured from +x. Structural (count).
    pub planet_angles_deg: Vec<f64>,
}

/// Inertia of one rigid body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BodyConfig {
    /// Mass [kg].
    pub mass_kg: f64,
    /// Polar moment of inertia about the gear axis [kg m²].
    pub polar_inertia_kg_m2: f64,
    /// Diametral moment of inertia about a transverse axis [kg m²].
    pub diametral_inertia_kg_m2: f64,
    /// Active DOFs of this body; `null` takes the global `dof_set`. Structural.
    #[serde(default)]
    pub dofs: Option<Vec<Dof>>,
}

/// Preset DOF sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DofSet {
    /// All six DOFs per body (42 for the paper's star gearbox).
    Full,
    /// In-plane: x, y, rz (the classic Lin & Parker 1999 planar model).
    Planar,
    /// Rotation only: rz.
    Torsional,
}

impl DofSet {
    /// The DOFs of the preset.
    pub fn dofs(self) -> Vec<Dof> {
        match self {
            DofSet::Full => Dof::ALL.to_vec(),
            DofSet::Planar => vec![Dof::X, Dof::Y, Dof::Rz],
            DofSet::Torsional => vec![Dof::Rz],
        }
    }
}

/// Bodies of the gear set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BodiesConfig {
    /// DOF set applied to every body that does not list its own. Structural.
    pub dof_set: DofSet,
    /// Sun gear (with its share of the input shaft).
    pub sun: BodyConfig,
    /// Each planet (gear and pin).
    pub planet: BodyConfig,
    /// Ring gear (with its output flange).
    pub ring: BodyConfig,
    /// Carrier (a body in `planetary`, and in `star` on a torsional support, where it turns
    /// only about its axis).
    pub carrier: BodyConfig,
}

/// Stiffness and damping of one support, per DOF of the supported point
/// `[x, y, z, rx, ry, rz]` in N/m (translations) and N·m/rad (rotations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SupportConfig {
    /// Stiffness per DOF `[kx, ky, kz, krx, kry, krz]`.
    pub stiffness: [f64; 6],
    /// Damping per DOF `[cx, ...]` [N s/m, N m s/rad]; `null` derives it from `damping_ratio`.
    #[serde(default)]
    pub damping: Option<[f64; 6]>,
    /// Damping ratio used when `damping` is null: c = 2 ζ √(k m) with the body's mass or
    /// inertia for that DOF.
    pub damping_ratio: f64,
    /// Axial station of the support relative to the body centre [m].
    #[serde(default)]
    pub axial_position_m: f64,
}

/// All supports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SupportsConfig {
    /// Sun to housing (floating sun: soft spline support). The sun's rz entry is ignored:
    /// the input shaft holds the sun in rotation.
    pub sun: SupportConfig,
    /// Ring to housing. Its rz entry is the ring's torsional stiffness to the housing in
    /// `planetary` [N m/rad]: 0 holds the ring rigidly (its rotation is then not a DOF), a
    /// positive value lets it turn on that spring (the torque arm of a wind-turbine gearbox).
    /// In `star` the ring is the output and turns: its rz entry must be 0.
    pub ring: SupportConfig,
    /// Carrier to housing. In `planetary` the carrier is the output: its rz entry must be 0.
    /// In `star` only the rz entry is used: the carrier's torsional stiffness to the housing
    /// [N m/rad] (the torque arm or torsion bracket that reacts the gear set's torque); 0
    /// holds the carrier rigidly and it is not modelled, a positive value makes it a body
    /// turning on that spring, held by the housing in every other direction.
    pub carrier: SupportConfig,
    /// Left planet bearing (planet to carrier), at `axial_position_m` (positive z).
    pub planet_bearing_left: SupportConfig,
    /// Right planet bearing (planet to carrier), at `axial_position_m` (negative z).
    pub planet_bearing_right: SupportConfig,
    /// Torsional stiffness of the input shaft between the drive and the sun [N m/rad].
    pub input_shaft_torsional_stiffness_n_m_rad: f64,
    /// Torsional damping ratio of the input shaft (on the sun's polar inertia).
    pub input_shaft_damping_ratio: f64,
}

/// One harmonic of a Fourier series in the mesh angle: `amplitude · sin(j Φ + phase)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Harmonic {
    /// Harmonic order j ≥ 1 of the mesh frequency.
    pub order: u32,
    /// Amplitude (unit of the series).
    pub amplitude: f64,
    /// Phase [deg].
    pub phase_deg: f64,
}

/// One mesh type (sun–planet or ring–planet), per helix half.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// Mean mesh stiffness along the normal line of action, per helix half [N/m];
    /// `null` derives it from ISO 6336-1: `c_γα · b / cos² β_b`.
    #[serde(default)]
    pub mean_stiffness_n_m: Option<f64>,
    /// ISO 6336-1 mesh stiffness per unit face width c_γα [N/(mm·µm)], used when
    /// `mean_stiffness_n_m` is null.
    pub iso_stiffness_n_mm_um: f64,
    /// Stiffness fluctuation: relative harmonics, `k = k0 [1 + Σ ε_j sin(jΦ + φ_j)]`
    /// (amplitude is the dimensionless ε_j).
    pub stiffness_harmonics: Vec<Harmonic>,
    /// Transmission error harmonics `e = Σ e_j sin(jΦ + φ_j)` (amplitude in m).
    pub transmission_error: Vec<Harmonic>,
    /// Unilateral backlash b (dead zone half-width) along the line of action [m].
    pub backlash_m: f64,
    /// Mesh damping ratio ζ: c = 2 ζ √(k0 m_e), m_e = torsional equivalent mass.
    pub damping_ratio: f64,
}

/// Both mesh types.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MeshesConfig {
    /// Sun–planet (external) meshes.
    pub sun_planet: MeshConfig,
    /// Ring–planet (internal) meshes.
    pub ring_planet: MeshConfig,
}

/// Unbalance of one body: either given directly (mass × eccentricity) or as a multiple of
/// the permissible unbalance of the balance grade (paper Eqs. 21-22, Table 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BodyUnbalance {
    /// Unbalance m·e [kg m]; when null, `multiple_of_permissible` is used.
    #[serde(default)]
    pub mass_eccentricity_kg_m: Option<f64>,
    /// Multiple of the permissible unbalance `m · G / Ω_max` (0 = balanced).
    pub multiple_of_permissible: f64,
    /// Angular position of the unbalance in the body at t = 0 [deg], from the axis that
    /// `unbalance.phase_reference` names.
    pub phase_deg: f64,
}

/// Where the unbalance phases are measured from (the paper's Table 5 gives magnitudes only).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum UnbalancePhaseReference {
    /// Every body's phase from the housing's x axis at t = 0: equal phases put every planet's
    /// unbalance in the same direction, so their forces are equal in the housing frame and
    /// the planets translate together.
    #[default]
    Housing,
    /// A planet's phase from its own radial line (the direction of its position angle ψ_n
    /// from the gearbox axis) at t = 0, the sun's and the ring's from the housing's x axis:
    /// equal phases then make an arrangement with the planets' symmetry (the five forces
    /// cancel in their sum at every instant for equal magnitudes).
    PlanetPosition,
}

/// Rotating unbalance of the bodies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UnbalanceConfig {
    /// Balance quality grade G [mm/s] (G6.3 → 6.3).
    pub balance_grade_mm_s: f64,
    /// Maximum operating speed of the sun used for the permissible unbalance [rpm]
    /// (other bodies scale with their speed ratio).
    pub max_sun_speed_rpm: f64,
    /// Where the phases are measured from: `housing` (every body from the housing's x axis)
    /// or `planet_position` (each planet from its own radial line).
    #[serde(default)]
    pub phase_reference: UnbalancePhaseReference,
    /// Sun unbalance.
    pub sun: BodyUnbalance,
    /// Planet unbalances, one per planet (same order as `planet_angles_deg`).
    pub planets: Vec<BodyUnbalance>,
    /// Ring unbalance.
    pub ring: BodyUnbalance,
}

/// How the sun is driven.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SunDrive {
    /// By speed: the input shaft's torsional spring ties the sun to the drive, which turns at
    /// the input speed.
    #[default]
    Speed,
    /// By torque: no input shaft; the sun is free in torsion and driven by the torque that
    /// balances the load and accelerates the train along the input speed's ramps (docs/model.md
    /// §5). The rigid-body rotation of the gear train is then a mode of zero frequency.
    Torque,
}

/// Operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OperatingConfig {
    /// `speed` (the input shaft ties the sun to a drive at the input speed) or `torque` (the
    /// sun free in torsion, driven by the torque that balances the load at the input speed;
    /// the gear train's rigid-body rotation is a zero mode in `modes`). Structural.
    #[serde(default)]
    pub sun_drive: SunDrive,
    /// Input (sun) speed [rpm] at start.
    pub input_speed_rpm: f64,
    /// Load torque on the output member [N m] at start (positive resists the drive).
    pub load_torque_n_m: f64,
    /// Maximum rate of change of the input speed [rad/s²] when a new target is set.
    pub speed_slew_rad_s2: f64,
    /// Maximum rate of change of the load torque [N m/s] when a new target is set.
    pub torque_slew_n_m_s: f64,
    /// Largest accepted input speed magnitude [rad/s]; larger requests are refused.
    pub max_input_speed_rad_s: f64,
    /// Largest accepted load torque magnitude [N m]; larger requests are refused.
    pub max_load_torque_n_m: f64,
}

/// Time integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SolverMethod {
    /// Kutta–Merson at `substeps`, or RK4 at twice that where that is cheaper once both are
    /// raised to their stable step (`simulation::plan_fixed_steps`; production default).
    Auto,
    /// Kutta–Merson, 5 stages, 4th order (a sixth of RK4's error on a linear mode), fixed `substeps` per
    /// output sample (`crate::solver::MERSON`).
    Merson,
    /// Classic 4th-order Runge–Kutta, fixed `substeps` per output sample.
    Rk4,
    /// Dormand–Prince 5(4) with error control at `reference_tolerance` (reference).
    Reference,
}

/// Time integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Output sample rate [Hz] (the vibration sample rate).
    pub sample_rate_hz: f64,
    /// Integration method.
    pub method: SolverMethod,
    /// Fixed-step method: steps per output sample (≥ 1; raised where the model's highest
    /// mode needs it for stability, `Simulation::steps_per_sample`).
    pub substeps: u32,
    /// Relative tolerance of the reference method.
    pub reference_tolerance: f64,
    /// Largest accepted displacement magnitude [m] before the state counts as runaway.
    pub runaway_displacement_m: f64,
    /// Start from the static equilibrium at the initial operating point.
    pub start_from_static_equilibrium: bool,
    /// Fixed-step methods: locate the mesh contact-branch changes (contact onset, force clip) within the
    /// step and split the step there (docs/solver.md). Steps without a change are unaffected.
    #[serde(default = "default_true")]
    pub locate_contact_events: bool,
    /// Fixed-step methods: steps per output sample while the meshes rattle: used for the samples that follow
    /// a sample with located contact events (docs/solver.md; `substeps` when smaller; no
    /// effect without `locate_contact_events`).
    #[serde(default = "default_contact_substeps")]
    pub contact_substeps: u32,
    /// Fixed-step methods with `locate_contact_events`: correct a step with contact events
    /// through the rows of the switching meshes alone (the local correction, one extra
    /// right-hand side per step with events; docs/solver.md) instead of redoing the step on
    /// the full state around each event. Rigid models without faults; others redo the step.
    #[serde(default = "default_true")]
    pub local_contact_correction: bool,
}

fn default_contact_substeps() -> u32 {
    3
}

fn default_true() -> bool {
    true
}

/// Output processing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputsConfig {
    /// Window of the load-sharing coefficients [s].
    pub load_sharing_window_s: f64,
}

/// The paths of fields that cannot change while a simulation runs.
const STRUCTURAL_PREFIXES: &[&str] = &[
    "gears.arrangement",
    "gears.gear_type",
    "gears.sun_teeth",
    "gears.planet_teeth",
    "gears.ring_teeth",
    "gears.planet_angles_deg",
    "operating.sun_drive",
    "bodies.dof_set",
    "bodies.sun.dofs",
    "bodies.planet.dofs",
    "bodies.ring.dofs",
    "bodies.carrier.dofs",
    "unbalance.planets",
    "solver.sample_rate_hz",
    "solver.method",
    "model",
];

/// A config that passed every rule ([`GearboxConfig::validate`]): what a
/// [`crate::model::Model`] is built from. It reads as a [`GearboxConfig`] (it dereferences
/// to one) and changes only into another valid config: [`ValidConfig::with_path`], or
/// [`ValidConfig::into_inner`] and [`GearboxConfig::validated`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidConfig(GearboxConfig);

impl std::ops::Deref for ValidConfig {
    type Target = GearboxConfig;
    fn deref(&self) -> &GearboxConfig {
        &self.0
    }
}

impl ValidConfig {
    /// The embedded default, checked.
    pub fn embedded_default() -> ValidConfig {
        GearboxConfig::embedded_default()
            .validated()
            .expect("embedded default config is valid")
    }

    /// Parses YAML text and checks every rule.
    pub fn from_yaml_str(text: &str) -> Result<ValidConfig, ConfigError> {
        GearboxConfig::parse_yaml(text)?.validated()
    }

    /// This config with the value at a dotted path set from YAML text (as
    /// [`GearboxConfig::set_path`]), checked against every rule once.
    pub fn with_path(&self, dotted: &str, yaml_value: &str) -> Result<ValidConfig, ConfigError> {
        let mut c = self.0.clone();
        c.set_path(dotted, yaml_value)?;
        c.validated()
    }

    /// The config itself, to change it (then [`GearboxConfig::validated`] again).
    pub fn into_inner(self) -> GearboxConfig {
        self.0
    }
}

impl Default for GearboxConfig {
    fn default() -> Self {
        Self::embedded_default()
    }
}

impl GearboxConfig {
    /// The embedded default (the paper's star gearbox, 9000 rpm, 9840 N m); valid (a unit
    /// test checks it), but not yet checked: [`ValidConfig::embedded_default`] is.
    pub fn embedded_default() -> Self {
        Self::parse_yaml(DEFAULT_YAML).expect("embedded default config parses")
    }

    /// Parses YAML text (the types and field names; the rules are checked by
    /// [`GearboxConfig::validated`], or at once by [`ValidConfig::from_yaml_str`]).
    pub fn parse_yaml(text: &str) -> Result<Self, ConfigError> {
        path::yaml_from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// YAML text of this config.
    pub fn to_yaml_string(&self) -> String {
        serde_saphyr::to_string(self).expect("config serializes")
    }

    /// The config as a dynamic tree ([`path::Value`]), for dotted-path access.
    pub fn to_tree(&self) -> path::Value {
        serde_json::to_value(self).expect("config serializes")
    }

    /// A config from a dynamic tree (types checked, rules not). A value of the wrong type is
    /// [`ConfigError::Invalid`] for `path` and `value` (the override that was applied).
    pub fn from_tree(tree: path::Value, path: &str, value: &str) -> Result<Self, ConfigError> {
        serde_json::from_value(tree)
            .map_err(|e| ConfigError::invalid(path, value, &format!("wrong type: {e}")))
    }

    /// Whether a dotted path names a structural field.
    pub fn is_structural(path: &str) -> bool {
        STRUCTURAL_PREFIXES
            .iter()
            .any(|p| path == *p || path.starts_with(&format!("{p}.")))
    }

    /// All scalar leaves as (dotted path, value); sequence elements are addressed by index
    /// (`gears.planet_angles_deg.2`). Maps are in key order.
    pub fn leaf_paths(&self) -> Vec<(String, path::Value)> {
        path::leaves(&self.to_tree())
    }

    /// Reads a value by dotted path.
    pub fn get_path(&self, dotted: &str) -> Option<path::Value> {
        path::get(&self.to_tree(), dotted).cloned()
    }

    /// Sets a value by dotted path from YAML text (`"5e-5"`, `"[1, 2]"`, `"null"`), checking
    /// its type (the rules are checked by [`GearboxConfig::validated`]; a valid config is
    /// changed by [`ValidConfig::with_path`]). On error `self` is unchanged; an unknown path
    /// names the nearest existing one.
    pub fn set_path(&mut self, dotted: &str, yaml_value: &str) -> Result<(), ConfigError> {
        let new = path::parse_value(dotted, yaml_value)?;
        let mut root = self.to_tree();
        path::set(&mut root, dotted, new)?;
        *self = Self::from_tree(root, dotted, yaml_value)?;
        Ok(())
    }

    /// The first field path whose value differs structurally from `other`, if any.
    pub fn structural_difference(&self, other: &GearboxConfig) -> Option<String> {
        let a = self.leaf_paths();
        let b = other.leaf_paths();
        if a.len() != b.len() {
            // a sequence changed length: find which structural prefix
            for p in STRUCTURAL_PREFIXES {
                if self.get_path(p) != other.get_path(p) {
                    return Some(p.to_string());
                }
            }
        }
        // compare by path: a list that changed length (e.g. `faults`) shifts the leaves after it
        let leaves: std::collections::HashMap<&str, &path::Value> =
            b.iter().map(|(p, v)| (p.as_str(), v)).collect();
        a.iter()
            .find(|(pa, va)| Self::is_structural(pa) && leaves.get(pa.as_str()) != Some(&va))
            .map(|(pa, _)| pa.clone())
            .or_else(|| {
                // a planetary ring held rigidly (rz 0) has no rotation DOF; on a torsional
                // support it has one
                let held = |c: &GearboxConfig| {
                    c.gears.arrangement == crate::geometry::Arrangement::Planetary
                        && c.supports.ring.stiffness[5] == 0.0
                };
                (held(self) != held(other)).then(|| "supports.ring.stiffness.5".to_string())
            })
            .or_else(|| {
                // a star carrier is a body (its rotation a DOF) only on a torsional support
                let body = |c: &GearboxConfig| {
                    c.gears.arrangement == crate::geometry::Arrangement::Star
                        && c.supports.carrier.stiffness[5] > 0.0
                };
                (body(self) != body(other)).then(|| "supports.carrier.stiffness.5".to_string())
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_is_valid_and_round_trips() {
        let c = GearboxConfig::embedded_default();
        c.validate().unwrap();
        let again = GearboxConfig::parse_yaml(&c.to_yaml_string()).unwrap();
        assert_eq!(c, again);
        assert_eq!(c.gears.planet_angles_deg.len(), 5);
    }

    /// YAML 1.2 booleans only (`path::yaml_from_str`): the DOF `y` in a list is the DOF,
    /// in a file and in a `--set`, not the YAML 1.1 boolean `true` (which made
    /// `dofs: [x, y, rz]` fail with "invalid type: boolean"), and `yes` is no boolean.
    #[test]
    fn dof_y_is_a_dof_and_yes_is_no_boolean() {
        let mut c = GearboxConfig::embedded_default();
        c.set_path("bodies.carrier.dofs", "[x, y, rz]").unwrap();
        assert_eq!(c.bodies.carrier.dofs, Some(vec![Dof::X, Dof::Y, Dof::Rz]));
        let text = c.to_yaml_string().replace(
            "start_from_static_equilibrium: true",
            "start_from_static_equilibrium: yes",
        );
        assert!(text.contains("start_from_static_equilibrium: yes"));
        let e = GearboxConfig::parse_yaml(&text).unwrap_err().to_string();
        assert!(e.contains("start_from_static_equilibrium"), "{e}");
        let again = GearboxConfig::parse_yaml(&c.to_yaml_string()).unwrap();
        assert_eq!(
            again.bodies.carrier.dofs,
            Some(vec![Dof::X, Dof::Y, Dof::Rz])
        );
    }

    #[test]
    fn with_path_changes_value_and_checks_every_rule() {
        let c = ValidConfig::embedded_default()
            .with_path("meshes.sun_planet.backlash_m", "5e-5")
            .unwrap();
        assert_eq!(c.meshes.sun_planet.backlash_m, 5e-5);
        let e = c
            .with_path("meshes.sun_planet.backlash_m", "-1")
            .unwrap_err();
        assert!(
            matches!(e, ConfigError::Invalid { ref path, .. } if path == "meshes.sun_planet.backlash_m")
        );
        // a raw config's set_path checks paths and types (unchanged on error), not the rules
        let mut raw = c.clone().into_inner();
        let before = raw.clone();
        assert!(matches!(
            raw.set_path("meshes.nope", "1"),
            Err(ConfigError::UnknownPath { .. })
        ));
        assert!(matches!(
            raw.set_path("gears.sun_teeth", "\"many\""),
            Err(ConfigError::Invalid { .. })
        ));
        assert_eq!(raw, before);
        raw.set_path("meshes.sun_planet.backlash_m", "-1").unwrap();
        assert!(matches!(
            raw.validated(),
            Err(ConfigError::Invalid { ref path, .. }) if path == "meshes.sun_planet.backlash_m"
        ));
    }

    #[test]
    fn structural_paths_are_recognised() {
        assert!(GearboxConfig::is_structural("gears.sun_teeth"));
        assert!(GearboxConfig::is_structural("gears.planet_angles_deg.3"));
        assert!(!GearboxConfig::is_structural(
            "meshes.sun_planet.backlash_m"
        ));
        let a = GearboxConfig::embedded_default();
        let mut b = a.clone();
        b.meshes.ring_planet.backlash_m = 1e-5;
        assert_eq!(a.structural_difference(&b), None);
        b.gears.planet_angles_deg[1] = 90.0 + 360.0 / 170.0 * 2.0;
        assert_eq!(
            a.structural_difference(&b).as_deref(),
            Some("gears.planet_angles_deg.1")
        );
    }

    #[test]
    fn validation_names_field_value_and_rule() {
        let mut c = GearboxConfig::embedded_default();
        c.gears.ring_teeth = 120;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("gears.ring_teeth") && e.contains("120") && !e.contains("48 + 2"));
        assert!(
            e.contains("must equal sun_teeth + 2 planet_teeth = 122"),
            "{e}"
        );

        let mut c = GearboxConfig::embedded_default();
        c.gears.planet_angles_deg[2] = 163.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("gears.planet_angles_deg.2") && e.contains("assembled"),
            "{e}"
        );

        let mut c = GearboxConfig::embedded_default();
        c.meshes.sun_planet.stiffness_harmonics[0].amplitude = f64::NAN;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("meshes.sun_planet.stiffness_harmonics.0.amplitude"),
            "{e}"
        );

        let e = ValidConfig::from_yaml_str("gears: {bogus: 1}").unwrap_err();
        assert!(matches!(e, ConfigError::Parse(_)));
    }
}
