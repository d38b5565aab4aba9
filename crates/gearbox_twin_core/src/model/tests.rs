//! Unit tests of the assembled model.

use super::*;

/// The element form of docs/model.md §7 evaluated row by row (the definition):
/// `M a = f(t) − Σ_s (k r rᵀ q + c r rᵀ v) − Σ_m F_m r_m + gyroscopic`, plus in the
/// planetary arrangement the carrier-frame terms of docs/model.md (Coriolis
/// `2 m Ω_c (v_y, −v_x)`, centripetal `m Ω_c² (x, y)` and the centrifugal force of the
/// planets' nominal positions `m Ω_c² c`).
fn element_form(model: &Model, exc: &Excitation, q: &[f64], v: &[f64]) -> Vec<f64> {
    let mut f = exc.dof_force.clone();
    for s in model.support_rows() {
        s.row.scatter(
            -(s.stiffness * s.row.dot(q) + s.damping * s.row.dot(v)),
            &mut f,
        );
    }
    for (i, m) in model.meshes().iter().enumerate() {
        let delta = m.row.dot(q) + exc.mesh_transmission_error_m[i];
        let (g, st) = backlash(delta, exc.mesh_backlash_m[i]);
        let raw = exc.mesh_stiffness_n_m[i] * g + m.damping_n_s_m * m.row.dot(v);
        let force = match st {
            ContactState::Separated => 0.0,
            ContactState::Drive => raw.max(0.0),
            ContactState::Back => raw.min(0.0),
        };
        m.row.scatter(-force, &mut f);
    }
    for &(ix, iy, ip, ratio) in &model.gyro {
        let h = ip * ratio * exc.sun_speed_rad_s;
        f[ix] -= h * v[iy];
        f[iy] += h * v[ix];
    }
    let wc = model.ratios().carrier * exc.sun_speed_rad_s;
    if model.config().gears.arrangement == Arrangement::Planetary {
        for b in model.bodies() {
            if let (Some(ix), Some(iy)) = (b.dof_index[0], b.dof_index[1]) {
                let m = b.mass_kg;
                f[ix] += m * (2.0 * wc * v[iy] + wc * wc * q[ix]);
                f[iy] += m * (-2.0 * wc * v[ix] + wc * wc * q[iy]);
                if let BodyKind::Planet(_) = b.kind {
                    f[ix] += m * wc * wc * b.centre_m[0];
                    f[iy] += m * wc * wc * b.centre_m[1];
                }
            }
        }
        // docs/model.md §5a in closed form: the steady centrifugal pin loads turning with the
        // carrier, −Ω_c² Σ m_p |C_n|² θ_c, and the mesh forces' geometric stiffness, that of a
        // strut of length a sin α_t along the line of action, F̄ (∓ cos β_b / (a sin α_t)) p pᵀ
        // on w = u_p − u_c with p ⊥ the line (compressed for the sun, stretched for the ring)
        let bodies = model.bodies();
        let carrier = bodies.iter().find(|b| b.kind == BodyKind::Carrier).unwrap();
        let own_xy = |b: &Body| b.dof_index[0].is_some() && b.dof_index[1].is_some();
        if let Some(ic) = carrier.dof_index[5] {
            let k: f64 = (bodies.iter())
                .filter(|b| matches!(b.kind, BodyKind::Planet(_)) && own_xy(b))
                .map(|b| b.mass_kg * (b.centre_m[0].powi(2) + b.centre_m[1].powi(2)))
                .sum();
            f[ic] -= wc * wc * k * q[ic];
        }
        let g = model.geometry();
        let (alpha, cb, a) = (
            g.transverse_pressure_angle_rad,
            g.base_helix_angle_rad.cos(),
            g.centre_distance_m,
        );
        let f_bar = model.ideal_mesh_force_n(exc.load_torque_n_m);
        let xy = |b: &Body| [0, 1].map(|k| b.dof_index[k].map_or(0.0, |i| q[i]));
        for m in model.meshes() {
            let planet = &bodies[1 + m.planet];
            if !own_xy(planet) {
                continue;
            }
            let central = (bodies.iter())
                .find(|b| {
                    b.kind
                        == match m.kind {
                            MeshKind::SunPlanet => BodyKind::Sun,
                            MeshKind::RingPlanet => BodyKind::Ring,
                        }
                })
                .unwrap();
            let psi = planet.centre_m[1].atan2(planet.centre_m[0]);
            let (er, et) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
            let (side, sign) = match m.kind {
                MeshKind::SunPlanet => (-1.0, -1.0),
                MeshKind::RingPlanet => (1.0, 1.0),
            };
            let p = [0, 1].map(|k| alpha.cos() * er[k] + side * alpha.sin() * et[k]);
            let (up, uc) = (xy(planet), xy(central));
            let pw = p[0] * (up[0] - uc[0]) + p[1] * (up[1] - uc[1]);
            let coef = sign * cb / (a * alpha.sin());
            for (k, pk) in p.iter().enumerate() {
                let fk = -f_bar * coef * pw * pk;
                if let Some(i) = planet.dof_index[k] {
                    f[i] += fk;
                }
                if let Some(i) = central.dof_index[k] {
                    f[i] -= fk;
                }
            }
        }
    }
    f.iter()
        .zip(model.mass_diagonal())
        .map(|(f, m)| f / m)
        .collect()
}

