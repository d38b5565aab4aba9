//! Serde description of a shaft line ([`ShaftLineConfig`]) and its one-time validation into
//! the model description [`ShaftLine`].
//!
//! Positions along the shaft are *stations*: station 0 is the left end, station `i` the right
//! end of `segments[i-1]`. Each segment is split into `subdivisions` equal finite elements;
//! disks, bearings and constraints attach at stations, so refining the mesh never renumbers
//! them.

use serde::Deserialize;

use super::ShaftError;
use super::bearing::Bearing;
use super::disk::Disk;
use super::element::TimoshenkoElement;
use super::section::{CircularSection, Material};

/// Isotropic material. Give exactly one of `poissons_ratio` and `shear_modulus_pa`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus `E` [Pa]; required, > 0.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio `ν` [-]; `G = E / 2(1+ν)`; in (−1, 0.5).
    #[serde(default)]
    pub poissons_ratio: Option<f64>,
    /// Shear modulus `G` [Pa]; > 0 (alternative to `poissons_ratio`).
    #[serde(default)]
    pub shear_modulus_pa: Option<f64>,
    /// Density `ρ` [kg/m³]; required, ≥ 0 (0 gives a massless shaft).
    pub density_kg_m3: f64,
}

/// Shaft segment: uniform, between two consecutive stations.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SegmentConfig {
    /// Segment length [m]; > 0.
    pub length_m: f64,
    /// Outer diameter [m]; > 0.
    pub outer_diameter_m: f64,
    /// Inner (bore) diameter [m]; default 0 (solid), < `outer_diameter_m`.
    #[serde(default)]
    pub inner_diameter_m: f64,
    /// Number of equal elements the segment is split into; default 1, ≥ 1.
    #[serde(default = "one")]
    pub subdivisions: usize,
    /// Shear coefficient `κ` [-]; default Cowper's (1966) hollow-circle value; > 0.
    #[serde(default)]
    pub shear_coefficient: Option<f64>,
    /// Material of this segment; default the shaft line's `material`.
    #[serde(default)]
    pub material: Option<MaterialConfig>,
}

fn one() -> usize {
    1
}

/// A rigid disk at a station, given either directly (`mass_kg`, `polar_inertia_kg_m2`,
/// `diametral_inertia_kg_m2`) or by geometry (`outer_diameter_m`, `width_m`, optional
/// `inner_diameter_m`, `density_kg_m3`), not both.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DiskConfig {
    /// Station index the disk sits at.
    pub station: usize,
    /// Mass [kg] (direct form); ≥ 0.
    #[serde(default)]
    pub mass_kg: Option<f64>,
    /// Polar moment of inertia `I_p` about the shaft axis [kg·m²] (direct form); ≥ 0.
    #[serde(default)]
    pub polar_inertia_kg_m2: Option<f64>,
    /// Diametral moment of inertia `I_d` about a diameter through its centre [kg·m²]
    /// (direct form); ≥ 0.
    #[serde(default)]
    pub diametral_inertia_kg_m2: Option<f64>,
    /// Outer diameter [m] (geometric form); > 0.
    #[serde(default)]
    pub outer_diameter_m: Option<f64>,
    /// Inner diameter [m] (geometric form); default 0, < outer.
    #[serde(default)]
    pub inner_diameter_m: Option<f64>,
    /// Axial width [m] (geometric form); > 0.
    #[serde(default)]
    pub width_m: Option<f64>,
    /// Density [kg/m³] (geometric form); default the shaft line's material density.
    #[serde(default)]
    pub density_kg_m3: Option<f64>,
}

