//! Gear geometry of a single-stage planetary (star) gear set: the derived radii, angles,
//! contact ratios and characteristic frequencies.
//!
//! Formulas are the standard involute-gear relations (ISO 21771 / ISO 6336-1 notation):
//! transverse module `m_t = m_n / cos β`, transverse pressure angle
//! `tan α_t = tan α_n / cos β`, base helix angle `sin β_b = sin β cos α_n`, pitch radius
//! `r = z m_t / 2`, base radius `r_b = r cos α_t`. All lengths in metres, angles in radians.

use std::f64::consts::PI;

/// Tooth and blank data of the gear set (one sun, `N` identical planets, one ring).
#[derive(Debug, Clone, PartialEq)]
pub struct GearSetSpec {
    /// Sun tooth count.
    pub sun_teeth: u32,
    /// Planet tooth count.
    pub planet_teeth: u32,
    /// Ring (internal gear) tooth count.
    pub ring_teeth: u32,
    /// Normal module [m].
    pub normal_module_m: f64,
    /// Normal pressure angle [rad].
    pub normal_pressure_angle_rad: f64,
    /// Reference helix angle [rad]; 0 for spur gears.
    pub helix_angle_rad: f64,
    /// Face width of one helix half (or of the whole gear when spur/helical) [m].
    pub face_width_m: f64,
    /// Addendum coefficient `h_a* ` (addendum = h_a* m_n), usually 1.0.
    pub addendum_coefficient: f64,
}

/// Quantities derived from a [`GearSetSpec`].
#[derive(Debug, Clone, PartialEq)]
pub struct GearSetGeometry {
    /// The input data.
    pub spec: GearSetSpec,
    /// Transverse module [m].
    pub transverse_module_m: f64,
    /// Transverse pressure angle [rad].
    pub transverse_pressure_angle_rad: f64,
    /// Base helix angle [rad].
    pub base_helix_angle_rad: f64,
    /// Pitch radii sun / planet / ring [m].
    pub pitch_radius_sun_m: f64,
    /// Pitch radius of a planet [m].
    pub pitch_radius_planet_m: f64,
    /// Pitch radius of the ring [m].
    pub pitch_radius_ring_m: f64,
    /// Base radius of the sun [m].
    pub base_radius_sun_m: f64,
    /// Base radius of a planet [m].
    pub base_radius_planet_m: f64,
    /// Base radius of the ring [m].
    pub base_radius_ring_m: f64,
    /// Centre distance sun–planet (= planet–ring for standard gears) [m].
    pub centre_distance_m: f64,
    /// Transverse base pitch `π m_t cos α_t` [m].
    pub transverse_base_pitch_m: f64,
    /// Transverse contact ratio of the sun–planet (external) mesh.
    pub contact_ratio_sun_planet: f64,
    /// Transverse contact ratio of the ring–planet (internal) mesh.
    pub contact_ratio_ring_planet: f64,
    /// Overlap (face) contact ratio `b sin β / (π m_n)` of one helix half.
    pub overlap_ratio: f64,
}

impl GearSetGeometry {
    /// Derives the geometry. The caller validates the spec (see `config`), so this only
    /// computes; it never fails.
    pub fn new(spec: &GearSetSpec) -> Self {
        let beta = spec.helix_angle_rad;
        let mn = spec.normal_module_m;
        let mt = mn / beta.cos();
        let alpha_t = (spec.normal_pressure_angle_rad.tan() / beta.cos()).atan();
        let beta_b = (beta.sin() * spec.normal_pressure_angle_rad.cos()).asin();
        let r_s = 0.5 * spec.sun_teeth as f64 * mt;
        let r_p = 0.5 * spec.planet_teeth as f64 * mt;
        let r_r = 0.5 * spec.ring_teeth as f64 * mt;
        let (rb_s, rb_p, rb_r) = (
            r_s * alpha_t.cos(),
            r_p * alpha_t.cos(),
            r_r * alpha_t.cos(),
        );
        let a = r_s + r_p;
        let pbt = PI * mt * alpha_t.cos();
        let ha = spec.addendum_coefficient * mn;
        let (ra_s, ra_p, ra_r) = (r_s + ha, r_p + ha, r_r - ha);
        let sin_at = alpha_t.sin();
        let eps_sp = ((ra_s * ra_s - rb_s * rb_s).sqrt() + (ra_p * ra_p - rb_p * rb_p).sqrt()
            - a * sin_at)
            / pbt;
        let eps_rp = ((ra_p * ra_p - rb_p * rb_p).sqrt() - (ra_r * ra_r - rb_r * rb_r).sqrt()
            + a * sin_at)
            / pbt;
        GearSetGeometry {
            spec: spec.clone(),
            transverse_module_m: mt,
            transverse_pressure_angle_rad: alpha_t,
            base_helix_angle_rad: beta_b,
            pitch_radius_sun_m: r_s,
            pitch_radius_planet_m: r_p,
            pitch_radius_ring_m: r_r,
            base_radius_sun_m: rb_s,
            base_radius_planet_m: rb_p,
            base_radius_ring_m: rb_r,
            centre_distance_m: a,
            transverse_base_pitch_m: pbt,
            contact_ratio_sun_planet: eps_sp,
            contact_ratio_ring_planet: eps_rp,
            overlap_ratio: spec.face_width_m * beta.sin() / (PI * mn),
        }
    }
}

