//! Building a [`Model`] from a config, in named stages: the gear set, the bodies and their
//! DOFs, the meshes, the supports, the inertial couplings, and the evaluation layout.

use super::*;
use crate::config::{
    BodyConfig, BodyUnbalance, GearsConfig, SunDrive, UnbalanceConfig, UnbalancePhaseReference,
    ValidConfig,
};

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The gear set of a config: its specification, geometry and speed ratios.
struct GearSet {
    spec: GearSetSpec,
    geo: GearSetGeometry,
    ratios: SpeedRatios,
    star: bool,
}

impl GearSet {
    /// The gear set, refused when a transverse contact ratio is below 1.
    fn of(config: &GearboxConfig) -> Result<GearSet, ConfigError> {
        let g = &config.gears;
        let spur = g.gear_type == GearType::Spur;
        let spec = GearSetSpec {
            sun_teeth: g.sun_teeth,
            planet_teeth: g.planet_teeth,
            ring_teeth: g.ring_teeth,
            normal_module_m: g.normal_module_m,
            normal_pressure_angle_rad: g.normal_pressure_angle_deg.to_radians(),
            helix_angle_rad: if spur {
                0.0
            } else {
                g.helix_angle_deg.to_radians()
            },
            face_width_m: g.face_width_m,
            addendum_coefficient: g.addendum_coefficient,
        };
        let geo = GearSetGeometry::new(&spec);
        for (p, eps) in [
            ("sun_planet", geo.contact_ratio_sun_planet),
            ("ring_planet", geo.contact_ratio_ring_planet),
        ] {
            if !(eps.is_finite() && eps >= 1.0) {
                return Err(ConfigError::Invalid {
                    path: "gears".into(),
                    value: format!("{p} transverse contact ratio {eps:.3}"),
                    rule: "must be >= 1 for continuous meshing".into(),
                });
            }
        }
        Ok(GearSet {
            spec,
            geo,
            ratios: SpeedRatios::new(g.arrangement, g.sun_teeth, g.planet_teeth, g.ring_teeth),
            star: g.arrangement == Arrangement::Star,
        })
    }
}

/// The unbalance `m e` of a body [kg m]: the configured value, else its multiple of the
/// permissible unbalance of the balance grade at the body's maximum speed.
fn unbalance_kg_m(u: &UnbalanceConfig, b: &BodyUnbalance, mass: f64, ratio: f64) -> f64 {
    let g_m_s = u.balance_grade_mm_s * 1e-3;
    let w_max = u.max_sun_speed_rpm * PI / 30.0;
    b.mass_eccentricity_kg_m.unwrap_or_else(|| {
        let w = (w_max * ratio).abs();
        if w > 0.0 {
            b.multiple_of_permissible * mass * g_m_s / w
        } else {
            0.0
        }
    })
}

/// A body of kind `kind` named `name` from its config `bc`, centred at `centre`, turning at
/// `(frame, absolute)` speed ratios, with the unbalance `(m e [kg m], phase [rad])`; its DOFs
/// are assigned later ([`assign_dofs`]).
fn body(
    name: String,
    kind: BodyKind,
    bc: &BodyConfig,
    centre: [f64; 3],
    (frame_ratio, abs_ratio): (f64, f64),
    (unbalance, phase): (f64, f64),
) -> Body {
    Body {
        name,
        kind,
        mass_kg: bc.mass_kg,
        polar_inertia_kg_m2: bc.polar_inertia_kg_m2,
        diametral_inertia_kg_m2: bc.diametral_inertia_kg_m2,
        centre_m: centre,
        dof_index: [None; 6],
        frame_speed_ratio: frame_ratio,
        absolute_speed_ratio: abs_ratio,
        unbalance_kg_m: unbalance,
        unbalance_phase_rad: phase,
        unbalance_phase_sin_cos: phase.sin_cos(),
    }
}

/// Whether the carrier is a body: always in the planetary arrangement (the output), and in
/// star when it sits on a torsional support (`supports.carrier.stiffness` rz > 0; otherwise
/// the star carrier is rigidly fixed and not modelled).
fn carrier_is_a_body(config: &GearboxConfig, star: bool) -> bool {
    !star || config.supports.carrier.stiffness[5] > 0.0
}

/// The bodies in state order: sun, planets, ring and (planetary arrangement, or a star
/// carrier on a torsional support) carrier.
fn build_bodies(config: &GearboxConfig, gs: &GearSet) -> Vec<Body> {
    let (g, u, bc, r) = (&config.gears, &config.unbalance, &config.bodies, &gs.ratios);
    let mut bodies = Vec::new();
    bodies.push(body(
        "sun".into(),
        BodyKind::Sun,
        &bc.sun,
        [0.0; 3],
        (r.sun - r.carrier, r.sun),
        (
            unbalance_kg_m(u, &u.sun, bc.sun.mass_kg, r.sun),
            u.sun.phase_deg.to_radians(),
        ),
    ));
    let a = gs.geo.centre_distance_m;
    for (i, ang) in g.planet_angles_deg.iter().enumerate() {
        let psi = ang.to_radians();
        bodies.push(body(
            format!("planet{}", i + 1),
            BodyKind::Planet(i),
            &bc.planet,
            [a * psi.cos(), a * psi.sin(), 0.0],
            (r.planet, r.planet + r.carrier),
            (
                unbalance_kg_m(u, &u.planets[i], bc.planet.mass_kg, r.planet),
                u.planets[i].phase_deg.to_radians()
                    + match u.phase_reference {
                        UnbalancePhaseReference::Housing => 0.0,
                        UnbalancePhaseReference::PlanetPosition => psi,
                    },
            ),
        ));
    }
    bodies.push(body(
        "ring".into(),
        BodyKind::Ring,
        &bc.ring,
        [0.0; 3],
        (r.ring - r.carrier, r.ring),
        (
            unbalance_kg_m(u, &u.ring, bc.ring.mass_kg, r.ring),
            u.ring.phase_deg.to_radians(),
        ),
    ));
    if carrier_is_a_body(config, gs.star) {
        bodies.push(body(
            "carrier".into(),
            BodyKind::Carrier,
            &bc.carrier,
            [0.0; 3],
            (0.0, r.carrier),
            (0.0, 0.0),
        ));
    }
    bodies
}