/// The excitation of `model` at rated load and 9000 rpm, at a mesh angle of 1.1 rad and body
/// angles `0.3 i`.
fn rated_excitation(model: &Model) -> Excitation {
    let angles: Vec<f64> = (0..model.bodies().len()).map(|i| 0.3 * i as f64).collect();
    rated_excitation_at(model, &angles)
}

/// [`rated_excitation`] with the body angles `angles`.
fn rated_excitation_at(model: &Model, angles: &[f64]) -> Excitation {
    let mut exc = model.new_excitation();
    let at = NominalPoint {
        time_s: 0.01,
        sun_speed_rad_s: 942.0,
        sun_accel_rad_s2: 0.0,
        load_torque_n_m: 9840.0,
        mesh_angle_rad: 1.1,
    };
    model.excitation_into(&mut exc, &at, angles, &Healthy);
    exc
}

fn check(cfg: &GearboxConfig) {
    let model = Model::from_config(cfg).unwrap();
    let n = model.dof_count();
    let exc = rated_excitation(&model);
    // a state with every mesh state present: static deflection plus a perturbation
    let q0 = model.static_equilibrium(9840.0, 942.0).unwrap();
    for (scale, seed) in [(0.0, 1.0), (3e-5, 2.0), (3e-4, 3.0)] {
        let q: Vec<f64> = (0..n)
            .map(|i| q0[i] + scale * (seed * i as f64 * 0.77).sin())
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|i| 1e-2 * (seed * i as f64 * 1.3).cos())
            .collect();
        let mut acc = vec![0.0; n];
        let mut out = MeshOutputs::new(model.meshes().len());
        model.accelerations(&exc, &q, &v, &mut acc, &mut out);
        let want = element_form(&model, &exc, &q, &v);
        // held on their natural branches, the meshes give the natural equations bit for
        // bit; every branch held on "no force" gives the equations without meshes, and
        // the switching functions agree in sign with the natural branch
        let natural: Vec<u8> = out.force_n.iter().map(|f| mesh_branch(*f)).collect();
        let mut held = vec![0.0; n];
        let mut out2 = MeshOutputs::new(model.meshes().len());
        model.accelerations_frozen(&exc, &q, &v, &mut held, &mut out2, &natural);
        assert_eq!(acc, held);
        assert_eq!(out.force_n, out2.force_n);
        for (i, &b) in natural.iter().enumerate() {
            let (g, nat) = model.mesh_switching(i, &exc, &q, &v, b);
            assert!(
                g >= 0.0 && nat == b,
                "mesh {i}: branch {b}, g {g}, natural {nat}"
            );
            // the one-mesh evaluation (exc was built at mesh angle 1.1) is the same
            let mut basis = HarmonicBasis::new(0.0, 0);
            let one = model.mesh_switching_at_angle(i, 1.1, &mut basis, &q, &v, b);
            assert_eq!(one, (g, nat), "mesh {i}");
        }
        let off = vec![MESH_BRANCH_OFF; model.meshes().len()];
        model.accelerations_frozen(&exc, &q, &v, &mut held, &mut out2, &off);
        let mut free = exc.clone();
        free.mesh_backlash_m.fill(1.0);
        let mut without = vec![0.0; n];
        model.accelerations(&free, &q, &v, &mut without, &mut out2);
        assert_eq!(without, held);
        let scale_a = want.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        for i in 0..n {
            assert!(
                (acc[i] - want[i]).abs() <= 1e-11 * scale_a,
                "{}: {} vs {}",
                model.dof_labels()[i],
                acc[i],
                want[i]
            );
        }
    }
}

