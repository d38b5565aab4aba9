//! The rules of a valid config, checked once into a [`ValidConfig`]: every field's range
//! and the cross-field rules (the coaxial and assembly conditions of the gear set, one
//! unbalance entry per planet, …), then the rules of the faults, the sensors and the model
//! fidelity ([`super::faults`], [`super::sensors`], [`super::fidelity`]).

use super::docs::Bound;
use super::{ConfigError, GearType, GearboxConfig, Harmonic, ValidConfig};
use crate::geometry::Arrangement;

impl GearboxConfig {
    /// Checks every rule; the first broken one is returned. [`GearboxConfig::validated`]
    /// gives the checked config as a [`ValidConfig`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        gears(self)?;
        bodies(self)?;
        supports(self)?;
        meshes(self)?;
        unbalance(self)?;
        operating(self)?;
        solver_and_outputs(self)?;
        super::faults::validate(self)?;
        super::sensors::validate(self)?;
        super::fidelity::validate(self)?;
        Ok(())
    }

    /// The config checked against every rule ([`GearboxConfig::validate`]), as the
    /// [`ValidConfig`] a model is built from.
    pub fn validated(self) -> Result<ValidConfig, ConfigError> {
        self.validate()?;
        Ok(ValidConfig(self))
    }
}

/// The gear set: tooth counts (coaxial), module, angles, widths and the planets' assembly.
fn gears(c: &GearboxConfig) -> Result<(), ConfigError> {
    let g = &c.gears;
    pos_int("gears.sun_teeth", g.sun_teeth, 6)?;
    pos_int("gears.planet_teeth", g.planet_teeth, 6)?;
    pos_int("gears.ring_teeth", g.ring_teeth, 12)?;
    if g.ring_teeth != g.sun_teeth + 2 * g.planet_teeth {
        return Err(ConfigError::invalid(
            "gears.ring_teeth",
            g.ring_teeth,
            &format!(
                "must equal sun_teeth + 2 planet_teeth = {} (standard coaxial gear set)",
                g.sun_teeth + 2 * g.planet_teeth
            ),
        ));
    }
    positive("gears.normal_module_m", g.normal_module_m)?;
    range(
        "gears.normal_pressure_angle_deg",
        g.normal_pressure_angle_deg,
        10.0,
        35.0,
    )?;
    range("gears.helix_angle_deg", g.helix_angle_deg, 0.0, 45.0)?;
    if g.gear_type != GearType::Spur && g.helix_angle_deg == 0.0 {
        return Err(ConfigError::invalid(
            "gears.helix_angle_deg",
            g.helix_angle_deg,
            "must be > 0 for helical and herringbone gears",
        ));
    }
    positive("gears.face_width_m", g.face_width_m)?;
    non_negative("gears.herringbone_gap_m", g.herringbone_gap_m)?;
    finite(
        "gears.herringbone_apex_offset_m",
        g.herringbone_apex_offset_m,
    )?;
    range(
        "gears.addendum_coefficient",
        g.addendum_coefficient,
        0.5,
        1.5,
    )?;
    let n = g.planet_angles_deg.len();
    if !(1..=12).contains(&n) {
        return Err(ConfigError::invalid(
            "gears.planet_angles_deg",
            format!("{n} planets"),
            "must list 1 to 12 planet angles",
        ));
    }
    let zsum = (g.sun_teeth + g.ring_teeth) as f64;
    for (i, a) in g.planet_angles_deg.iter().enumerate() {
        let p = format!("gears.planet_angles_deg.{i}");
        finite(&p, *a)?;
        // assembly condition: (Z_s + Z_r) ψ / 360° must be an integer for the teeth
        // of sun and ring to engage the planet at that angle (Parker & Lin 2004)
        let k = zsum * (a - g.planet_angles_deg[0]) / 360.0;
        if (k - k.round()).abs() > 1e-6 {
            return Err(ConfigError::invalid(
                &p,
                a,
                &format!(
                    "planet cannot be assembled: (Z_s+Z_r)·(ψ−ψ_1)/360° = {k:.4} must be an integer"
                ),
            ));
        }
        for (j, b) in g.planet_angles_deg.iter().enumerate().take(i) {
            let d = (a - b).rem_euclid(360.0);
            if d.min(360.0 - d) < 1e-6 {
                return Err(ConfigError::invalid(
                    &p,
                    a,
                    &format!("coincides with planet {j}"),
                ));
            }
        }
    }
    Ok(())
}

/// The bodies' masses, inertias and DOF lists.
fn bodies(c: &GearboxConfig) -> Result<(), ConfigError> {
    for (name, b) in [
        ("sun", &c.bodies.sun),
        ("planet", &c.bodies.planet),
        ("ring", &c.bodies.ring),
        ("carrier", &c.bodies.carrier),
    ] {
        positive(&format!("bodies.{name}.mass_kg"), b.mass_kg)?;
        positive(
            &format!("bodies.{name}.polar_inertia_kg_m2"),
            b.polar_inertia_kg_m2,
        )?;
        positive(
            &format!("bodies.{name}.diametral_inertia_kg_m2"),
            b.diametral_inertia_kg_m2,
        )?;
        if let Some(d) = &b.dofs {
            let mut s = d.clone();
            s.sort();
            s.dedup();
            if s.len() != d.len() {
                return Err(ConfigError::invalid(
                    &format!("bodies.{name}.dofs"),
                    format!("{d:?}"),
                    "must not repeat a DOF",
                ));
            }
        }
    }
    Ok(())
}