/// Assigns the state indices of the bodies' active DOFs (in body order, `x y z rx ry rz`
/// within a body); returns the DOF labels and the mass or inertia of each.
fn assign_dofs(
    config: &GearboxConfig,
    bodies: &mut [Body],
    star: bool,
) -> Result<(Vec<String>, Vec<f64>), ConfigError> {
    let bc = &config.bodies;
    let global_dofs = bc.dof_set.dofs();
    let mut dof_labels = Vec::new();
    let mut mass = Vec::new();
    for b in bodies.iter_mut() {
        let cfg_dofs = match b.kind {
            BodyKind::Sun => &bc.sun.dofs,
            BodyKind::Planet(_) => &bc.planet.dofs,
            BodyKind::Ring => &bc.ring.dofs,
            BodyKind::Carrier => &bc.carrier.dofs,
        };
        let mut active = cfg_dofs.clone().unwrap_or_else(|| global_dofs.clone());
        // a star carrier on a torsional support turns on it and is otherwise held by the
        // housing
        if star && b.kind == BodyKind::Carrier {
            active = vec![Dof::Rz];
        }
        // the held member of a planetary arrangement (the ring) turns only on a torsional
        // support (`supports.ring.stiffness` rz > 0)
        if !star && b.kind == BodyKind::Ring && config.supports.ring.stiffness[5] == 0.0 {
            active.retain(|d| *d != Dof::Rz);
        }
        for d in Dof::ALL {
            if active.contains(&d) {
                b.dof_index[d.index()] = Some(mass.len());
                dof_labels.push(format!("{}.{}", b.name, d.name()));
                mass.push(b.inertia_for(d));
            }
        }
    }
    if mass.is_empty() {
        return Err(ConfigError::Invalid {
            path: "bodies.dof_set".into(),
            value: "no DOF".into(),
            rule: "the model needs at least one DOF".into(),
        });
    }
    Ok((dof_labels, mass))
}

/// Adds to the carrier's masses those of the planets riding on their pins (the planet
/// translations that are not DOFs, [`RowWriter::add_point`]): the planet's kinetic energy
/// `½ m_p |T q̇_c|²` along a held axis with `T` its centre row on the carrier. The mass matrix
/// stays diagonal only when the planets' couplings between the carrier's DOFs cancel (the
/// planets balanced about the axis, as evenly spaced ones are); otherwise the config is
/// refused. The rows of an element touching a riding planet also span the carrier's DOFs,
/// so the DOF counts are checked against the row capacity.
fn carry_planet_masses(
    rows: &RowWriter<'_>,
    mass: &mut [f64],
    labels: &[String],
) -> Result<(), ConfigError> {
    let Some(ci) = rows.carrier else {
        return Ok(());
    };
    let bodies = rows.bodies;
    let dofs = |b: &Body| b.dof_index.iter().flatten().count();
    let mut coupling: Vec<((usize, usize), f64)> = Vec::new();
    let mut any = false;
    for (bi, b) in bodies.iter().enumerate() {
        if !matches!(b.kind, BodyKind::Planet(_)) {
            continue;
        }
        for k in (0..3).filter(|&k| b.dof_index[k].is_none()) {
            let mut d = [0.0; 3];
            d[k] = 1.0;
            let row = rows.centre(bi, d);
            any |= row.len > 0;
            for i in 0..row.len {
                for j in 0..row.len {
                    let key = (row.idx[i] as usize, row.idx[j] as usize);
                    let m = b.mass_kg * row.coef[i] * row.coef[j];
                    match coupling.iter_mut().find(|(kk, _)| *kk == key) {
                        Some((_, v)) => *v += m,
                        None => coupling.push((key, m)),
                    }
                }
            }
        }
    }
    if !any {
        return Ok(());
    }
    let widest = bodies
        .iter()
        .filter(|b| b.kind != BodyKind::Carrier)
        .map(dofs)
        .max()
        .unwrap_or(0);
    if 2 * widest + dofs(&bodies[ci]) > ROW_CAPACITY {
        return Err(ConfigError::Invalid {
            path: "bodies.planet.dofs".into(),
            value: "planets without translation DOFs".into(),
            rule: format!(
                "a planet without translations rides on the carrier, so its mesh rows span three \
                 bodies: the DOFs of the sun (or ring), the planet and the carrier must total at \
                 most {ROW_CAPACITY}; give the planets their translations or the carrier fewer DOFs"
            ),
        });
    }
    let diagonal: Vec<(usize, f64)> = coupling
        .iter()
        .filter(|((i, j), _)| i == j)
        .map(|((i, _), m)| (*i, *m))
        .collect();
    for &((i, j), m) in coupling.iter().filter(|((i, j), _)| i != j) {
        let mii = mass[i] + diagonal.iter().find(|(k, _)| *k == i).map_or(0.0, |d| d.1);
        let mjj = mass[j] + diagonal.iter().find(|(k, _)| *k == j).map_or(0.0, |d| d.1);
        if m.abs() > 1e-9 * (mii * mjj).sqrt() {
            return Err(ConfigError::Invalid {
                path: "gears.planet_angles_deg".into(),
                value: format!("{} and {} coupled by {m:.3e}", labels[i], labels[j]),
                rule: "planets without translation DOFs ride on the carrier and must be balanced \
                       about its axis (Σ m C = 0, as evenly spaced planets are) when the carrier \
                       translates and turns: otherwise their masses couple its DOFs; give the \
                       planets their translations"
                    .into(),
            });
        }
    }
    for (i, m) in diagonal {
        mass[i] += m;
    }
    Ok(())
}