/// The support product (diagonals plus symmetric off-diagonal pairs) equals the dense
/// `K q + C v` of the support rows assembled entry by entry (`K = Σ k r rᵀ`, the
/// definition in docs/model.md §7) to 1e-12 of the product's magnitude, in the star
/// default (every support on one body) and in the planetary arrangement, where each
/// planet bearing couples a planet to the carrier (off-diagonal blocks between bodies).
#[test]
fn support_product_equals_the_dense_assembled_matrices() {
    let star = GearboxConfig::embedded_default();
    let mut planetary = star.clone();
    planetary.gears.arrangement = Arrangement::Planetary;
    for (cfg, couples) in [(&star, false), (&planetary, true)] {
        let model = Model::from_config(cfg).unwrap();
        assert!(model.flex.is_none());
        let n = model.dof_count();
        let sm = &model.support_matrix;
        assert_eq!(sm.dim(), n);
        // the dense matrices from the rows, and whether some row spans two bodies
        let mut k = DMatrix::<f64>::zeros(n, n);
        let mut c = DMatrix::<f64>::zeros(n, n);
        let body_of = |i: usize| {
            model
                .bodies()
                .iter()
                .position(|b| b.dof_index.contains(&Some(i)))
                .unwrap()
        };
        let mut two_bodies = false;
        for r in model.support_rows() {
            let row = &r.row;
            for a in 0..row.len {
                let i = row.idx[a] as usize;
                two_bodies |= body_of(i) != body_of(row.idx[0] as usize);
                for b in 0..row.len {
                    let j = row.idx[b] as usize;
                    k[(i, j)] += r.stiffness * row.coef[a] * row.coef[b];
                    c[(i, j)] += r.damping * row.coef[a] * row.coef[b];
                }
            }
        }
        assert_eq!(two_bodies, couples, "{:?}", cfg.gears.arrangement);
        let (kd, cd) = sm.dense();
        let scale_k = k.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let scale_c = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((&kd - &k).amax() <= 1e-14 * scale_k);
        assert!((&cd - &c).amax() <= 1e-14 * scale_c);
        for seed in [1.0, 2.0, 3.0] {
            let q = DVector::from_fn(n, |i, _| 1e-5 * (seed * i as f64 * 0.77).sin());
            let v = DVector::from_fn(n, |i, _| 1e-2 * (seed * i as f64 * 1.3).cos());
            let want = &k * &q + &c * &v;
            let mag = k.abs() * q.abs() + c.abs() * v.abs();
            let mut f = vec![0.0; n];
            sm.apply_negative_from(&vec![0.0; n], q.as_slice(), v.as_slice(), &mut f);
            for i in 0..n {
                assert!(
                    (-f[i] - want[i]).abs() <= 1e-12 * mag.max(),
                    "{}: {} vs {}",
                    model.dof_labels()[i],
                    -f[i],
                    want[i]
                );
            }
        }
    }
}

/// The assembled support matrix and the windowed mesh rows reproduce the element-by-element
/// equations of motion to round-off, for the 42-DOF default, its planetary variant (planet
/// bearings coupling planets and carrier; the pin loads' and the meshes' geometric stiffness
/// in closed form), the planetary torsional set (planets riding on the carrier) and for a
/// 3-DOF model (one planet, torsional) whose state is shorter than a window.
#[test]
fn assembled_equations_equal_the_element_form() {
    let base = GearboxConfig::embedded_default();
    check(&base);
    let mut planetary = base.clone();
    planetary.gears.arrangement = Arrangement::Planetary;
    check(&planetary);
    let mut riding = planetary.clone();
    riding.set_path("bodies.dof_set", "torsional").unwrap();
    check(&riding);
    let mut c = base.clone();
    c.set_path("bodies.dof_set", "torsional").unwrap();
    check(&c);
    c.gears.planet_angles_deg = vec![0.0];
    c.unbalance.planets.truncate(1);
    assert_eq!(Model::from_config(&c).unwrap().dof_count(), 3);
    check(&c);
}