/// The supports' stiffness, damping and positions, and the input shaft.
fn supports(c: &GearboxConfig) -> Result<(), ConfigError> {
    let s = &c.supports;
    for (name, sup) in [
        ("sun", &s.sun),
        ("ring", &s.ring),
        ("carrier", &s.carrier),
        ("planet_bearing_left", &s.planet_bearing_left),
        ("planet_bearing_right", &s.planet_bearing_right),
    ] {
        for (i, k) in sup.stiffness.iter().enumerate() {
            non_negative(&format!("supports.{name}.stiffness.{i}"), *k)?;
        }
        if let Some(c) = &sup.damping {
            for (i, k) in c.iter().enumerate() {
                non_negative(&format!("supports.{name}.damping.{i}"), *k)?;
            }
        }
        range(
            &format!("supports.{name}.damping_ratio"),
            sup.damping_ratio,
            0.0,
            2.0,
        )?;
        finite(
            &format!("supports.{name}.axial_position_m"),
            sup.axial_position_m,
        )?;
    }
    if c.gears.arrangement == Arrangement::Star && s.ring.stiffness[5] != 0.0 {
        return Err(ConfigError::invalid(
            "supports.ring.stiffness.5",
            s.ring.stiffness[5],
            "must be 0 in the star arrangement: the ring is the output and turns (a torsional \
             support of the ring exists in `planetary`, where it is held)",
        ));
    }
    if c.gears.arrangement == Arrangement::Planetary && s.carrier.stiffness[5] != 0.0 {
        return Err(ConfigError::invalid(
            "supports.carrier.stiffness.5",
            s.carrier.stiffness[5],
            "must be 0 in the planetary arrangement: the carrier is the output and turns (a \
             torsional support of the carrier exists in `star`, where it is held)",
        ));
    }
    positive(
        "supports.input_shaft_torsional_stiffness_n_m_rad",
        s.input_shaft_torsional_stiffness_n_m_rad,
    )?;
    range(
        "supports.input_shaft_damping_ratio",
        s.input_shaft_damping_ratio,
        0.0,
        2.0,
    )?;
    Ok(())
}

/// The meshes' stiffness, its harmonics (the stiffness stays positive), TE, backlash and damping.
fn meshes(c: &GearboxConfig) -> Result<(), ConfigError> {
    for (name, m) in [
        ("sun_planet", &c.meshes.sun_planet),
        ("ring_planet", &c.meshes.ring_planet),
    ] {
        if let Some(k) = m.mean_stiffness_n_m {
            positive(&format!("meshes.{name}.mean_stiffness_n_m"), k)?;
        }
        positive(
            &format!("meshes.{name}.iso_stiffness_n_mm_um"),
            m.iso_stiffness_n_mm_um,
        )?;
        let mut eps_sum = 0.0;
        for (i, h) in m.stiffness_harmonics.iter().enumerate() {
            let p = format!("meshes.{name}.stiffness_harmonics.{i}");
            harmonic(&p, h)?;
            range(&format!("{p}.amplitude"), h.amplitude, 0.0, 0.9)?;
            eps_sum += h.amplitude;
        }
        if eps_sum >= 0.95 {
            return Err(ConfigError::invalid(
                &format!("meshes.{name}.stiffness_harmonics"),
                eps_sum,
                "sum of relative amplitudes must be < 0.95 so the stiffness stays positive",
            ));
        }
        for (i, h) in m.transmission_error.iter().enumerate() {
            let p = format!("meshes.{name}.transmission_error.{i}");
            harmonic(&p, h)?;
            range(&format!("{p}.amplitude"), h.amplitude, 0.0, 1e-3)?;
        }
        range(
            &format!("meshes.{name}.backlash_m"),
            m.backlash_m,
            0.0,
            2e-3,
        )?;
        range(
            &format!("meshes.{name}.damping_ratio"),
            m.damping_ratio,
            0.0,
            1.0,
        )?;
    }
    Ok(())
}