/// Writes the deflection rows of elements on the bodies.
struct RowWriter<'a> {
    bodies: &'a [Body],
    /// The carrier (planetary arrangement): a planet without a translation DOF rides on its
    /// pin, so its centre moves with the carrier along that axis (docs/model.md §5a).
    carrier: Option<usize>,
}

impl RowWriter<'_> {
    /// Adds the displacement of material point `p` of body `bi` along `d` (times `sign`).
    /// A planet's centre translation that is not a DOF is its pin's on the carrier (a rigid
    /// bearing along that axis), or zero without a carrier (star: the pin is in the housing).
    fn add_point(&self, row: &mut Row, bi: usize, p: [f64; 3], d: [f64; 3], sign: f64) {
        let b = &self.bodies[bi];
        let r = sub(p, b.centre_m);
        let m = cross(r, d);
        for (k, coef) in [d[0], d[1], d[2], m[0], m[1], m[2]].into_iter().enumerate() {
            if let Some(ix) = b.dof_index[k] {
                row.add(ix, sign * coef);
            }
        }
        if let (BodyKind::Planet(_), Some(ci)) = (b.kind, self.carrier) {
            let held = std::array::from_fn(|k| if b.dof_index[k].is_none() { d[k] } else { 0.0 });
            if held != [0.0; 3] {
                self.add_point(row, ci, b.centre_m, held, sign);
            }
        }
    }

    /// The displacement of body `bi`'s centre along `d`, as a row (a planet's held
    /// translations through its pin, as [`RowWriter::add_point`]).
    fn centre(&self, bi: usize, d: [f64; 3]) -> Row {
        let mut row = Row::default();
        self.add_point(&mut row, bi, self.bodies[bi].centre_m, d, 1.0);
        row
    }

    /// Adds the rotation of body `bi` about the axis `d` (times `sign`).
    fn add_rotation(&self, row: &mut Row, bi: usize, d: [f64; 3], sign: f64) {
        let b = &self.bodies[bi];
        for (k, coef) in d.iter().enumerate() {
            if let Some(ix) = b.dof_index[3 + k] {
                row.add(ix, sign * coef);
            }
        }
    }
}

/// The body index of the sun, the ring and (planetary arrangement) the carrier.
fn central_bodies(bodies: &[Body]) -> (usize, usize, Option<usize>) {
    let body_index = |k: BodyKind| bodies.iter().position(|b| b.kind == k);
    (
        body_index(BodyKind::Sun).expect("sun"),
        body_index(BodyKind::Ring).expect("ring"),
        body_index(BodyKind::Carrier),
    )
}

/// The helix halves `(half, axial position of its pitch point, hand, phase)` of every mesh:
/// `hand` is the sign of the axial component of the sun's force on the planet
/// ([`crate::config::HelixHand::sign`] of the sun's hand in the half) and `phase` the half's
/// mesh phase [rad of mesh angle] relative to the apex plane z = 0 (docs/model.md §4): the
/// tooth contact at axial position `z` of a half of hand `h` is shifted by `h z tan β` along
/// the pitch circle, a mesh phase of `2 h z tan β / m_t`, the same for the two halves of a
/// herringbone (`h` and `z` both change sign), whose right half is turned by the apex offset
/// `s` on top (`2 s / m_t`).
fn helix_halves(g: &GearsConfig, tan_beta: f64, mt: f64) -> Vec<(Half, f64, f64, f64)> {
    match g.gear_type {
        GearType::Spur | GearType::Helical => vec![(Half::Single, 0.0, 1.0, 0.0)],
        GearType::Herringbone => {
            let zh = 0.5 * (g.face_width_m + g.herringbone_gap_m);
            let h = g.herringbone_sun_left_hand.sign();
            let phase = 2.0 * h * zh * tan_beta / mt;
            vec![
                (Half::Left, zh, h, phase),
                (
                    Half::Right,
                    -zh,
                    -h,
                    phase + 2.0 * g.herringbone_apex_offset_m / mt,
                ),
            ]
        }
    }
}

/// The mesh name: `sun_planet3`, or `ring_planet3_left` for a helix half.
fn mesh_name(kind: MeshKind, half: Half, planet: usize) -> String {
    let central = match kind {
        MeshKind::SunPlanet => "sun",
        MeshKind::RingPlanet => "ring",
    };
    match half {
        Half::Single => format!("{central}_planet{}", planet + 1),
        Half::Left => format!("{central}_planet{}_left", planet + 1),
        Half::Right => format!("{central}_planet{}_right", planet + 1),
    }
}

/// The transverse direction of the line of action of a mesh (force on the planet at its
/// pitch point, before the `cos β_b` factor) and the axial component, for the planet's
/// radial and tangential unit vectors `er`, `et`, the transverse pressure angle `alpha` and
/// the half's `hand · sin β_b`.
fn transverse_normal(
    kind: MeshKind,
    alpha: f64,
    er: [f64; 3],
    et: [f64; 3],
    hand_sb: f64,
) -> ([f64; 2], f64) {
    match kind {
        // force on the planet at the sun-side pitch point
        MeshKind::SunPlanet => (
            [
                alpha.cos() * et[0] + alpha.sin() * er[0],
                alpha.cos() * et[1] + alpha.sin() * er[1],
            ],
            hand_sb,
        ),
        // force on the planet at the ring-side pitch point
        MeshKind::RingPlanet => (
            [
                alpha.cos() * et[0] - alpha.sin() * er[0],
                alpha.cos() * et[1] - alpha.sin() * er[1],
            ],
            -hand_sb,
        ),
    }
}