/// A linear bearing/support between a station and the rigid ground (housing). Reaction on
/// the shaft `f = −K q − C q̇` with, laterally, `[fx; fy] = −[kxx kxy; kyx kyy] [x; y]`.
/// Stiffnesses ≥ 0 on the diagonal; cross terms any finite sign. All default 0.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct BearingConfig {
    /// Station index.
    pub station: usize,
    /// Direct stiffness `k_xx` [N/m].
    pub kxx_n_per_m: f64,
    /// Direct stiffness `k_yy` [N/m].
    pub kyy_n_per_m: f64,
    /// Cross-coupled stiffness `k_xy` (x force per y displacement) [N/m].
    pub kxy_n_per_m: f64,
    /// Cross-coupled stiffness `k_yx` [N/m].
    pub kyx_n_per_m: f64,
    /// Axial stiffness `k_zz` [N/m].
    pub kzz_n_per_m: f64,
    /// Tilting stiffness on `θx` and `θy` [N·m/rad].
    pub k_tilt_n_m_per_rad: f64,
    /// Torsional stiffness on `θz` [N·m/rad].
    pub k_torsion_n_m_per_rad: f64,
    /// Direct damping `c_xx` [N·s/m].
    pub cxx_n_s_per_m: f64,
    /// Direct damping `c_yy` [N·s/m].
    pub cyy_n_s_per_m: f64,
    /// Cross-coupled damping `c_xy` [N·s/m].
    pub cxy_n_s_per_m: f64,
    /// Cross-coupled damping `c_yx` [N·s/m].
    pub cyx_n_s_per_m: f64,
    /// Axial damping `c_zz` [N·s/m].
    pub czz_n_s_per_m: f64,
    /// Tilting damping on `θx`, `θy` [N·m·s/rad].
    pub c_tilt_n_m_s_per_rad: f64,
    /// Torsional damping on `θz` [N·m·s/rad].
    pub c_torsion_n_m_s_per_rad: f64,
}

/// One nodal degree of freedom (see [`super::DOF_PER_NODE`] for the ordering).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, serde::Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Dof {
    /// Lateral displacement `x` [m].
    X,
    /// Lateral displacement `y` [m].
    Y,
    /// Axial displacement `z` [m].
    Z,
    /// Rotation about `x` [rad].
    ThetaX,
    /// Rotation about `y` [rad].
    ThetaY,
    /// Torsional rotation about `z` [rad].
    ThetaZ,
}

impl Dof {
    /// Index of the DOF within a node, `0..6`.
    pub fn index(self) -> usize {
        match self {
            Dof::X => 0,
            Dof::Y => 1,
            Dof::Z => 2,
            Dof::ThetaX => 3,
            Dof::ThetaY => 4,
            Dof::ThetaZ => 5,
        }
    }
}

/// Rigid constraint: the listed DOFs of a station are held at zero (eliminated).
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstraintConfig {
    /// Station index.
    pub station: usize,
    /// DOFs held fixed, e.g. `[x, y, z, theta_x, theta_y, theta_z]` for a clamp.
    pub dofs: Vec<Dof>,
}

/// Rayleigh damping `C_R = α M_rotor + β K_shaft` (rotor mass incl. disks, shaft stiffness
/// without bearings).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Deserialize, serde::Serialize, schemars::JsonSchema,
)]
#[serde(deny_unknown_fields, default)]
pub struct RayleighConfig {
    /// Mass-proportional coefficient `α` [1/s]; default 0, ≥ 0.
    pub alpha_per_s: f64,
    /// Stiffness-proportional coefficient `β` [s]; default 0, ≥ 0.
    pub beta_s: f64,
}

/// Settings of the modal analysis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisConfig {
    /// Undamped non-rotating modes retained per DOF group (x–z plane, y–z plane, axial,
    /// torsion) as the reduction basis; default none = the complete basis (exact).
    pub retained_modes: Option<usize>,
    /// Report at most this many modes per speed (lowest frequencies first); default 20.
    pub max_modes: Option<usize>,
    /// Modes with damped frequency below this are dropped as rigid-body/overdamped
    /// [Hz]; default 0.1, ≥ 0.
    pub min_frequency_hz: f64,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            retained_modes: None,
            max_modes: Some(20),
            min_frequency_hz: 0.1,
        }
    }
}