/// Which member of the gear set is held by the housing.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Arrangement {
    /// Carrier fixed (star gearbox): sun input, ring output, planets spin on fixed pins.
    Star,
    /// Ring fixed (planetary gearbox): sun input, carrier output, planets orbit.
    Planetary,
}

/// Nominal (rigid-body) speed ratios of every member for a unit sun speed, from the
/// Willis equation `(ω_s − ω_c) Z_s = −(ω_r − ω_c) Z_r`, `(ω_p − ω_c) Z_p = −(ω_s − ω_c) Z_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedRatios {
    /// Sun speed / sun speed = 1.
    pub sun: f64,
    /// Planet spin speed (relative to the carrier) per unit sun speed.
    pub planet: f64,
    /// Ring speed per unit sun speed.
    pub ring: f64,
    /// Carrier speed per unit sun speed.
    pub carrier: f64,
}

impl SpeedRatios {
    /// Ratios for the given arrangement and tooth counts.
    pub fn new(arrangement: Arrangement, zs: u32, zp: u32, zr: u32) -> Self {
        let (zs, zp, zr) = (zs as f64, zp as f64, zr as f64);
        let carrier = match arrangement {
            Arrangement::Star => 0.0,
            Arrangement::Planetary => zs / (zs + zr),
        };
        let rel = 1.0 - carrier; // ω_s − ω_c
        SpeedRatios {
            sun: 1.0,
            planet: -rel * zs / zp,
            ring: match arrangement {
                Arrangement::Star => -zs / zr,
                Arrangement::Planetary => 0.0,
            },
            carrier,
        }
    }
}

/// Characteristic frequencies [Hz] of the gear set at a given sun speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CharacteristicFrequencies {
    /// Sun rotation frequency (absolute) f_s [Hz].
    pub sun_hz: f64,
    /// Planet spin frequency relative to the carrier f_p [Hz].
    pub planet_hz: f64,
    /// Ring rotation frequency (absolute) f_r [Hz].
    pub ring_hz: f64,
    /// Carrier rotation frequency f_c [Hz].
    pub carrier_hz: f64,
    /// Mesh frequency f_m = Z_s |f_s − f_c| [Hz].
    pub mesh_hz: f64,
    /// Sun-tooth fault frequency N |f_s − f_c| [Hz].
    pub sun_fault_hz: f64,
    /// Planet-tooth fault frequency 2 f_p [Hz].
    pub planet_fault_hz: f64,
    /// Ring-tooth fault frequency N |f_r − f_c| [Hz].
    pub ring_fault_hz: f64,
    /// Planet-pass frequency N f_c [Hz] (zero for a star gearbox).
    pub planet_pass_hz: f64,
}

impl CharacteristicFrequencies {
    /// Frequencies for sun speed `sun_speed_rad_s` [rad/s] with `planets` planets.
    pub fn new(ratios: &SpeedRatios, zs: u32, planets: usize, sun_speed_rad_s: f64) -> Self {
        let f = sun_speed_rad_s.abs() / (2.0 * PI);
        let n = planets as f64;
        let rel_s = (ratios.sun - ratios.carrier).abs() * f;
        let rel_r = (ratios.ring - ratios.carrier).abs() * f;
        CharacteristicFrequencies {
            sun_hz: f,
            planet_hz: ratios.planet.abs() * f,
            ring_hz: ratios.ring.abs() * f,
            carrier_hz: ratios.carrier.abs() * f,
            mesh_hz: zs as f64 * rel_s,
            sun_fault_hz: n * rel_s,
            planet_fault_hz: 2.0 * ratios.planet.abs() * f,
            ring_fault_hz: n * rel_r,
            planet_pass_hz: n * ratios.carrier.abs() * f,
        }
    }
}