/// The linear part of the held equations ([`Model::linear_accelerations`], the Jacobian
/// product of the local correction's rest response) equals the difference of two held
/// right-hand sides `a(q + x, v + y) − a(q, v)` (the held equations are affine in the state,
/// docs/solver.md), with some meshes held in drive contact, some on the back flank and some
/// free, in the star default and in the planetary arrangement (carrier-frame terms), at
/// speed: to 1e-9 of the difference's magnitude (the two evaluations share terms of 1e4
/// times its size, whose round-off it inherits).
#[test]
fn linear_part_equals_the_difference_of_two_held_right_hand_sides() {
    let star = GearboxConfig::embedded_default();
    let mut planetary = star.clone();
    planetary.gears.arrangement = Arrangement::Planetary;
    for cfg in [&star, &planetary] {
        let model = Model::from_config(cfg).unwrap();
        let n = model.dof_count();
        let nm = model.meshes().len();
        let exc = rated_excitation(&model);
        let q0 = model.static_equilibrium(9840.0, 942.0).unwrap();
        let frozen: Vec<u8> = (0..nm)
            .map(|i| [MESH_BRANCH_DRIVE, MESH_BRANCH_BACK, MESH_BRANCH_OFF][i % 3])
            .collect();
        let q: Vec<f64> = (0..n)
            .map(|i| q0[i] + 1e-5 * (i as f64 * 0.7).sin())
            .collect();
        let v: Vec<f64> = (0..n).map(|i| 1e-2 * (i as f64 * 1.3).cos()).collect();
        let x: Vec<f64> = (0..n).map(|i| 3e-8 * (i as f64 * 2.1).cos()).collect();
        let y: Vec<f64> = (0..n).map(|i| 4e-5 * (i as f64 * 0.4).sin()).collect();
        let (qx, vy): (Vec<f64>, Vec<f64>) = (0..n).map(|i| (q[i] + x[i], v[i] + y[i])).unzip();
        let mut out = MeshOutputs::new(nm);
        let (mut a0, mut a1, mut lin) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        model.accelerations_frozen(&exc, &q, &v, &mut a0, &mut out, &frozen);
        model.accelerations_frozen(&exc, &qx, &vy, &mut a1, &mut out, &frozen);
        model.linear_accelerations(&exc, &x, &y, &mut lin, &frozen, &vec![0.0; n]);
        let scale = lin.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        assert!(scale > 0.0);
        for i in 0..n {
            let diff = a1[i] - a0[i];
            assert!(
                (diff - lin[i]).abs() <= 1e-9 * scale,
                "{:?} {}: {} vs {}",
                cfg.gears.arrangement,
                model.dof_labels()[i],
                diff,
                lin[i]
            );
        }
    }
}

/// The transverse gap of a mesh as a function of the planet centre's displacement
/// `w = (w_x, w_y)` relative to the central member's centre, the gears held in rotation:
/// the exact involute kinematics, `−cos β_b r_Σ [φ + inv α' − inv α]` for the sun mesh
/// (`r_Σ = r_b,s + r_b,p`) and `−cos β_b r_Δ [φ − (inv α' − inv α)]` for the ring mesh
/// (`r_Δ = r_b,r − r_b,p`), with `φ` the turn of the centre line and `cos α' = r_Σ / D`
/// (`r_Δ / D`) the operating pressure angle at the centre distance `D` (docs/model.md §5a).
/// Its gradient at `w = 0` is the mesh row's planet translation part.
fn exact_transverse_gap(kind: MeshKind, geo: &GearSetGeometry, er: [f64; 3], w: [f64; 2]) -> f64 {
    let a = geo.centre_distance_m;
    let et = [-er[1], er[0]];
    let (px, py) = (a * er[0] + w[0], a * er[1] + w[1]);
    let d = px.hypot(py);
    let phi = (px * et[0] + py * et[1]).atan2(px * er[0] + py * er[1]);
    let inv = |x: f64| x.tan() - x;
    let cb = geo.base_helix_angle_rad.cos();
    let (rp, sign) = match kind {
        MeshKind::SunPlanet => (geo.base_radius_sun_m + geo.base_radius_planet_m, 1.0),
        MeshKind::RingPlanet => (geo.base_radius_ring_m - geo.base_radius_planet_m, -1.0),
    };
    let involute = inv((rp / d).acos()) - inv((rp / a).acos());
    -cb * rp * (phi + sign * involute)
}