/// Complete description of one shaft line: a chain of Timoshenko segments with disks,
/// bearings, rigid constraints and damping. All rotate at one spin speed `Ω`.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShaftLineConfig {
    /// Shaft material: the default of the segments.
    pub material: MaterialConfig,
    /// Segments from left (station 0) to right; at least one.
    pub segments: Vec<SegmentConfig>,
    /// Rigid disks; default none.
    #[serde(default)]
    pub disks: Vec<DiskConfig>,
    /// Bearings/supports to ground; default none.
    #[serde(default)]
    pub bearings: Vec<BearingConfig>,
    /// Rigid constraints; default none.
    #[serde(default)]
    pub constraints: Vec<ConstraintConfig>,
    /// Rayleigh damping; default none.
    #[serde(default)]
    pub rayleigh: RayleighConfig,
    /// Modal-analysis settings.
    #[serde(default)]
    pub analysis: AnalysisConfig,
}

/// Validated model description of a shaft line, in finite-element nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftLine {
    /// Elements in order; element `e` joins nodes `e` and `e + 1`.
    pub elements: Vec<TimoshenkoElement>,
    /// Axial coordinate of each node from the left end [m].
    pub node_z_m: Vec<f64>,
    /// Node index of each station.
    pub station_nodes: Vec<usize>,
    /// Disks (with node indices).
    pub disks: Vec<Disk>,
    /// Bearings (with node indices).
    pub bearings: Vec<Bearing>,
    /// Global indices (`6·node + dof`) of the constrained DOFs, sorted, unique.
    pub fixed_dofs: Vec<usize>,
    /// Rayleigh damping.
    pub rayleigh: RayleighConfig,
    /// Analysis settings.
    pub analysis: AnalysisConfig,
}

impl ShaftLine {
    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.node_z_m.len()
    }

    /// Number of DOFs `6 · nodes`.
    pub fn dof_count(&self) -> usize {
        super::DOF_PER_NODE * self.node_count()
    }
}

fn invalid(
    field: impl Into<String>,
    value: impl std::fmt::Display,
    rule: &'static str,
) -> ShaftError {
    ShaftError::InvalidField {
        field: field.into(),
        value: value.to_string(),
        rule,
    }
}

fn positive(field: impl Fn() -> String, v: f64) -> Result<f64, ShaftError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(field(), v, "must be finite and > 0"))
    }
}

fn non_negative(field: impl Fn() -> String, v: f64) -> Result<f64, ShaftError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(field(), v, "must be finite and >= 0"))
    }
}

fn finite(field: impl Fn() -> String, v: f64) -> Result<f64, ShaftError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field(), v, "must be finite"))
    }
}

impl MaterialConfig {
    /// Validates into a [`Material`]; `path` prefixes field names in errors.
    pub fn validate(&self, path: &str) -> Result<Material, ShaftError> {
        let e = positive(
            || format!("{path}.youngs_modulus_pa"),
            self.youngs_modulus_pa,
        )?;
        let rho = non_negative(|| format!("{path}.density_kg_m3"), self.density_kg_m3)?;
        let g = match (self.poissons_ratio, self.shear_modulus_pa) {
            (Some(nu), None) => {
                if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                    return Err(invalid(
                        format!("{path}.poissons_ratio"),
                        nu,
                        "must lie in (-1, 0.5)",
                    ));
                }
                e / (2.0 * (1.0 + nu))
            }
            (None, Some(g)) => {
                let g = positive(|| format!("{path}.shear_modulus_pa"), g)?;
                // E/(2G) − 1 = ν must lie in (−1, 0.5): G in (E/3, ∞).
                if g <= e / 3.0 {
                    return Err(invalid(
                        format!("{path}.shear_modulus_pa"),
                        g,
                        "must exceed E/3 (Poisson's ratio below 0.5)",
                    ));
                }
                g
            }
            (Some(nu), Some(_)) => {
                return Err(invalid(
                    format!("{path}.poissons_ratio"),
                    nu,
                    "give either poissons_ratio or shear_modulus_pa, not both",
                ));
            }
            (None, None) => {
                return Err(invalid(
                    format!("{path}.poissons_ratio"),
                    "missing",
                    "give one of poissons_ratio or shear_modulus_pa",
                ));
            }
        };
        Ok(Material {
            youngs_modulus_pa: e,
            shear_modulus_pa: g,
            density_kg_m3: rho,
        })
    }
}

