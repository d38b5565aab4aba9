//! System assembly: bodies, DOF map, mesh and support elements, and the equations of motion.
//!
//! See `docs/model.md` for the derivation. In short, every body `B` has up to six DOFs
//! `q_B = [x, y, z, rx, ry, rz]` (translations of its centre and small rotations, in the
//! carrier frame; `rz` is the vibratory spin about the nominal rigid-body rotation). Every
//! elastic element (mesh, bearing, shaft) is a spring along a direction `d` between two
//! material points; its deflection is a linear functional of the state,
//! `δ = Σ_B s_B [d·u_B + (r_B × d)·θ_B]`, stored as a sparse [`Row`]. The equations of
//! motion are `M q̈ + G(Ω) q̇ + Σ_supports (k r rᵀ q + c r rᵀ q̇) + Σ_meshes F_m r_m = f(t)`.
//!
//! The model is immutable after construction; the mutable state lives in
//! [`crate::simulation::Simulation`].

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use crate::config::{ConfigError, Dof, GearType, GearboxConfig, SupportConfig, ValidConfig};
use crate::geometry::{Arrangement, GearSetGeometry, GearSetSpec, SpeedRatios};
use crate::mesh::{ContactState, HarmonicBasis, MAX_HARMONICS, PhasedSeries, backlash};
pub use crate::structure::{
    Body, BodyKind, Half, MeshElement, MeshKind, ROW_CAPACITY, Row, SEGMENT_WIDTH, SegmentRow,
    Support, SupportMatrix, SupportPair, SupportRow,
};

mod build;
mod dynamics;
mod excitation;
mod linear;
mod series;
#[cfg(test)]
mod tests;

pub use excitation::{ExcitationHooks, Healthy, NominalPoint};

use series::MeshSeriesTable;

/// The assembled model.
#[derive(Debug, Clone)]
pub struct Model {
    config: ValidConfig,
    geometry: GearSetGeometry,
    ratios: SpeedRatios,
    bodies: Vec<Body>,
    dof_labels: Vec<String>,
    /// Inverse mass/inertia per DOF.
    inv_mass: Vec<f64>,
    mass: Vec<f64>,
    meshes: Vec<MeshElement>,
    mesh_names: Vec<String>,
    support_rows: Vec<SupportRow>,
    /// The mesh rows as contiguous windows (of a state padded to at least SEGMENT_WIDTH).
    mesh_segments: Vec<SegmentRow>,
    /// The meshes in evaluation groups `(first, pair)`: a pair (the two helix halves of a
    /// herringbone mesh) shares its windows (checked at construction).
    mesh_groups: Vec<(usize, bool)>,
    /// One past the last state index any mesh window covers (≤ the padded state length).
    mesh_window_end: usize,
    /// The meshes' time-varying series by harmonic order (structure of arrays, see
    /// [`MeshSeriesTable`]).
    mesh_series: MeshSeriesTable,
    /// The support rows assembled into K and C.
    support_matrix: SupportMatrix,
    supports: Vec<Support>,
    support_names: Vec<String>,
    body_names: Vec<String>,
    planet_names: Vec<String>,
    /// (tilt x index, tilt y index, I_p, absolute speed ratio) for gyroscopic coupling.
    gyro: Vec<(usize, usize, f64, f64)>,
    /// (x index, y index) pairs for carrier-frame Coriolis/centripetal terms.
    frame_xy: Vec<(usize, usize)>,
    /// The planets' centrifugal force per unit `Ω_c²` as generalized forces `(DOF, m C)`.
    centrifugal: Vec<(usize, f64)>,
    /// The carrier's spin DOF and the stiffness per unit `Ω_c²` of the steady centrifugal pin
    /// loads turning with it (docs/model.md §5a).
    pin_load_stiffness: Option<(usize, f64)>,
    /// The geometric stiffness of the mesh forces per unit mean mesh force (planetary
    /// arrangement; docs/model.md §5a).
    mesh_preload: Vec<PreloadPair>,
    /// The torque-balance mean force of a mesh per unit load torque.
    mesh_force_per_torque: f64,
    /// The planets riding on their pins and their centre rows `[x, y]` on the carrier (a force
    /// on such a planet's centre acts through them).
    riding_centre_rows: Vec<(usize, [Row; 2])>,
    /// Spin DOF index and frame ratio per body (for nominal inertial torque, joint states).
    spin: Vec<(Option<usize>, f64)>,
    output_spin: Option<usize>,
    output_sign: f64,
    /// A torque-driven sun (`operating.sun_drive: torque`): its drive torque.
    sun_drive: Option<TorqueDrive>,
    max_order: usize,
    vibration_channels: Vec<(String, String, usize)>,
    vibration_names: Vec<String>,
    vibration_frames: Vec<String>,
    /// Flexible shaft blocks (`model.fidelity` flexible), see [`crate::flex`].
    flex: Option<crate::flex::FlexBlocks>,
    /// Mesh mobilities `W_ij = r_i M⁻¹ r_jᵀ` (row-major, meshes × meshes) of a model with a
    /// diagonal mass matrix (empty with flexible shafts); see [`Model::mesh_mobility`].
    mesh_mobility: Vec<f64>,
}

