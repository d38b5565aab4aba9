use super::*;
use crate::Model;
use crate::model::{Healthy, MeshOutputs, NominalPoint};
use nalgebra::DVector;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model(fidelity: &str) -> Model {
    let mut c = GearboxConfig::embedded_default();
    c.set_path("model.fidelity", fidelity).unwrap();
    Model::from_config(&c).unwrap()
}

/// A random state of physical size: displacements ~1e-5 m, velocities ~1e-2 m/s, forces
/// ~1e3 N (rotations, rates and moments alike).
fn random_state(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = |s: f64| -> Vec<f64> { (0..n).map(|_| s * rng.random_range(-1.0..1.0)).collect() };
    (r(1e-5), r(1e-2), r(1e3))
}

/// Largest `|a − b|` relative to the largest `|b|` over each block's coordinates of one
/// DOF type (translations and rotations apart).
fn block_error(f: &FlexBlocks, a: &[f64], b: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for blk in &f.blocks {
        let ix: Vec<usize> = blk.idx.iter().map(|&i| i as usize).collect();
        let scale = ix.iter().map(|&i| b[i].abs()).fold(0.0, f64::max);
        for &i in &ix {
            worst = worst.max((a[i] - b[i]).abs() / scale);
        }
    }
    worst
}

#[test]
fn lane_groups_equal_the_blockwise_evaluation() {
    // the SIMD lane groups against the scalar block-by-block formulation (sparse rows,
    // triangular solves, the folded bearings as separate support rows): the same
    // arithmetic up to the grouping of the sums, so round-off only
    for fid in ["flexible_reduced", "flexible_full"] {
        let m = model(fid);
        let f = m.flex().unwrap();
        assert!(!f.folded.is_empty(), "{fid}: the bearings are folded");
        for seed in 0..3 {
            let (q, v, acc) = random_state(m.dof_count(), seed);
            let (mut a1, mut a2) = (acc.clone(), acc.clone());
            f.apply(942.48, 12.5, &q, &v, &mut a1);
            f.apply_blockwise(942.48, 12.5, &q, &v, &mut a2);
            let e = block_error(f, &a1, &a2);
            eprintln!("{fid} seed {seed}: lane groups vs blockwise {e:e}");
            assert!(e < 1e-12, "{fid} seed {seed}: {e:e}");
            // coordinates outside the blocks are untouched
            let inside: Vec<bool> = (0..q.len())
                .map(|i| f.blocks.iter().any(|b| b.idx.contains(&(i as u32))))
                .collect();
            for i in 0..q.len() {
                if !inside[i] {
                    assert_eq!(a1[i], acc[i]);
                }
            }
        }
    }
}

#[test]
fn block_evaluation_equals_the_dense_element_form() {
    // each block: a = M⁻¹ (f − (K + K_b) q − (C + C_b + Ω G) q̇) − θ̈_nominal on the
    // shaft's torsion coordinates, with dense matrices and an LU solve (nalgebra)
    for fid in ["flexible_reduced", "flexible_full"] {
        let m = model(fid);
        let f = m.flex().unwrap();
        let (w, al) = (942.48, 12.5);
        let (q, v, acc) = random_state(m.dof_count(), 11);
        let mut a = acc.clone();
        f.apply(w, al, &q, &v, &mut a);
        let mut reference = acc.clone();
        for b in &f.blocks {
            let pick =
                |x: &[f64]| DVector::from_iterator(b.n, b.idx.iter().map(|&i| x[i as usize]));
            let (qb, vb, fb) = (pick(&q), pick(&v), pick(&acc));
            let k = &b.stiffness + &b.support_stiffness;
            let d = &b.damping + &b.support_damping + &b.gyroscopic * (b.speed_ratio * w);
            let rhs = fb - k * qb - d * vb;
            let ab = b.mass.clone().lu().solve(&rhs).unwrap();
            for (c, &i) in b.idx.iter().enumerate() {
                reference[i as usize] = ab[c];
            }
            for &i in &b.spin_idx {
                reference[i as usize] -= b.speed_ratio * al;
            }
        }
        let e = block_error(f, &a, &reference);
        eprintln!("{fid}: lane groups vs dense element form {e:e}");
        assert!(e < 1e-10, "{fid}: {e:e}");
    }
}

