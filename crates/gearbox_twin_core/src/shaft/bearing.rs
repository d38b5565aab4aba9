//! Linear bearing/support from a node to the rigid ground: anisotropic and cross-coupled
//! lateral stiffness and damping, axial, tilting and torsional terms.

use super::config::BearingConfig;

/// 2×2 lateral coefficients `[[xx, xy], [yx, yy]]` plus axial, tilt and torsion terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SupportCoefficients {
    /// Lateral matrix `[[xx, xy], [yx, yy]]` acting on `(x, y)` [N/m or N·s/m].
    pub lateral: [[f64; 2]; 2],
    /// Axial coefficient on `z` [N/m or N·s/m].
    pub axial: f64,
    /// Tilting coefficient on `θx` and `θy` [N·m/rad or N·m·s/rad].
    pub tilt: f64,
    /// Torsional coefficient on `θz` [N·m/rad or N·m·s/rad].
    pub torsion: f64,
}

/// A bearing at a node: reaction `f = −K q − C q̇` on the node's DOFs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bearing {
    /// Node index.
    pub node: usize,
    /// Stiffness coefficients [N/m, N·m/rad].
    pub stiffness: SupportCoefficients,
    /// Damping coefficients [N·s/m, N·m·s/rad].
    pub damping: SupportCoefficients,
}

impl Bearing {
    /// Bearing at `node` from a validated [`BearingConfig`].
    pub fn from_config(node: usize, b: &BearingConfig) -> Self {
        Self {
            node,
            stiffness: SupportCoefficients {
                lateral: [
                    [b.kxx_n_per_m, b.kxy_n_per_m],
                    [b.kyx_n_per_m, b.kyy_n_per_m],
                ],
                axial: b.kzz_n_per_m,
                tilt: b.k_tilt_n_m_per_rad,
                torsion: b.k_torsion_n_m_per_rad,
            },
            damping: SupportCoefficients {
                lateral: [
                    [b.cxx_n_s_per_m, b.cxy_n_s_per_m],
                    [b.cyx_n_s_per_m, b.cyy_n_s_per_m],
                ],
                axial: b.czz_n_s_per_m,
                tilt: b.c_tilt_n_m_s_per_rad,
                torsion: b.c_torsion_n_m_s_per_rad,
            },
        }
    }
}