/// The drive torque of a torque-driven sun (`operating.sun_drive: torque`, docs/model.md §5)
/// on the sun's spin: the torque that leaves the gear train's rigid-body rotation `φ`
/// (normalized to `φ_sun = 1`) unforced,
/// `T = per_load · T_load + per_accel · α − Ω_c² (frame · q) − T_load (preload · q)`:
/// its virtual work balances the load's (`per_load = |ω_out / ω_sun|` in magnitude, the
/// Willis ratio), that of the nominal spin accelerations' inertia forces (`per_accel`, the
/// train's inertia referred to the sun) and, in the planetary arrangement, that of the
/// linearized carrier frame's state-linear forces (the centripetal and pin-load terms per
/// unit `Ω_c²`, `frame`, and the mesh forces' geometric stiffness per unit load, `preload`;
/// docs/model.md §5a). The exact rotating potential is invariant under a rigid rotation and
/// does no work on it; its quadratic expansion does, by up to 5e-5 of the input torque at
/// 9000 rpm, which would spin a free train up.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueDrive {
    /// The sun's spin DOF.
    pub sun_spin: usize,
    /// Drive torque per unit load torque.
    pub per_load: f64,
    /// Drive torque per unit nominal sun acceleration [kg m²].
    pub per_accel: f64,
    /// `φᵀ` times the frame forces per unit `Ω_c²` and displacement (empty in star).
    pub frame: Vec<f64>,
    /// `φᵀ` times the mesh preload forces per unit load torque and displacement (empty in
    /// star).
    pub preload: Vec<f64>,
}

impl TorqueDrive {
    /// The state-independent part of the drive torque at load `load` and nominal
    /// acceleration `al` [N m].
    #[inline]
    pub fn torque(&self, load: f64, al: f64) -> f64 {
        self.per_load * load + self.per_accel * al
    }

    /// The state-linear part at carrier speed `wc`, load `load` and displacement `q` [N m].
    #[inline]
    pub fn frame_torque(&self, wc: f64, load: f64, q: &[f64]) -> f64 {
        let dot = |r: &[f64]| r.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
        -(wc * wc * dot(&self.frame) + load * dot(&self.preload))
    }
}

/// The mesh forces' geometric stiffness between a planet and a central member (sun or ring)
/// per unit mean mesh force, rank one: `G = c p pᵀ` on `w = u_p − u_c` (docs/model.md §5a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PreloadPair {
    /// The planet's x, y state indices.
    pub planet: [usize; 2],
    /// The central member's x, y state indices (those that are DOFs).
    pub central: [Option<usize>; 2],
    /// The unit direction perpendicular to the line of action.
    pub p: [f64; 2],
    /// The curvature `∓ cos β_b / (a sin α_t)`, summed over the helix halves [1/m].
    pub c: f64,
}

impl PreloadPair {
    /// `p · w` for the state `q`.
    #[inline(always)]
    fn projection(&self, q: &[f64]) -> f64 {
        let mut s = self.p[0] * q[self.planet[0]] + self.p[1] * q[self.planet[1]];
        for k in 0..2 {
            if let Some(i) = self.central[k] {
                s -= self.p[k] * q[i];
            }
        }
        s
    }

    /// Adds `a p` to the planet's translations and `−a p` to the central member's of `f`.
    #[inline(always)]
    fn scatter(&self, a: f64, f: &mut [f64]) {
        for k in 0..2 {
            f[self.planet[k]] += a * self.p[k];
            if let Some(i) = self.central[k] {
                f[i] -= a * self.p[k];
            }
        }
    }
}