#[test]
fn model_accelerations_equal_the_assembled_equations_of_motion() {
    // the engine's right-hand side with the bearings folded into the blocks against
    // M q̈ = f_ext + f_mesh − Σ_supports (k r rᵀ q + c r rᵀ q̇) − Σ_blocks (K q + (C + Ω G) q̇)
    // assembled densely (full mass matrix, LU solve): no support counted twice or lost.
    // Also an unreduced ring of 12 elements (78 coordinates > LANE_CAP): that block is
    // evaluated on its own and its bearings stay in the support matrix.
    let reduced = model("flexible_reduced");
    let mut c = GearboxConfig::embedded_default();
    c.set_path("model.fidelity", "flexible_full").unwrap();
    c.set_path("model.shafts.ring.segments.0.subdivisions", "12")
        .unwrap();
    let fine = Model::from_config(&c).unwrap();
    let fb = fine.flex().unwrap();
    assert_eq!(fb.single.len(), 1, "the fine ring is evaluated on its own");
    assert!(fb.blocks[fb.single[0]].n > LANE_CAP);
    for m in [reduced, fine] {
        check_against_assembled(&m);
    }
}

fn check_against_assembled(m: &Model) {
    let f = m.flex().unwrap();
    let n = m.dof_count();
    let w = 942.48;
    let mut exc = m.new_excitation();
    let at = NominalPoint {
        time_s: 0.0,
        sun_speed_rad_s: w,
        sun_accel_rad_s2: 0.0,
        load_torque_n_m: 9840.0,
        mesh_angle_rad: 0.3,
    };
    m.excitation_into(&mut exc, &at, &vec![0.0; m.bodies().len()], &Healthy);
    // the static equilibrium at rated load (meshes in contact) plus a random disturbance
    let q0 = m.static_equilibrium(9840.0, w).unwrap();
    let (mut q, mut v, _) = random_state(n, 5);
    for (x, x0) in q.iter_mut().zip(q0.iter()) {
        *x = x0 + 1e-3 * *x;
    }
    for x in v.iter_mut() {
        *x *= 1e-2;
    }
    let mut out = MeshOutputs::new(m.meshes().len());
    let mut acc = vec![0.0; n];
    m.accelerations(&exc, &q, &v, &mut acc, &mut out);
    let mut fv = DVector::from_column_slice(&exc.dof_force);
    let mut mesh = vec![0.0; n];
    let mut out2 = MeshOutputs::new(m.meshes().len());
    m.add_mesh_forces(&exc, &q, &v, &mut mesh, &mut out2);
    fv += DVector::from_column_slice(&mesh);
    for s in m.support_rows() {
        let r = &s.row;
        let (mut dq, mut dv) = (0.0, 0.0);
        for a in 0..r.len {
            dq += r.coef[a] * q[r.idx[a] as usize];
            dv += r.coef[a] * v[r.idx[a] as usize];
        }
        for a in 0..r.len {
            fv[r.idx[a] as usize] -= r.coef[a] * (s.stiffness * dq + s.damping * dv);
        }
    }
    for b in &f.blocks {
        let d = &b.damping + &b.gyroscopic * (b.speed_ratio * w);
        for (i, &a) in b.idx.iter().enumerate() {
            for (j, &c) in b.idx.iter().enumerate() {
                fv[a as usize] -= b.stiffness[(i, j)] * q[c as usize] + d[(i, j)] * v[c as usize];
            }
        }
    }
    let reference = m.mass_matrix().lu().solve(&fv).unwrap();
    let e = block_error(f, &acc, reference.as_slice());
    eprintln!("engine vs assembled equations of motion: {e:e}");
    assert!(e < 1e-10, "{e:e}");
    assert!(
        (0..n).all(|i| f.blocks.iter().any(|b| b.idx.contains(&(i as u32)))),
        "every DOF is in a block (star arrangement, all members flexible)"
    );
    assert!(out.force_n.iter().any(|&x| x > 0.0), "meshes in contact");
}
