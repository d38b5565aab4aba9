//! Material and cross-section properties of a circular (solid or hollow) shaft section.
//!
//! Shear coefficient: Cowper (1966), *The shear coefficient in Timoshenko's beam theory*,
//! J. Appl. Mech. 33, 335–340, hollow circular section (also Friswell et al. 2010, Table 5.1):
//!
//! `κ = 6 (1 + ν) (1 + m²)² / [ (7 + 6ν)(1 + m²)² + (20 + 12ν) m² ]`, `m = r_i / r_o`,
//!
//! which reduces to `κ = 6 (1 + ν) / (7 + 6ν)` for a solid section.

use std::f64::consts::PI;

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus `E` [Pa].
    pub youngs_modulus_pa: f64,
    /// Shear modulus `G` [Pa].
    pub shear_modulus_pa: f64,
    /// Density `ρ` [kg/m³].
    pub density_kg_m3: f64,
}

impl Material {
    /// Material from `E` [Pa], Poisson's ratio `ν` [-] and density [kg/m³], with
    /// `G = E / (2 (1 + ν))`.
    pub fn from_poisson(youngs_modulus_pa: f64, poissons_ratio: f64, density_kg_m3: f64) -> Self {
        Self {
            youngs_modulus_pa,
            shear_modulus_pa: youngs_modulus_pa / (2.0 * (1.0 + poissons_ratio)),
            density_kg_m3,
        }
    }

    /// Poisson's ratio implied by `E` and `G`: `ν = E / (2G) − 1` [-].
    pub fn poissons_ratio(&self) -> f64 {
        self.youngs_modulus_pa / (2.0 * self.shear_modulus_pa) - 1.0
    }
}

/// Circular cross-section, solid (`inner_radius_m == 0`) or hollow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircularSection {
    /// Outer radius [m].
    pub outer_radius_m: f64,
    /// Inner (bore) radius [m]; 0 for a solid section.
    pub inner_radius_m: f64,
}

impl CircularSection {
    /// Area `A = π (r_o² − r_i²)` [m²].
    pub fn area_m2(&self) -> f64 {
        PI * (self.outer_radius_m.powi(2) - self.inner_radius_m.powi(2))
    }

    /// Diametral second moment of area `I = π (r_o⁴ − r_i⁴) / 4` [m⁴].
    pub fn second_moment_m4(&self) -> f64 {
        PI * (self.outer_radius_m.powi(4) - self.inner_radius_m.powi(4)) / 4.0
    }

    /// Polar second moment of area `J = 2I` [m⁴] (torsion constant of a circular section).
    pub fn polar_moment_m4(&self) -> f64 {
        2.0 * self.second_moment_m4()
    }

    /// Cowper's (1966) shear coefficient `κ` [-] of the hollow circular section for
    /// Poisson's ratio `ν`; see the module documentation.
    pub fn cowper_shear_coefficient(&self, poissons_ratio: f64) -> f64 {
        let nu = poissons_ratio;
        let m = self.inner_radius_m / self.outer_radius_m;
        let m2 = m * m;
        let a = (1.0 + m2).powi(2);
        6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cowper (1966), Table 1: solid circle κ = 6(1+ν)/(7+6ν); ν = 0.3 gives 0.8864.
    #[test]
    fn cowper_solid_and_thin_walled_limits() {
        let solid = CircularSection {
            outer_radius_m: 0.05,
            inner_radius_m: 0.0,
        };
        assert!((solid.cowper_shear_coefficient(0.3) - 7.8 / 8.8).abs() < 1e-12);
        // Thin-walled tube (m → 1): κ = 2(1+ν)/(4+3ν) (Cowper 1966, Table 1).
        let thin = CircularSection {
            outer_radius_m: 1.0,
            inner_radius_m: 0.999_999,
        };
        let expect = 2.0 * 1.3 / (4.0 + 0.9);
        assert!((thin.cowper_shear_coefficient(0.3) - expect).abs() < 1e-6);
    }

    #[test]
    fn shear_modulus_from_poisson() {
        let m = Material::from_poisson(2.1e11, 0.3, 7850.0);
        assert!((m.shear_modulus_pa - 2.1e11 / 2.6).abs() < 1.0);
        assert!((m.poissons_ratio() - 0.3).abs() < 1e-12);
    }
}