/// `x.rem_euclid(2π)`, bit for bit, without the `fmod` call for the usual arguments (a sum of
/// wrapped angles and a small vibratory angle, in `[−2π, 4π)`): `x` itself on `[0, 2π)`,
/// `x − 2π` on `[2π, 4π)` (exact: Sterbenz), `x + 2π` on `(−2π, 0)` (what `rem_euclid`
/// computes there, `x % 2π = x` plus 2π, rounded once), `rem_euclid` otherwise (−2π gives
/// −0).
#[inline]
pub fn wrap_tau(x: f64) -> f64 {
    use std::f64::consts::TAU;
    if (0.0..TAU).contains(&x) {
        x
    } else if (TAU..2.0 * TAU).contains(&x) {
        x - TAU
    } else if x > -TAU && x < 0.0 {
        x + TAU
    } else {
        x.rem_euclid(TAU)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's gear set (Zhang et al. 2025, Table 3), with the derived values of
    /// `shared/reference/facts.md` section 1 as reference.
    fn paper() -> GearSetGeometry {
        GearSetGeometry::new(&GearSetSpec {
            sun_teeth: 48,
            planet_teeth: 37,
            ring_teeth: 122,
            normal_module_m: 3.5e-3,
            normal_pressure_angle_rad: 22.5f64.to_radians(),
            helix_angle_rad: 20f64.to_radians(),
            face_width_m: 0.05,
            addendum_coefficient: 1.0,
        })
    }

    #[test]
    fn paper_geometry_matches_reference_facts() {
        let g = paper();
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() < tol;
        assert!(close(g.transverse_module_m * 1e3, 3.72462, 1e-4));
        assert!(close(
            g.transverse_pressure_angle_rad.to_degrees(),
            23.7877,
            1e-3
        ));
        assert!(close(g.base_helix_angle_rad.to_degrees(), 18.4203, 1e-3));
        assert!(close(g.pitch_radius_sun_m * 1e3, 89.391, 1e-3));
        assert!(close(g.pitch_radius_planet_m * 1e3, 68.906, 1e-3));
        assert!(close(g.pitch_radius_ring_m * 1e3, 227.202, 1e-3));
        assert!(close(g.base_radius_sun_m * 1e3, 81.797, 1e-3));
        assert!(close(g.base_radius_planet_m * 1e3, 63.052, 1e-3));
        assert!(close(g.base_radius_ring_m * 1e3, 207.900, 1e-3));
        assert!(close(g.centre_distance_m * 1e3, 158.296, 1e-3));
        assert!(close(g.contact_ratio_sun_planet, 1.473, 2e-3));
        assert!(close(g.contact_ratio_ring_planet, 1.575, 2e-3));
    }

    #[test]
    fn star_frequencies_at_9000_rpm() {
        let r = SpeedRatios::new(Arrangement::Star, 48, 37, 122);
        let w = 9000.0 * 2.0 * PI / 60.0;
        let f = CharacteristicFrequencies::new(&r, 48, 5, w);
        assert!((f.sun_hz - 150.0).abs() < 1e-9);
        assert!((f.mesh_hz - 7200.0).abs() < 1e-9);
        assert!((f.planet_hz - 194.595).abs() < 1e-3);
        assert!((f.ring_hz - 59.016).abs() < 1e-3);
        assert!((f.sun_fault_hz - 750.0).abs() < 1e-9);
        assert!((f.planet_fault_hz - 389.19).abs() < 1e-2);
        assert!((f.ring_fault_hz - 295.08).abs() < 1e-2);
        assert_eq!(f.planet_pass_hz, 0.0);
        // ring turns opposite to the sun
        assert!(r.ring < 0.0 && (r.ring + 48.0 / 122.0).abs() < 1e-12);
    }

    #[test]
    fn planetary_willis_relation_holds() {
        let r = SpeedRatios::new(Arrangement::Planetary, 48, 37, 122);
        // (ω_s − ω_c) Z_s + (ω_r − ω_c) Z_r = 0 with ω_r = 0
        assert!(((r.sun - r.carrier) * 48.0 + (r.ring - r.carrier) * 122.0).abs() < 1e-12);
        // planet-sun mesh kinematics: (ω_p − ω_c) Z_p = −(ω_s − ω_c) Z_s (planet stored relative)
        assert!((r.planet * 37.0 + (r.sun - r.carrier) * 48.0).abs() < 1e-12);
        assert!((r.carrier - 48.0 / 170.0).abs() < 1e-12);
    }

    /// `wrap_tau` is `rem_euclid(2π)` bit for bit (the definition it replaces), at the range
    /// boundaries, their neighbours, and a dense sweep over [−3π, 9π].
    #[test]
    fn wrap_tau_is_rem_euclid_bit_for_bit() {
        use std::f64::consts::TAU;
        let mut xs = vec![
            0.0,
            -0.0,
            TAU,
            -TAU,
            2.0 * TAU,
            -1e-300,
            1e-300,
            1e300,
            -1e300,
        ];
        for b in [0.0, TAU, -TAU, 2.0 * TAU] {
            let mut lo = b;
            let mut hi = b;
            for _ in 0..4 {
                lo = f64::from_bits(if lo > 0.0 {
                    lo.to_bits() - 1
                } else {
                    lo.to_bits() + 1
                });
                hi = f64::from_bits(if hi >= 0.0 {
                    hi.to_bits() + 1
                } else {
                    hi.to_bits() - 1
                });
                xs.push(lo);
                xs.push(hi);
            }
        }
        xs.extend((0..200_000).map(|i| -1.5 * TAU + 6.0 * TAU * i as f64 / 200_000.0 + 1e-9));
        for x in xs {
            assert_eq!(
                super::wrap_tau(x).to_bits(),
                x.rem_euclid(TAU).to_bits(),
                "{x:e}"
            );
        }
    }
}
