//! Rigid disk at a node: mass on `x, y, z`, diametral inertia on `θx, θy`, polar inertia on
//! `θz`, and the gyroscopic coupling `Ω I_p` between `θx` and `θy`.

use std::f64::consts::PI;

/// Rigid disk lumped at one node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disk {
    /// Node index.
    pub node: usize,
    /// Mass [kg].
    pub mass_kg: f64,
    /// Polar moment of inertia `I_p` about the shaft axis [kg·m²].
    pub polar_inertia_kg_m2: f64,
    /// Diametral moment of inertia `I_d` about a diameter through the centre [kg·m²].
    pub diametral_inertia_kg_m2: f64,
}

impl Disk {
    /// Annular disk of outer radius `r_o` [m], inner radius `r_i` [m], width `w` [m] and
    /// density `ρ` [kg/m³]: `m = ρπ(r_o² − r_i²)w`, `I_p = m(r_o² + r_i²)/2`,
    /// `I_d = m(3(r_o² + r_i²) + w²)/12`.
    pub fn from_geometry(
        node: usize,
        outer_radius_m: f64,
        inner_radius_m: f64,
        width_m: f64,
        density_kg_m3: f64,
    ) -> Self {
        let r2 = outer_radius_m.powi(2) + inner_radius_m.powi(2);
        let m = density_kg_m3 * PI * (outer_radius_m.powi(2) - inner_radius_m.powi(2)) * width_m;
        Self {
            node,
            mass_kg: m,
            polar_inertia_kg_m2: 0.5 * m * r2,
            diametral_inertia_kg_m2: m * (3.0 * r2 + width_m * width_m) / 12.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Thin solid disk: I_p = 2 I_d = m r²/2 (rigid-body identity).
    #[test]
    fn thin_solid_disk_inertia_identity() {
        let d = Disk::from_geometry(0, 0.1, 0.0, 1e-6, 7850.0);
        assert!(
            (d.polar_inertia_kg_m2 - 2.0 * d.diametral_inertia_kg_m2).abs()
                < 1e-9 * d.polar_inertia_kg_m2
        );
        assert!((d.polar_inertia_kg_m2 - 0.5 * d.mass_kg * 0.01).abs() < 1e-15);
    }
}
