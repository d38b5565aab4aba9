//! Finite-element rotor model of one shaft line (Zhang et al. 2025, §2, Eqs. 1–2): Timoshenko
//! shaft elements, rigid disks, linear bearings, Rayleigh and discrete damping, and the rotor
//! modal analysis (complex modes, whirl, Campbell diagram, critical speeds).
//!
//! # DOF ordering
//! Each node has [`DOF_PER_NODE`] = 6 DOFs `[x, y, z, θx, θy, θz]` (global index
//! `6·node + d`): `z` is the shaft axis, `x, y` lateral displacements [m], `θx, θy` bending
//! rotations [rad] (right-handed about `x` and `y`), `θz` torsion [rad]. The spin `Ω`
//! [rad/s] is positive about `+z`. In the Euler–Bernoulli limit `∂x/∂z = θy` and
//! `∂y/∂z = −θx`.
//!
//! # Pipeline
//! [`ShaftLineConfig`] (serde, YAML) → [`ShaftLineConfig::validate`] → [`ShaftLine`] →
//! [`ShaftLine::assemble`] ([`ShaftMatrices`]) → [`RotorModalModel::new`] →
//! [`RotorModalModel::modes_at`] / [`campbell`]. [`shaft_modes_from_yaml`] is the one-call
//! entry of the `shaft-modes` CLI subcommand. Formulation and sources: `docs/shaft_model.md`.

pub mod assembly;
pub mod bearing;
pub mod campbell;
pub mod config;
pub mod craig_bampton;
pub mod disk;
pub mod eigen;
pub mod element;
pub mod modal;
pub mod section;
#[cfg(test)]
mod validation;

pub use assembly::ShaftMatrices;
pub use bearing::{Bearing, SupportCoefficients};
pub use campbell::{CampbellDiagram, CriticalSpeed, campbell};
pub use config::{
    AnalysisConfig, BearingConfig, ConstraintConfig, DiskConfig, Dof, MaterialConfig,
    RayleighConfig, SegmentConfig, ShaftLine, ShaftLineConfig,
};
pub use craig_bampton::{CraigBampton, ModeSelection, damped_frequencies_hz};
pub use disk::Disk;
pub use eigen::EigenError;
pub use element::TimoshenkoElement;
pub use modal::{
    ModeKind, ModeRecord, RotorModalModel, RotorMode, ShaftModesReport, Whirl,
    shaft_modes_from_yaml,
};
pub use section::{CircularSection, Material};

/// DOFs per node, ordered `[x, y, z, θx, θy, θz]`.
pub const DOF_PER_NODE: usize = 6;

/// Errors of the shaft layer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShaftError {
    /// The YAML text does not parse into a [`ShaftLineConfig`] (syntax, type, unknown field).
    #[error("shaft line config does not parse: {message}")]
    Parse {
        /// Parser message (names the field and position).
        message: String,
    },
    /// A field breaks a constraint.
    #[error("{field} = {value}: {rule}")]
    InvalidField {
        /// Field path, e.g. `segments[2].outer_diameter_m`.
        field: String,
        /// Offending value.
        value: String,
        /// The broken rule.
        rule: &'static str,
    },
    /// The mass matrix of a DOF group (after constraints) is not positive definite, e.g. a
    /// massless shaft node carries no disk.
    #[error("mass matrix of the {group} DOFs is not positive definite (massless free DOF?)")]
    MassNotPositiveDefinite {
        /// DOF group: `x-z plane`, `y-z plane`, `axial` or `torsion`.
        group: &'static str,
    },
    /// The eigen-solver failed.
    #[error("eigenproblem at speed {speed_rad_s} rad/s failed: {source}")]
    Eigen {
        /// Spin speed [rad/s].
        speed_rad_s: f64,
        /// Cause.
        source: EigenError,
    },
}