/// Time-only excitation at one instant: nominal kinematics, loads, mesh-angle basis.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Time [s].
    pub time_s: f64,
    /// Nominal sun speed [rad/s].
    pub sun_speed_rad_s: f64,
    /// Nominal sun acceleration [rad/s²].
    pub sun_accel_rad_s2: f64,
    /// Load torque [N m].
    pub load_torque_n_m: f64,
    /// Mesh angle Φ (wrapped) [rad].
    pub mesh_angle_rad: f64,
    /// sin/cos of jΦ.
    pub basis: HarmonicBasis,
    /// Nominal spin angle of each body relative to the carrier frame (wrapped) [rad].
    pub body_angle_rad: Vec<f64>,
    /// Unbalance force of each body in the frame `[f_x, f_y]` [N] (see [`Model::fill_time_terms`]).
    pub unbalance_force_n: Vec<[f64; 2]>,
    /// Per-mesh multiplicative stiffness factor (1 = healthy); set by fault models.
    pub mesh_stiffness_factor: Vec<f64>,
    /// Per-mesh additional transmission error [m] (0 = healthy); set by fault models.
    pub mesh_extra_te_m: Vec<f64>,
    /// Per-mesh backlash change [m] (0 = healthy); set by fault models.
    pub mesh_backlash_change_m: Vec<f64>,
    /// Extra generalized force per DOF [N, N m] (fault unbalance); used only when
    /// `extra_force_active`.
    pub dof_extra_force: Vec<f64>,
    /// Whether `dof_extra_force` holds anything.
    pub extra_force_active: bool,
    /// Mesh stiffness k(t) of each mesh, faults included [N/m] (derived by
    /// [`Model::fill_time_terms`]).
    pub mesh_stiffness_n_m: Vec<f64>,
    /// Transmission error e(t) of each mesh, faults included [m] (derived).
    pub mesh_transmission_error_m: Vec<f64>,
    /// Backlash of each mesh, faults included [m] (derived).
    pub mesh_backlash_m: Vec<f64>,
    /// Time-only generalized force per DOF: load torque, unbalance and fault forces
    /// [N, N m] (derived).
    pub dof_force: Vec<f64>,
}

/// Mesh contact branch: no force (teeth apart, or in flank contact with the force clipped
/// at zero).
pub const MESH_BRANCH_OFF: u8 = 0;
/// Mesh contact branch: compressive force on the drive flank.
pub const MESH_BRANCH_DRIVE: u8 = 1;
/// Mesh contact branch: compressive force on the back flank.
pub const MESH_BRANCH_BACK: u8 = 2;

/// The contact branch of a mesh from its (natural) force: [`MESH_BRANCH_DRIVE`] when
/// positive, [`MESH_BRANCH_BACK`] when negative, [`MESH_BRANCH_OFF`] when zero.
#[inline(always)]
pub fn mesh_branch(force_n: f64) -> u8 {
    (force_n > 0.0) as u8 | (((force_n < 0.0) as u8) << 1)
}

/// Per-evaluation mesh quantities written by [`Model::accelerations`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshOutputs {
    /// Normal mesh force [N] (positive on the drive flank).
    pub force_n: Vec<f64>,
    /// Deflection δ including transmission error [m].
    pub deflection_m: Vec<f64>,
    /// Instantaneous stiffness k(t) [N/m].
    pub stiffness_n_m: Vec<f64>,
    /// Contact state.
    pub contact: Vec<ContactState>,
}

impl MeshOutputs {
    /// Buffers for `n` meshes.
    pub fn new(n: usize) -> Self {
        MeshOutputs {
            force_n: vec![0.0; n],
            deflection_m: vec![0.0; n],
            stiffness_n_m: vec![0.0; n],
            contact: vec![ContactState::Separated; n],
        }
    }
}

impl Model {
    /// The flexible shaft blocks, if `model.fidelity` is flexible.
    pub fn flex(&self) -> Option<&crate::flex::FlexBlocks> {
        self.flex.as_ref()
    }