impl ShaftLineConfig {
    /// Parses a YAML document (no file I/O: the caller reads the text), with YAML 1.2
    /// booleans as every config reader (`config::path::yaml_from_str`, a layer above this
    /// one).
    pub fn from_yaml_str(yaml: &str) -> Result<Self, ShaftError> {
        let mut options = serde_saphyr::Options::default();
        options.strict_booleans = true;
        serde_saphyr::from_str_with_options(yaml, options).map_err(|e| ShaftError::Parse {
            message: e.to_string(),
        })
    }

    /// Validates once into the model description; errors name the field path, the value
    /// and the broken rule.
    pub fn validate(&self) -> Result<ShaftLine, ShaftError> {
        let base = self.material.validate("material")?;
        let mesh = self.mesh(base)?;
        let disks = self
            .disks
            .iter()
            .enumerate()
            .map(|(i, d)| {
                d.validate(
                    i,
                    mesh.node_of(format!("disks[{i}].station"), d.station)?,
                    &base,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let bearings = self
            .bearings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b.validate(
                    i,
                    mesh.node_of(format!("bearings[{i}].station"), b.station)?,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let fixed_dofs = self.fixed_dofs(&mesh)?;
        self.validate_damping_and_analysis()?;
        debug_assert_eq!(mesh.station_nodes.len(), self.segments.len() + 1);
        Ok(ShaftLine {
            elements: mesh.elements,
            node_z_m: mesh.node_z_m,
            station_nodes: mesh.station_nodes,
            disks,
            bearings,
            fixed_dofs,
            rayleigh: self.rayleigh,
            analysis: self.analysis,
        })
    }

    /// The segments, validated and subdivided into the finite-element mesh (`base`: the
    /// material of segments without their own).
    fn mesh(&self, base: Material) -> Result<ShaftMesh, ShaftError> {
        if self.segments.is_empty() {
            return Err(invalid("segments", "[]", "needs at least one segment"));
        }
        let mut mesh = ShaftMesh {
            elements: Vec::new(),
            node_z_m: vec![0.0],
            station_nodes: vec![0],
        };
        for (i, s) in self.segments.iter().enumerate() {
            let p = |f: &str| format!("segments[{i}].{f}");
            let len = positive(|| p("length_m"), s.length_m)?;
            let od = positive(|| p("outer_diameter_m"), s.outer_diameter_m)?;
            let id = non_negative(|| p("inner_diameter_m"), s.inner_diameter_m)?;
            if id >= od {
                return Err(invalid(
                    p("inner_diameter_m"),
                    id,
                    "must be < outer_diameter_m",
                ));
            }
            if s.subdivisions == 0 {
                return Err(invalid(p("subdivisions"), 0, "must be >= 1"));
            }
            let mat = match &s.material {
                Some(m) => m.validate(&p("material"))?,
                None => base,
            };
            let section = CircularSection {
                outer_radius_m: 0.5 * od,
                inner_radius_m: 0.5 * id,
            };
            let le = len / s.subdivisions as f64;
            let mut el = TimoshenkoElement::new(le, section, mat);
            if let Some(k) = s.shear_coefficient {
                el.shear_coefficient = positive(|| p("shear_coefficient"), k)?;
            }
            let z0 = mesh.node_z_m.last().copied().unwrap_or(0.0);
            for k in 0..s.subdivisions {
                mesh.elements.push(el);
                mesh.node_z_m.push(z0 + le * (k + 1) as f64);
            }
            mesh.station_nodes.push(mesh.elements.len());
        }
        Ok(mesh)
    }

    /// The constrained DOFs, sorted and without repeats.
    fn fixed_dofs(&self, mesh: &ShaftMesh) -> Result<Vec<usize>, ShaftError> {
        let mut fixed_dofs = Vec::new();
        for (i, c) in self.constraints.iter().enumerate() {
            let node = mesh.node_of(format!("constraints[{i}].station"), c.station)?;
            if c.dofs.is_empty() {
                return Err(invalid(
                    format!("constraints[{i}].dofs"),
                    "[]",
                    "list at least one DOF",
                ));
            }
            fixed_dofs.extend(
                c.dofs
                    .iter()
                    .map(|d| super::DOF_PER_NODE * node + d.index()),
            );
        }
        fixed_dofs.sort_unstable();
        fixed_dofs.dedup();
        Ok(fixed_dofs)
    }

    /// The Rayleigh damping coefficients and the modal analysis settings.
    fn validate_damping_and_analysis(&self) -> Result<(), ShaftError> {
        let r = self.rayleigh;
        non_negative(|| "rayleigh.alpha_per_s".into(), r.alpha_per_s)?;
        non_negative(|| "rayleigh.beta_s".into(), r.beta_s)?;
        let a = self.analysis;
        non_negative(|| "analysis.min_frequency_hz".into(), a.min_frequency_hz)?;
        if a.retained_modes == Some(0) {
            return Err(invalid("analysis.retained_modes", 0, "must be >= 1"));
        }
        if a.max_modes == Some(0) {
            return Err(invalid("analysis.max_modes", 0, "must be >= 1"));
        }
        Ok(())
    }
}

/// The finite-element mesh of the segments: elements, node positions and the node of each
/// station.
struct ShaftMesh {
    elements: Vec<TimoshenkoElement>,
    node_z_m: Vec<f64>,
    station_nodes: Vec<usize>,
}

impl ShaftMesh {
    /// The node of station `st` (`field` names it in the error).
    fn node_of(&self, field: String, st: usize) -> Result<usize, ShaftError> {
        self.station_nodes
            .get(st)
            .copied()
            .ok_or_else(|| invalid(field, st, "station index beyond the last station"))
    }
}

impl DiskConfig {
    /// Validates `disks[i]` at `node`, either in the direct form (mass and inertias) or from
    /// its geometry (density by default that of `base`).
    fn validate(&self, i: usize, node: usize, base: &Material) -> Result<Disk, ShaftError> {
        let d = self;
        let p = |f: &str| format!("disks[{i}].{f}");
        let direct = d.mass_kg.is_some()
            || d.polar_inertia_kg_m2.is_some()
            || d.diametral_inertia_kg_m2.is_some();
        let geometric = d.outer_diameter_m.is_some() || d.width_m.is_some();
        match (direct, geometric) {
            (true, true) => Err(invalid(
                p("mass_kg"),
                "given with outer_diameter_m/width_m",
                "give either mass and inertias or geometry, not both",
            )),
            (false, false) => Err(invalid(
                p("mass_kg"),
                "missing",
                "give mass_kg/polar_inertia_kg_m2/diametral_inertia_kg_m2 or outer_diameter_m/width_m",
            )),
            (true, false) => {
                if d.inner_diameter_m.is_some() || d.density_kg_m3.is_some() {
                    return Err(invalid(
                        p("inner_diameter_m"),
                        "given",
                        "geometry fields are not allowed with the direct form",
                    ));
                }
                Ok(Disk {
                    node,
                    mass_kg: non_negative(|| p("mass_kg"), d.mass_kg.unwrap_or(0.0))?,
                    polar_inertia_kg_m2: non_negative(
                        || p("polar_inertia_kg_m2"),
                        d.polar_inertia_kg_m2.unwrap_or(0.0),
                    )?,
                    diametral_inertia_kg_m2: non_negative(
                        || p("diametral_inertia_kg_m2"),
                        d.diametral_inertia_kg_m2.unwrap_or(0.0),
                    )?,
                })
            }
            (false, true) => {
                let od = positive(
                    || p("outer_diameter_m"),
                    d.outer_diameter_m.unwrap_or(f64::NAN),
                )?;
                let w = positive(|| p("width_m"), d.width_m.unwrap_or(f64::NAN))?;
                let id = non_negative(|| p("inner_diameter_m"), d.inner_diameter_m.unwrap_or(0.0))?;
                if id >= od {
                    return Err(invalid(
                        p("inner_diameter_m"),
                        id,
                        "must be < outer_diameter_m",
                    ));
                }
                let rho = non_negative(
                    || p("density_kg_m3"),
                    d.density_kg_m3.unwrap_or(base.density_kg_m3),
                )?;
                Ok(Disk::from_geometry(node, 0.5 * od, 0.5 * id, w, rho))
            }
        }
    }
}

impl BearingConfig {
    /// Validates `bearings[i]` at `node`: direct stiffness and damping terms ≥ 0, the
    /// cross-coupling terms finite.
    fn validate(&self, i: usize, node: usize) -> Result<Bearing, ShaftError> {
        let b = self;
        let p = |f: &str| format!("bearings[{i}].{f}");
        for (name, v) in [
            ("kxx_n_per_m", b.kxx_n_per_m),
            ("kyy_n_per_m", b.kyy_n_per_m),
            ("kzz_n_per_m", b.kzz_n_per_m),
            ("k_tilt_n_m_per_rad", b.k_tilt_n_m_per_rad),
            ("k_torsion_n_m_per_rad", b.k_torsion_n_m_per_rad),
            ("cxx_n_s_per_m", b.cxx_n_s_per_m),
            ("cyy_n_s_per_m", b.cyy_n_s_per_m),
            ("czz_n_s_per_m", b.czz_n_s_per_m),
            ("c_tilt_n_m_s_per_rad", b.c_tilt_n_m_s_per_rad),
            ("c_torsion_n_m_s_per_rad", b.c_torsion_n_m_s_per_rad),
        ] {
            non_negative(|| p(name), v)?;
        }
        for (name, v) in [
            ("kxy_n_per_m", b.kxy_n_per_m),
            ("kyx_n_per_m", b.kyx_n_per_m),
            ("cxy_n_s_per_m", b.cxy_n_s_per_m),
            ("cyx_n_s_per_m", b.cyx_n_s_per_m),
        ] {
            finite(|| p(name), v)?;
        }
        Ok(Bearing::from_config(node, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "
material: { youngs_modulus_pa: 2.1e11, poissons_ratio: 0.3, density_kg_m3: 7850 }
segments:
  - { length_m: 0.5, outer_diameter_m: 0.05, subdivisions: 4 }
bearings:
  - { station: 0, kxx_n_per_m: 1.0e7, kyy_n_per_m: 1.0e7 }
  - { station: 1, kxx_n_per_m: 1.0e7, kyy_n_per_m: 1.0e7 }
";

    #[test]
    fn minimal_config_validates_with_stations_mapped_to_nodes() {
        let line = ShaftLineConfig::from_yaml_str(MINIMAL)
            .and_then(|c| c.validate())
            .expect("valid");
        assert_eq!(line.elements.len(), 4);
        assert_eq!(line.station_nodes, vec![0, 4]);
        assert_eq!(line.bearings[1].node, 4);
        assert!((line.node_z_m[4] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn unknown_field_is_rejected() {
        let bad = MINIMAL.replace("subdivisions: 4", "subdivisions: 4, colour: red");
        let err = ShaftLineConfig::from_yaml_str(&bad).expect_err("unknown field");
        assert!(err.to_string().contains("colour"), "{err}");
    }

    #[test]
    fn errors_name_field_value_and_rule() {
        let bad = MINIMAL.replace("outer_diameter_m: 0.05", "outer_diameter_m: -0.05");
        let err = ShaftLineConfig::from_yaml_str(&bad)
            .and_then(|c| c.validate())
            .expect_err("negative diameter");
        let msg = err.to_string();
        assert!(msg.contains("segments[0].outer_diameter_m"), "{msg}");
        assert!(msg.contains("-0.05") && msg.contains("> 0"), "{msg}");

        let bad = MINIMAL.replace("station: 1,", "station: 7,");
        let msg = ShaftLineConfig::from_yaml_str(&bad)
            .and_then(|c| c.validate())
            .expect_err("station out of range")
            .to_string();
        assert!(
            msg.contains("bearings[1].station") && msg.contains('7'),
            "{msg}"
        );
    }
}