/// The mesh elements: per planet its sun and ring mesh, per helix half (docs/model.md §4).
fn build_meshes(config: &GearboxConfig, gs: &GearSet, rows: &RowWriter<'_>) -> Vec<MeshElement> {
    let (g, bc, geo) = (&config.gears, &config.bodies, &gs.geo);
    let (sun_i, ring_i, _) = central_bodies(rows.bodies);
    let spec = &gs.spec;
    let add_point = |row: &mut Row, bi, p, d, sign| rows.add_point(row, bi, p, d, sign);
    let alpha = geo.transverse_pressure_angle_rad;
    let beta_b = geo.base_helix_angle_rad;
    let (cb, sb) = (beta_b.cos(), beta_b.sin());
    let tan_beta = spec.helix_angle_rad.tan();
    let mt = geo.transverse_module_m;
    let halves = helix_halves(g, tan_beta, mt);
    let zs = g.sun_teeth as f64;
    let zp = g.planet_teeth as f64;
    // sun–ring phase within a planet (standard gears, pitch-point reference):
    // γ_rs = (Z_p − 1)/2 mesh periods (docs/model.md §4).
    let gamma_rs = PI * (zp - 1.0);
    let rb = [
        geo.base_radius_sun_m,
        geo.base_radius_planet_m,
        geo.base_radius_ring_m,
    ];
    let m_eq = |i_a: f64, r_a: f64, i_b: f64, r_b: f64| {
        let (ma, mb) = (i_a / (r_a * r_a), i_b / (r_b * r_b));
        ma * mb / (ma + mb)
    };
    let me_sp = m_eq(
        bc.sun.polar_inertia_kg_m2,
        rb[0],
        bc.planet.polar_inertia_kg_m2,
        rb[1],
    );
    let me_rp = m_eq(
        bc.ring.polar_inertia_kg_m2,
        rb[2],
        bc.planet.polar_inertia_kg_m2,
        rb[1],
    );
    let mut meshes = Vec::new();
    for (pi, ang) in g.planet_angles_deg.iter().enumerate() {
        let psi = ang.to_radians();
        let planet_bi = 1 + pi;
        let er = [psi.cos(), psi.sin(), 0.0];
        let et = [-psi.sin(), psi.cos(), 0.0];
        for (kind, mcfg, central_bi, radius, me) in [
            (
                MeshKind::SunPlanet,
                &config.meshes.sun_planet,
                sun_i,
                geo.pitch_radius_sun_m,
                me_sp,
            ),
            (
                MeshKind::RingPlanet,
                &config.meshes.ring_planet,
                ring_i,
                geo.pitch_radius_ring_m,
                me_rp,
            ),
        ] {
            for &(half, zh, hand, half_phase) in &halves {
                let (n_t, axial) = transverse_normal(kind, alpha, er, et, hand * sb);
                let n = [cb * n_t[0], cb * n_t[1], axial];
                let p = [radius * er[0], radius * er[1], zh];
                let mut row = Row::default();
                add_point(&mut row, central_bi, p, n, 1.0);
                add_point(&mut row, planet_bi, p, n, -1.0);
                let k0 = mcfg.mean_stiffness_n_m.unwrap_or_else(|| {
                    mcfg.iso_stiffness_n_mm_um * 1e9 * g.face_width_m / (cb * cb)
                });
                // mesh phase: planet position, sun–ring offset, helix half offset
                let gamma = -zs * (psi - g.planet_angles_deg[0].to_radians())
                    + if kind == MeshKind::RingPlanet {
                        gamma_rs
                    } else {
                        0.0
                    }
                    + half_phase;
                let gamma = gamma.rem_euclid(2.0 * PI);
                let name = mesh_name(kind, half, pi);
                meshes.push(MeshElement {
                    name,
                    kind,
                    planet: pi,
                    half,
                    row,
                    mean_stiffness_n_m: k0,
                    stiffness: PhasedSeries::new(&mcfg.stiffness_harmonics, 1.0, gamma),
                    transmission_error: PhasedSeries::new(&mcfg.transmission_error, 1.0, gamma),
                    damping_n_s_m: 2.0 * mcfg.damping_ratio * (k0 * me).sqrt(),
                    backlash_m: mcfg.backlash_m,
                    normal: n,
                    point_m: p,
                    phase_rad: gamma,
                    half_phase_rad: half_phase,
                });
            }
        }
    }
    meshes
}

/// The Hessian `H` of a mesh's transverse gap with respect to the planet centre's
/// displacement `w = (w_x, w_y)` relative to the central member's centre (the gears held in
/// rotation), from the exact involute kinematics (docs/model.md §5a): the gap of a line of
/// action of length `L = a sin α_t` between the base-circle tangency points behaves as a strut,
/// `H = c p pᵀ` with `c = ∓ cos β_b / L` and `p = cos α_t e_r ∓ sin α_t e_t` perpendicular to
/// the line, the upper signs for the sun mesh (compressed), the lower for the ring mesh.
/// Returns `(p, c)` for the planet at the radial direction `er`.
pub(super) fn mesh_gap_rank_one(
    kind: MeshKind,
    geo: &GearSetGeometry,
    er: [f64; 2],
) -> ([f64; 2], f64) {
    let alpha = geo.transverse_pressure_angle_rad;
    let et = [-er[1], er[0]];
    let s = match kind {
        MeshKind::SunPlanet => -1.0,
        MeshKind::RingPlanet => 1.0,
    };
    let p = [0, 1].map(|k| alpha.cos() * er[k] + s * alpha.sin() * et[k]);
    (
        p,
        s * geo.base_helix_angle_rad.cos() / (geo.centre_distance_m * alpha.sin()),
    )
}