    /// Full mass matrix (the diagonal, with the dense flexible blocks written in).
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        let mut m = DMatrix::from_diagonal(&DVector::from_column_slice(&self.mass));
        if let Some(f) = &self.flex {
            f.set_mass(&mut m);
        }
        m
    }

    /// The config the model was built from.
    pub fn config(&self) -> &ValidConfig {
        &self.config
    }
    /// Derived gear geometry.
    pub fn geometry(&self) -> &GearSetGeometry {
        &self.geometry
    }
    /// Nominal speed ratios.
    pub fn ratios(&self) -> &SpeedRatios {
        &self.ratios
    }
    /// Number of DOFs in the state.
    pub fn dof_count(&self) -> usize {
        self.mass.len()
    }
    /// `body.dof` label of each state entry.
    pub fn dof_labels(&self) -> &[String] {
        &self.dof_labels
    }
    /// Bodies.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    /// Body names.
    pub fn body_names(&self) -> &[String] {
        &self.body_names
    }
    /// The displacement of body `body`'s centre along `axis` (0: x, 1: y) as a row of the
    /// state: its own DOF, or, for a planet riding on its pin (no DOF along the axis), its
    /// pin's motion on the carrier (docs/model.md §5a); empty where the centre is held. A
    /// force `F` on the centre along the axis is the generalized force `F rowᵀ`, and its
    /// velocity is `row · q̇`.
    pub fn centre_row(&self, body: usize, axis: usize) -> Row {
        let b = &self.bodies[body];
        let mut row = Row::default();
        if let Some(ix) = b.dof_index[axis] {
            row.add(ix, 1.0);
        } else if let Some((_, rows)) = self.riding_centre_rows.iter().find(|(bi, _)| *bi == body) {
            row = rows[axis];
        }
        row
    }
    /// Planet names.
    pub fn planet_names(&self) -> &[String] {
        &self.planet_names
    }
    /// Planet count.
    pub fn planet_count(&self) -> usize {
        self.planet_names.len()
    }
    /// Mesh elements.
    pub fn meshes(&self) -> &[MeshElement] {
        &self.meshes
    }
    /// Mesh names.
    pub fn mesh_names(&self) -> &[String] {
        &self.mesh_names
    }
    /// Supports.
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }
    /// Support rows (all supports, concatenated).
    pub fn support_rows(&self) -> &[SupportRow] {
        &self.support_rows
    }
    /// Support names.
    pub fn support_names(&self) -> &[String] {
        &self.support_names
    }
    /// Diagonal mass matrix entries (with flexible shafts: the gear bodies' rigid inertias
    /// and the diagonal of the block mass for the extra coordinates; the full matrix is
    /// [`Model::mass_matrix`]).
    pub fn mass_diagonal(&self) -> &[f64] {
        &self.mass
    }
    /// Names of the member-acceleration channels (the ring's accelerations), the vibration
    /// channels of a gearbox without sensors; the published channels are
    /// [`crate::sensors::VibrationChannels`].
    pub fn acceleration_channel_names(&self) -> &[String] {
        &self.vibration_names
    }
    /// TF frame of each member-acceleration channel.
    pub fn acceleration_frame_ids(&self) -> &[String] {
        &self.vibration_frames
    }
    /// State index of each member-acceleration channel.
    pub fn acceleration_dofs(&self) -> impl Iterator<Item = usize> + '_ {
        self.vibration_channels.iter().map(|c| c.2)
    }
    /// Index of the mesh (kind, planet, half), if present.
    pub fn mesh_index(&self, kind: MeshKind, planet: usize, half: Half) -> Option<usize> {
        self.meshes
            .iter()
            .position(|m| m.kind == kind && m.planet == planet && m.half == half)
    }
    /// Nominal spin DOF index and frame speed ratio of each body.
    pub fn spin_dofs(&self) -> &[(Option<usize>, f64)] {
        &self.spin
    }
    /// Highest harmonic order used by any mesh series.
    pub fn max_harmonic_order(&self) -> usize {
        self.max_order
    }

    /// Mean mesh force per mesh [N] that torque balance predicts for an ideal gear set
    /// (equal sharing) at output torque `t_out`: `T / (N · halves · arm · cos β_b)`, the arm
    /// `r_b,ring` with the ring output (star) and `r_b,sun + r_b,ring` with the carrier output
    /// (planetary: each planet's sun and ring forces at the centre distance, `2 a cos α_t`).
    pub fn ideal_mesh_force_n(&self, load_torque_n_m: f64) -> f64 {
        load_torque_n_m * self.mesh_force_per_torque
    }
}

/// [`Model::ideal_mesh_force_n`] per unit output torque [N / (N m)].
fn mesh_force_per_torque(
    arrangement: Arrangement,
    geometry: &GearSetGeometry,
    meshes: usize,
    planets: usize,
) -> f64 {
    let halves = meshes as f64 / (2.0 * planets as f64);
    let arm = match arrangement {
        Arrangement::Star => geometry.base_radius_ring_m,
        Arrangement::Planetary => geometry.base_radius_sun_m + geometry.base_radius_ring_m,
    };
    1.0 / (planets as f64 * halves * arm * geometry.base_helix_angle_rad.cos())
}