/// The mesh forces' geometric stiffness (docs/model.md §5a) is the Hessian of the exact
/// involute gap (the standard involute relations, e.g. Litvin & Fuentes 2004, Gear Geometry and Applied
/// Theory, 2nd ed.: the operating
/// pressure angle `cos α' = r_b,Σ / D` at centre distance `D`, and the turn `φ` of the centre
/// line): central differences of [`exact_transverse_gap`] reproduce the closed form
/// [`build::mesh_gap_rank_one`] (a strut of length `a sin α_t` along the line of action) to
/// 1e-6, and its gradient is the mesh row's planet-translation part, for the sun and the
/// ring mesh of every planet.
#[test]
fn the_mesh_geometric_stiffness_is_the_hessian_of_the_exact_involute_gap() {
    let mut c = GearboxConfig::embedded_default();
    c.gears.arrangement = Arrangement::Planetary;
    let model = Model::from_config(&c).unwrap();
    let geo = model.geometry();
    let h = 1e-4 * geo.centre_distance_m;
    for m in model.meshes() {
        let centre = model.bodies()[1 + m.planet].centre_m;
        let r = centre[0].hypot(centre[1]);
        let er = [centre[0] / r, centre[1] / r, 0.0];
        let gap = |wx: f64, wy: f64| exact_transverse_gap(m.kind, geo, er, [wx, wy]);
        let g0 = gap(0.0, 0.0);
        let grad = [
            (gap(h, 0.0) - gap(-h, 0.0)) / (2.0 * h),
            (gap(0.0, h) - gap(0.0, -h)) / (2.0 * h),
        ];
        for k in 0..2 {
            assert!(
                (grad[k] + m.normal[k]).abs() < 1e-7,
                "{}: {grad:?} vs −{:?}",
                m.name,
                m.normal
            );
        }
        let numeric = [
            [
                (gap(h, 0.0) - 2.0 * g0 + gap(-h, 0.0)) / (h * h),
                (gap(h, h) - gap(h, -h) - gap(-h, h) + gap(-h, -h)) / (4.0 * h * h),
            ],
            [
                (gap(h, h) - gap(h, -h) - gap(-h, h) + gap(-h, -h)) / (4.0 * h * h),
                (gap(0.0, h) - 2.0 * g0 + gap(0.0, -h)) / (h * h),
            ],
        ];
        let (p, c) = build::mesh_gap_rank_one(m.kind, geo, [er[0], er[1]]);
        let closed = [
            [c * p[0] * p[0], c * p[0] * p[1]],
            [c * p[1] * p[0], c * p[1] * p[1]],
        ];
        let scale = closed.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
        for (a, b) in numeric.iter().flatten().zip(closed.iter().flatten()) {
            assert!(
                (a - b).abs() < 1e-6 * scale,
                "{}: {numeric:?} vs {closed:?}",
                m.name
            );
        }
    }
}