/// The geometric stiffness of the mesh forces per unit force (planetary arrangement), one
/// rank-one term per planet and central member ([`PreloadPair`]): the mesh force turns its
/// line of action and changes its pressure angle as the planet centre moves relative to the
/// sun's or the ring's, so a mesh force `F` adds the stiffness `F H` ([`mesh_gap_rank_one`],
/// `H = c p pᵀ`) on `w = u_p − u_c`; the helix halves of a mesh share `p` and add their `c`.
/// The model evaluates it at the operating point's mean force (`F̄`, a linear term of the
/// load). It keeps torque balance exact at the carrier speed, where the planets stand out on
/// their bearings by the centrifugal deflection (0.2 mm at 9000 rpm on the default gearbox),
/// which would otherwise cost `δ_0 / a` (0.13 %); in the star arrangement there is no such
/// deflection and the term, a relative stiffness of order `F / (k a)` on the floating
/// members, is left out as in the paper. Planets that ride on their pins (no translations)
/// are left out too: their orbit with the carrier keeps the centre distance.
fn mesh_preload_stiffness(
    meshes: &[MeshElement],
    bodies: &[Body],
    geo: &GearSetGeometry,
) -> Vec<PreloadPair> {
    let (sun_i, ring_i, _) = central_bodies(bodies);
    let mut pairs: Vec<(usize, MeshKind, PreloadPair)> = Vec::new();
    for m in meshes {
        let planet = &bodies[1 + m.planet];
        let (Some(px), Some(py)) = (planet.dof_index[0], planet.dof_index[1]) else {
            continue;
        };
        let central = &bodies[match m.kind {
            MeshKind::SunPlanet => sun_i,
            MeshKind::RingPlanet => ring_i,
        }];
        let c = planet.centre_m;
        let r = c[0].hypot(c[1]);
        let (p, coef) = mesh_gap_rank_one(m.kind, geo, [c[0] / r, c[1] / r]);
        match pairs
            .iter_mut()
            .find(|(pl, k, _)| *pl == m.planet && *k == m.kind)
        {
            Some((_, _, pair)) => pair.c += coef,
            None => pairs.push((
                m.planet,
                m.kind,
                PreloadPair {
                    planet: [px, py],
                    central: [central.dof_index[0], central.dof_index[1]],
                    p,
                    c: coef,
                },
            )),
        }
    }
    pairs.into_iter().map(|(_, _, pair)| pair).collect()
}

/// The support elements under construction and their rows.
struct SupportList<'a> {
    rows: &'a RowWriter<'a>,
    supports: Vec<Support>,
    support_rows: Vec<SupportRow>,
}

impl SupportList<'_> {
    /// Adds support `name` of body `bi` (to the housing, or to body `other`) with the spring
    /// and damper rows of `sc` along the unit axes `frame` of its x, y, z (and the tilts about
    /// x, y), and with `torsional` its rz row. Only the ring of a planetary arrangement has a
    /// torsional support (`supports.ring.stiffness` rz, when it is not held rigidly): the
    /// input shaft holds the sun in rotation, the ring turns in star, the carrier is the
    /// planetary output and the planets spin on their bearings.
    fn add(
        &mut self,
        name: String,
        bi: usize,
        other: Option<usize>,
        sc: &SupportConfig,
        frame: [[f64; 3]; 3],
        torsional: bool,
    ) {
        const LABELS: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
        let b = &self.rows.bodies[bi];
        let p = [
            b.centre_m[0],
            b.centre_m[1],
            b.centre_m[2] + sc.axial_position_m,
        ];
        let first = self.support_rows.len();
        let mut row_labels = Vec::new();
        for k in 0..6 {
            if k == 5 && !torsional {
                continue;
            }
            let kk = sc.stiffness[k];
            let mut row = Row::default();
            let axis = frame[k % 3];
            if k < 3 {
                self.rows.add_point(&mut row, bi, p, axis, 1.0);
                if let Some(o) = other {
                    self.rows.add_point(&mut row, o, p, axis, -1.0);
                }
            } else {
                self.rows.add_rotation(&mut row, bi, axis, 1.0);
                if let Some(o) = other {
                    self.rows.add_rotation(&mut row, o, axis, -1.0);
                }
            }
            let c = match &sc.damping {
                Some(c) => c[k],
                None => {
                    let d = Dof::ALL[k];
                    2.0 * sc.damping_ratio * (kk * b.inertia_for(d)).sqrt()
                }
            };
            // (a bearing of a planet that rides on its pin along this axis: the row cancels)
            if row.coef[..row.len].iter().all(|&x| x == 0.0) || (kk == 0.0 && c == 0.0) {
                continue;
            }
            self.support_rows.push(SupportRow {
                row,
                stiffness: kk,
                damping: c,
            });
            row_labels.push(LABELS[k]);
        }
        if self.support_rows.len() > first {
            self.supports.push(Support {
                name,
                first_row: first,
                row_count: self.support_rows.len() - first,
                row_labels,
            });
        }
    }
}