/// The unbalance: the balance grade, one entry per planet, each entry's range.
fn unbalance(c: &GearboxConfig) -> Result<(), ConfigError> {
    let u = &c.unbalance;
    positive("unbalance.balance_grade_mm_s", u.balance_grade_mm_s)?;
    positive("unbalance.max_sun_speed_rpm", u.max_sun_speed_rpm)?;
    let n = c.gears.planet_angles_deg.len();
    if u.planets.len() != n {
        return Err(ConfigError::invalid(
            "unbalance.planets",
            format!("{} entries", u.planets.len()),
            &format!("must have one entry per planet ({n})"),
        ));
    }
    let mut all = vec![("unbalance.sun".to_string(), &u.sun)];
    all.push(("unbalance.ring".to_string(), &u.ring));
    for (i, p) in u.planets.iter().enumerate() {
        all.push((format!("unbalance.planets.{i}"), p));
    }
    for (p, b) in all {
        if let Some(me) = b.mass_eccentricity_kg_m {
            range(&format!("{p}.mass_eccentricity_kg_m"), me, 0.0, 1.0)?;
        }
        range(
            &format!("{p}.multiple_of_permissible"),
            b.multiple_of_permissible,
            0.0,
            1000.0,
        )?;
        finite(&format!("{p}.phase_deg"), b.phase_deg)?;
    }
    Ok(())
}

/// The operating point within the limits, and the slew rates.
fn operating(c: &GearboxConfig) -> Result<(), ConfigError> {
    let o = &c.operating;
    positive("operating.max_input_speed_rad_s", o.max_input_speed_rad_s)?;
    positive("operating.max_load_torque_n_m", o.max_load_torque_n_m)?;
    let max_rpm = o.max_input_speed_rad_s * 30.0 / std::f64::consts::PI;
    range("operating.input_speed_rpm", o.input_speed_rpm, 0.0, max_rpm).map_err(|_| {
        ConfigError::invalid(
            "operating.input_speed_rpm",
            o.input_speed_rpm,
            &format!("must be >= 0 and within operating.max_input_speed_rad_s ({max_rpm} rpm)"),
        )
    })?;
    range(
        "operating.load_torque_n_m",
        o.load_torque_n_m,
        -o.max_load_torque_n_m,
        o.max_load_torque_n_m,
    )?;
    positive("operating.speed_slew_rad_s2", o.speed_slew_rad_s2)?;
    positive("operating.torque_slew_n_m_s", o.torque_slew_n_m_s)?;
    if o.sun_drive == super::SunDrive::Torque {
        let sun_dofs = (c.bodies.sun.dofs.clone()).unwrap_or_else(|| c.bodies.dof_set.dofs());
        let why = if !sun_dofs.contains(&super::Dof::Rz) {
            Some("needs the sun's rotation as a DOF (rz in bodies.sun.dofs)")
        } else if c.model.fidelity != super::fidelity::Fidelity::Rigid {
            Some("needs model.fidelity: rigid (flexible shafts keep the input shaft)")
        } else {
            None
        };
        if let Some(why) = why {
            return Err(ConfigError::invalid("operating.sun_drive", "torque", why));
        }
    }
    Ok(())
}

/// The solver settings and the load-sharing window.
fn solver_and_outputs(c: &GearboxConfig) -> Result<(), ConfigError> {
    let sv = &c.solver;
    range("solver.sample_rate_hz", sv.sample_rate_hz, 100.0, 1e6)?;
    int_range("solver.contact_substeps", sv.contact_substeps, 1, 1000)?;
    int_range("solver.substeps", sv.substeps, 1, 1000)?;
    range(
        "solver.reference_tolerance",
        sv.reference_tolerance,
        1e-14,
        1e-3,
    )?;
    positive("solver.runaway_displacement_m", sv.runaway_displacement_m)?;
    let ls = c.outputs.load_sharing_window_s;
    if !(ls.is_finite() && ls * sv.sample_rate_hz >= 1.0 && ls <= 100.0) {
        return Err(ConfigError::invalid(
            "outputs.load_sharing_window_s",
            ls,
            "must hold at least one sample and be <= 100 s",
        ));
    }
    Ok(())
}

pub(super) fn finite(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(path, v, "must be finite"))
    }
}

fn positive(path: &str, v: f64) -> Result<(), ConfigError> {
    bounded(path, v, Bound::Positive)
}

fn non_negative(path: &str, v: f64) -> Result<(), ConfigError> {
    bounded(path, v, Bound::NonNegative)
}

fn range(path: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    bounded(path, v, Bound::Closed { lo, hi })
}

fn pos_int(path: &str, v: u32, min: u32) -> Result<(), ConfigError> {
    int_range(path, v, min, u32::MAX)
}

/// An integer field in `lo..=hi`.
pub(super) fn int_range(path: &str, v: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    bounded(
        path,
        f64::from(v),
        Bound::Integer {
            lo: i64::from(lo),
            hi: i64::from(hi),
        },
    )
}

/// `v` obeys `bound` (which the rule recording of [`super::docs`] notes).
pub(super) fn bounded(path: &str, v: f64, bound: Bound) -> Result<(), ConfigError> {
    super::docs::note(path, bound);
    if bound.admits(v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(path, v, &bound.rule_text()))
    }
}

fn harmonic(path: &str, h: &Harmonic) -> Result<(), ConfigError> {
    int_range(&format!("{path}.order"), h.order, 1, 20)?;
    finite(&format!("{path}.phase_deg"), h.phase_deg)
}