/// The mesh damping acts on the bodies' relative velocity along the line of action only,
/// `F = k (δ − b) + c r·q̇` with `δ = r·q + e(t)`, as the paper's Eq. 20 writes it
/// (`(C_s + C_m) Ẋ`: a matrix on the velocities; the transmission error enters only through
/// the gap function, Eq. 16; docs/model.md §3). A damper on `δ̇` including `ė` would add
/// `c ė` to every mesh in contact, and the equality below would fail.
#[test]
fn mesh_damping_acts_on_the_bodies_relative_velocity_only() {
    let model = Model::from_config(&GearboxConfig::embedded_default()).unwrap();
    let (n, nm) = (model.dof_count(), model.meshes().len());
    let exc = rated_excitation(&model);
    assert!(
        exc.mesh_transmission_error_m.iter().any(|e| e.abs() > 1e-7),
        "a transmission error in force"
    );
    let q = model.static_equilibrium(9840.0, 942.0).unwrap();
    let v: Vec<f64> = (0..n).map(|i| 1e-3 * (i as f64 * 1.3).cos()).collect();
    let mut out = MeshOutputs::new(nm);
    let mut a = vec![0.0; n];
    model.accelerations(&exc, q.as_slice(), &v, &mut a, &mut out);
    let (mut checked, mut moving) = (0, 0);
    for i in 0..nm {
        let row = &model.meshes()[i].row;
        let delta = row.dot(q.as_slice()) + exc.mesh_transmission_error_m[i];
        assert!((out.deflection_m[i] - delta).abs() <= 1e-12 * delta.abs().max(1e-9));
        let (k, b, c) = (
            exc.mesh_stiffness_n_m[i],
            exc.mesh_backlash_m[i],
            model.meshes()[i].damping_n_s_m,
        );
        let damping = c * row.dot(&v);
        moving += (damping.abs() > 1.0) as usize;
        let expected = k * (delta - b) + damping;
        assert!(out.force_n[i] > 0.0, "mesh {i} in contact at rated load");
        assert!(
            (out.force_n[i] - expected).abs() <= 1e-9 * expected.abs(),
            "mesh {i}: {} against k(δ − b) + c r·q̇ = {expected}",
            out.force_n[i]
        );
        checked += 1;
    }
    assert_eq!(checked, nm);
    assert!(
        moving >= nm / 2,
        "the velocities move the meshes: {moving} of {nm}"
    );
}

/// The unbalance phase reference (issue 15; docs/model.md §5): with equal planet unbalances
/// at equal phases and every body at the same nominal angle, `housing` gives five equal
/// forces in the housing frame (the planets are pushed together), `planet_position` gives
/// each the `housing` force turned by its planet's position angle ψ_n, so that for the five
/// equally spaced planets they add up to zero.
#[test]
fn unbalance_phases_follow_their_reference() {
    use crate::config::UnbalancePhaseReference;
    let mut cfg = GearboxConfig::embedded_default();
    cfg.set_path("unbalance.sun.multiple_of_permissible", "0")
        .unwrap();
    cfg.set_path("unbalance.ring.multiple_of_permissible", "0")
        .unwrap();
    for i in 0..cfg.unbalance.planets.len() {
        cfg.set_path(&format!("unbalance.planets.{i}.phase_deg"), "30")
            .unwrap();
    }
    let planet_forces = |reference: UnbalancePhaseReference| -> Vec<[f64; 2]> {
        let mut c = cfg.clone();
        c.unbalance.phase_reference = reference;
        let model = Model::from_config(&c).unwrap();
        let exc = rated_excitation_at(&model, &vec![0.7; model.bodies().len()]);
        (0..model.bodies().len())
            .filter(|&b| matches!(model.bodies()[b].kind, BodyKind::Planet(_)))
            .map(|b| exc.unbalance_force_n[b])
            .collect()
    };
    let housing = planet_forces(UnbalancePhaseReference::Housing);
    let relative = planet_forces(UnbalancePhaseReference::PlanetPosition);
    let unit = housing[0][0].hypot(housing[0][1]);
    assert!(unit > 1.0, "the planets are unbalanced: {unit} N");
    let sum = |f: &[[f64; 2]]| {
        let (x, y) = f.iter().fold((0.0, 0.0), |(x, y), g| (x + g[0], y + g[1]));
        x.hypot(y)
    };
    assert!(
        (sum(&housing) - 5.0 * unit).abs() < 1e-9 * unit,
        "housing: all together"
    );
    assert!(
        sum(&relative) < 1e-9 * unit,
        "planet_position: a balanced set"
    );
    for (n, psi) in cfg.gears.planet_angles_deg.iter().enumerate() {
        let (s, c) = psi.to_radians().sin_cos();
        let [x, y] = housing[n];
        let turned = [c * x - s * y, s * x + c * y];
        for k in 0..2 {
            assert!(
                (relative[n][k] - turned[k]).abs() < 1e-9 * unit,
                "planet {n}: {:?} against the housing force turned by ψ: {turned:?}",
                relative[n]
            );
        }
    }
}