/// The support elements and their rows: the sun, ring and carrier supports, the planet
/// bearings and the input shaft.
fn build_supports(config: &GearboxConfig, rows: &RowWriter<'_>) -> (Vec<Support>, Vec<SupportRow>) {
    let (g, bodies) = (&config.gears, rows.bodies);
    let (sun_i, ring_i, carrier_i) = central_bodies(bodies);
    let mut list = SupportList {
        rows,
        supports: Vec::new(),
        support_rows: Vec::new(),
    };
    let global = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let s = &config.supports;
    list.add("sun_support".into(), sun_i, None, &s.sun, global, false);
    // the ring's rz row: in star it turns (the output; the rule keeps the entry 0), in
    // planetary it is its torsional support (a DOF only when that is finite)
    list.add(
        "ring_support".into(),
        ring_i,
        None,
        &s.ring,
        global,
        config.gears.arrangement == Arrangement::Planetary,
    );
    // the carrier's rz row: in planetary it is the output and turns (the rule keeps the
    // entry 0); a star carrier is a body only on its torsional support
    if let Some(ci) = carrier_i {
        list.add(
            "carrier_support".into(),
            ci,
            None,
            &s.carrier,
            global,
            config.gears.arrangement == Arrangement::Star,
        );
    }
    for (pi, ang) in g.planet_angles_deg.iter().enumerate() {
        let psi = ang.to_radians();
        let local = [
            [psi.cos(), psi.sin(), 0.0],
            [-psi.sin(), psi.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        for (side, sc) in [
            ("left", &s.planet_bearing_left),
            ("right", &s.planet_bearing_right),
        ] {
            list.add(
                format!("planet{}_bearing_{side}", pi + 1),
                1 + pi,
                carrier_i,
                sc,
                local,
                false,
            );
        }
    }
    // input shaft: torsional spring between the drive (nominal angle) and the sun (a
    // torque-driven sun has none: Model::torque_drive)
    if bodies[sun_i].dof_index[5].is_some() && config.operating.sun_drive == SunDrive::Speed {
        let mut row = Row::default();
        rows.add_rotation(&mut row, sun_i, [0.0, 0.0, 1.0], 1.0);
        let k = s.input_shaft_torsional_stiffness_n_m_rad;
        let first = list.support_rows.len();
        list.support_rows.push(SupportRow {
            row,
            stiffness: k,
            damping: 2.0
                * s.input_shaft_damping_ratio
                * (k * bodies[sun_i].polar_inertia_kg_m2).sqrt(),
        });
        list.supports.push(Support {
            name: "input_shaft".into(),
            first_row: first,
            row_count: 1,
            row_labels: vec!["rz"],
        });
    }

    (list.supports, list.support_rows)
}

/// The inertial couplings of the bodies.
struct InertialTerms {
    /// (tilt x index, tilt y index, I_p, absolute speed ratio) for gyroscopic coupling.
    gyro: Vec<(usize, usize, f64, f64)>,
    /// (x index, y index) pairs for carrier-frame Coriolis/centripetal terms.
    frame_xy: Vec<(usize, usize)>,
    /// Spin DOF index and frame ratio per body.
    spin: Vec<(Option<usize>, f64)>,
    /// The output member's spin DOF and the sign of the load torque on it.
    output_spin: Option<usize>,
    output_sign: f64,
    /// The planets' centrifugal force per unit `Ω_c²` as generalized forces `(DOF, m C)`
    /// (through a held planet's pin onto the carrier).
    centrifugal: Vec<(usize, f64)>,
    /// The carrier's spin DOF and the stiffness per unit `Ω_c²` of the steady centrifugal pin
    /// loads turning with it, `Σ m_p |C_n|²` over the planets with their own translations
    /// (docs/model.md §5a).
    pin_load_stiffness: Option<(usize, f64)>,
    /// The planets riding on their pins (no own translations) with their centre rows
    /// `[x, y]` on the carrier (their unbalance forces act through them).
    riding: Vec<(usize, [Row; 2])>,
}

impl InertialTerms {
    fn of(rows: &RowWriter<'_>, gs: &GearSet, n_dof: usize) -> InertialTerms {
        let bodies = rows.bodies;
        let (_, ring_i, carrier_i) = central_bodies(bodies);
        let (ex, ey) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let centre_rows: Vec<[Row; 2]> = (0..bodies.len())
            .map(|bi| [rows.centre(bi, ex), rows.centre(bi, ey)])
            .collect();
        let mut centrifugal = Vec::new();
        let mut pin_load = 0.0;
        if !gs.star {
            let mut per_dof = vec![0.0; n_dof];
            for (b, [rx, ry]) in bodies.iter().zip(&centre_rows) {
                if let BodyKind::Planet(_) = b.kind {
                    rx.scatter(b.mass_kg * b.centre_m[0], &mut per_dof);
                    ry.scatter(b.mass_kg * b.centre_m[1], &mut per_dof);
                    if b.dof_index[0].is_some() && b.dof_index[1].is_some() {
                        pin_load += b.mass_kg
                            * (b.centre_m[0] * b.centre_m[0] + b.centre_m[1] * b.centre_m[1]);
                    }
                }
            }
            centrifugal = (per_dof.iter().enumerate())
                .filter(|(_, f)| **f != 0.0)
                .map(|(i, &f)| (i, f))
                .collect();
        }
        let pin_load_stiffness = carrier_i
            .and_then(|ci| bodies[ci].dof_index[5])
            .filter(|_| pin_load != 0.0)
            .map(|ic| (ic, pin_load));
        let mut gyro = Vec::new();
        let mut frame_xy = Vec::new();
        let mut spin = Vec::new();
        for b in bodies {
            if let (Some(ix), Some(iy)) = (b.dof_index[3], b.dof_index[4]) {
                gyro.push((ix, iy, b.polar_inertia_kg_m2, b.absolute_speed_ratio));
            }
            if !gs.star
                && let (Some(ix), Some(iy)) = (b.dof_index[0], b.dof_index[1])
            {
                frame_xy.push((ix, iy));
            }
            spin.push((b.dof_index[5], b.frame_speed_ratio));
        }
        let (output_spin, output_sign) = if gs.star {
            // ring turns opposite to the sun: a resisting load is a positive torque
            (bodies[ring_i].dof_index[5], -gs.ratios.ring.signum())
        } else {
            let ci = carrier_i.expect("carrier");
            (bodies[ci].dof_index[5], -gs.ratios.carrier.signum())
        };
        InertialTerms {
            gyro,
            frame_xy,
            spin,
            output_spin,
            output_sign,
            centrifugal,
            pin_load_stiffness,
            riding: (bodies.iter().enumerate())
                .filter(|(_, b)| {
                    matches!(b.kind, BodyKind::Planet(_))
                        && (b.dof_index[0].is_none() || b.dof_index[1].is_none())
                })
                .map(|(bi, _)| (bi, centre_rows[bi]))
                .collect(),
        }
    }
}

/// The member-acceleration channels `(name, frame, state index)`: the ring's (the
/// housing-mounted member's) translations.
fn acceleration_channels(bodies: &[Body]) -> Vec<(String, String, usize)> {
    let (_, ring_i, _) = central_bodies(bodies);
    let mut channels = Vec::new();
    for (k, axis) in [(0usize, "x"), (1, "y"), (2, "z")] {
        if let Some(ix) = bodies[ring_i].dof_index[k] {
            channels.push((format!("ring_acc_{axis}"), "ring".to_string(), ix));
        }
    }
    channels
}

/// The meshes in evaluation groups `(first, pair)`: the two helix halves of a herringbone
/// mesh share their windows.
fn mesh_groups(segments: &[SegmentRow]) -> Vec<(usize, bool)> {
    let mut groups = Vec::new();
    let mut i = 0;
    while i < segments.len() {
        let pair = i + 1 < segments.len() && segments[i].start == segments[i + 1].start;
        groups.push((i, pair));
        i += 1 + pair as usize;
    }
    groups
}

/// The mesh mobilities `W_ij = r_i M⁻¹ r_jᵀ` (row-major, meshes × meshes) for a diagonal
/// inverse mass `inv_mass`.
fn mesh_mobility(meshes: &[MeshElement], inv_mass: &[f64]) -> Vec<f64> {
    let nm = meshes.len();
    let mut w = vec![0.0; nm * nm];
    for (i, mi) in meshes.iter().enumerate() {
        for (j, mj) in meshes.iter().enumerate() {
            let mut acc = 0.0;
            for (ci, &ki) in mi.row.coef[..mi.row.len].iter().zip(&mi.row.idx) {
                for (cj, &kj) in mj.row.coef[..mj.row.len].iter().zip(&mj.row.idx) {
                    if ki == kj {
                        acc += ci * cj * inv_mass[ki as usize];
                    }
                }
            }
            w[i * nm + j] = acc;
        }
    }
    w
}

impl Model {
    /// Checks a copy of `config` against every rule once ([`GearboxConfig::validated`]) and
    /// builds the model from it ([`Model::new`]).
    pub fn from_config(config: &GearboxConfig) -> Result<Model, ConfigError> {
        Model::new(&config.clone().validated()?)
    }

    /// Builds the model from a valid config. Fails only on what the rules cannot see
    /// without building: a transverse contact ratio below 1, a member without DOFs, or a
    /// flexible shaft that cannot be assembled.
    pub fn new(config: &ValidConfig) -> Result<Model, ConfigError> {
        let gs = GearSet::of(config)?;
        let mut bodies = build_bodies(config, &gs);
        let (mut dof_labels, mut mass) = assign_dofs(config, &mut bodies, gs.star)?;
        let n_dof = mass.len();
        // flexible shafts (crate::flex): extra coordinates after all bodies' DOFs
        let mut flex = crate::flex::FlexBlocks::build(config, &bodies, mass.len())?;
        if let Some(f) = &flex {
            for e in &f.extra {
                dof_labels.push(e.label.clone());
                mass.push(e.mass);
            }
        }
        let rows = RowWriter {
            bodies: &bodies,
            carrier: central_bodies(&bodies).2,
        };
        carry_planet_masses(&rows, &mut mass[..n_dof], &dof_labels)?;
        let meshes = build_meshes(config, &gs, &rows);
        let mesh_preload = if gs.star {
            Vec::new()
        } else {
            mesh_preload_stiffness(&meshes, &bodies, &gs.geo)
        };
        let (mut supports, mut support_rows) = build_supports(config, &rows);
        let max_order = meshes
            .iter()
            .map(|m| m.stiffness.max_order.max(m.transmission_error.max_order))
            .max()
            .unwrap_or(0)
            .min(MAX_HARMONICS);
        let mut inertial = InertialTerms::of(&rows, &gs, n_dof);
        let vibration_channels = acceleration_channels(&bodies);
        if let Some(f) = &flex {
            f.replace_supports(
                &bodies,
                &mut supports,
                &mut support_rows,
                &mut inertial.gyro,
            );
        }
        // the shaft bearings are evaluated inside the flexible blocks
        let matrix_rows = match flex.as_mut() {
            Some(f) => f.fold_supports(&support_rows),
            None => support_rows.clone(),
        };
        let n_state = mass.len();
        assert!(
            inertial
                .gyro
                .iter()
                .all(|&(ix, iy, _, _)| ix < n_state && iy < n_state),
            "gyroscopic DOFs inside the state"
        );
        let mut inv_mass: Vec<f64> = mass.iter().map(|m| 1.0 / m).collect();
        if let Some(f) = &flex {
            f.unit_inverse_mass(&mut inv_mass);
        }
        // every mesh couples two bodies, whose DOFs are contiguous: two windows hold it
        let mesh_segments: Vec<SegmentRow> = meshes
            .iter()
            .map(|m| {
                SegmentRow::new(&m.row, n_dof.max(SEGMENT_WIDTH)).ok_or_else(|| {
                    ConfigError::Invalid {
                        path: "bodies.planet.dofs".into(),
                        value: format!("mesh {}", m.name),
                        rule: "a mesh row must lie in two windows of the state (a planet \
                               without translations rides on the carrier, so its rows span \
                               three bodies): give the planets their translations"
                            .into(),
                    }
                })
            })
            .collect::<Result<_, _>>()?;
        let mesh_groups = mesh_groups(&mesh_segments);
        // the windows lie inside the (padded) body DOFs, which precede any flexible extras
        let mesh_window_end = mesh_segments.iter().map(SegmentRow::end).max().unwrap_or(0);
        assert!(mesh_window_end <= n_state.max(SEGMENT_WIDTH));
        let mesh_mobility = if flex.is_none() {
            mesh_mobility(&meshes, &inv_mass)
        } else {
            Vec::new()
        };
        let n_planets = config.gears.planet_angles_deg.len();
        let mesh_force_per_torque =
            mesh_force_per_torque(config.gears.arrangement, &gs.geo, meshes.len(), n_planets);
        Ok(Model {
            flex,
            config: config.clone(),
            geometry: gs.geo,
            ratios: gs.ratios,
            vibration_names: vibration_channels.iter().map(|c| c.0.clone()).collect(),
            vibration_frames: vibration_channels.iter().map(|c| c.1.clone()).collect(),
            vibration_channels,
            body_names: bodies.iter().map(|b| b.name.clone()).collect(),
            planet_names: (1..=n_planets).map(|i| format!("planet{i}")).collect(),
            mesh_names: meshes.iter().map(|m| m.name.clone()).collect(),
            support_names: supports.iter().map(|s| s.name.clone()).collect(),
            bodies,
            dof_labels,
            inv_mass,
            mass,
            mesh_series: MeshSeriesTable::new(&meshes, max_order),
            meshes,
            mesh_segments,
            mesh_groups,
            mesh_window_end,
            // all state DOFs (the rows not folded into flexible blocks)
            support_matrix: SupportMatrix::new(&matrix_rows, n_state),
            support_rows,
            supports,
            gyro: inertial.gyro,
            frame_xy: inertial.frame_xy,
            spin: inertial.spin,
            output_spin: inertial.output_spin,
            output_sign: inertial.output_sign,
            sun_drive: None,
            centrifugal: inertial.centrifugal,
            mesh_preload,
            mesh_force_per_torque,
            pin_load_stiffness: inertial.pin_load_stiffness,
            riding_centre_rows: inertial.riding,
            max_order,
            mesh_mobility,
        })
        .and_then(|mut model| {
            if config.operating.sun_drive == SunDrive::Torque {
                model.sun_drive = Some(model.torque_drive()?);
            }
            Ok(model)
        })
    }

    /// The drive of a torque-driven sun ([`TorqueDrive`]) from the rigid-body rotation `φ` of
    /// the free gear train, the one null vector of the mean stiffness matrix (refused when
    /// there is none or more than one): the drive torque `T` on the sun makes the generalized
    /// force on `φ` vanish, `φ_sun T + φ_out s_out T_load − α Σ_i φ_i m_i r_i = 0` (`s_out`
    /// the load's sign on the output spin, `r_i` the nominal acceleration ratio of spin DOF
    /// `i`), so the load cannot spin the train up or down and the nominal speed ramps are
    /// followed. The null vector's sun-to-output ratio is the Willis ratio (checked to 1e-9).
    fn torque_drive(&self) -> Result<TorqueDrive, ConfigError> {
        let refuse = |why: String| ConfigError::Invalid {
            path: "operating.sun_drive".into(),
            value: "torque".into(),
            rule: why,
        };
        let sun_i = central_bodies(&self.bodies).0;
        let sun_spin = self.bodies[sun_i].dof_index[5]
            .ok_or_else(|| refuse("needs the sun's rotation as a DOF".into()))?;
        let n = self.dof_count();
        let k = self.mean_stiffness_matrix();
        let s: Vec<f64> = self.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
        let a = DMatrix::from_fn(n, n, |i, j| k[(i, j)] * s[i] * s[j]);
        let eig = a.symmetric_eigen();
        let top = eig.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
        let zero: Vec<usize> = (0..n)
            .filter(|&i| eig.eigenvalues[i].abs() < 1e-9 * top)
            .collect();
        if zero.len() != 1 {
            return Err(refuse(format!(
                "a free sun must leave the gear train exactly one rigid-body rotation; this \
                 model has {} (hold the ring or the carrier, or give the output member its \
                 rotation)",
                zero.len()
            )));
        }
        let phi: Vec<f64> = (0..n)
            .map(|i| eig.eigenvectors[(i, zero[0])] * s[i])
            .collect();
        let phi_sun = phi[sun_spin];
        let largest = phi.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        if phi_sun.abs() < 1e-6 * largest {
            return Err(refuse(
                "the rigid-body rotation of this model does not turn the sun".into(),
            ));
        }
        let out = self.output_spin.map_or(0.0, |o| phi[o] / phi_sun);
        let willis = if self.ratios.carrier == 0.0 {
            self.ratios.ring
        } else {
            self.ratios.carrier
        };
        debug_assert!(
            self.output_spin.is_none() || (out - willis).abs() < 1e-9 * willis.abs(),
            "rigid-body ratio {out} vs Willis {willis}"
        );
        let per_accel = (self.spin.iter().enumerate())
            .filter_map(|(bi, &(ix, _))| ix.map(|ix| (bi, ix)))
            .map(|(bi, ix)| {
                phi[ix] / phi_sun * self.mass[ix] * self.bodies[bi].absolute_speed_ratio
            })
            .sum();
        // the frame's state-linear forces projected on φ (planetary): the difference of the
        // operating and the mean stiffness at a unit carrier speed and at a unit load
        let k0 = &k;
        let project = |dk: DMatrix<f64>, per: f64| -> Vec<f64> {
            (0..n)
                .map(|j| -(0..n).map(|i| phi[i] / phi_sun * dk[(i, j)]).sum::<f64>() / per)
                .collect()
        };
        let (frame, preload) = if self.ratios.carrier != 0.0 {
            let w1 = 1.0 / self.ratios.carrier;
            (
                project(self.operating_stiffness_matrix(0.0, w1) - k0, 1.0),
                project(self.operating_stiffness_matrix(1.0, 0.0) - k0, 1.0),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(TorqueDrive {
            sun_spin,
            per_load: -out * self.output_sign,
            per_accel,
            frame,
            preload,
        })
    }
}
