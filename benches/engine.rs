//! Engine benchmarks, one per stage: mesh-force evaluation (the mesh part of the right-hand
//! side), the right-hand side, one sample step
//! (RK4 at the default substeps) and one simulated second of the default 42-DOF model; the
//! right-hand side and one sample step of the reduced flexible default model
//! (`model.fidelity: flexible_reduced`, 134 DOFs), and its flexible blocks alone (lane groups
//! against the block-by-block evaluation).
//! Run: `cargo bench --no-default-features --bench engine`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use gearbox_twin::model::{Excitation, Healthy, MeshOutputs, NominalPoint};
use gearbox_twin::simulation::NullSink;
use gearbox_twin::{GearboxConfig, Model, Simulation};

/// The model of `cfg`, its simulation settled for 512 samples, that state `(q, v)` and the
/// excitation the simulation builds at 9000 rpm and rated load (through the same public entry
/// point).
fn settled(cfg: &GearboxConfig) -> (Model, Simulation, Vec<f64>, Vec<f64>, Excitation) {
    let model = Model::from_config(cfg).expect("model");
    let mut sim = Simulation::new(model.clone());
    sim.advance(512, &mut NullSink).expect("settles");
    let q = sim.view().displacement.to_vec();
    let v = sim.view().velocity.to_vec();
    let mut exc = model.new_excitation();
    let at = NominalPoint {
        time_s: 0.0,
        sun_speed_rad_s: 942.48,
        sun_accel_rad_s2: 0.0,
        load_torque_n_m: 9840.0,
        mesh_angle_rad: 0.3,
    };
    model.excitation_into(&mut exc, &at, &vec![0.0; model.bodies().len()], &Healthy);
    (model, sim, q, v, exc)
}

fn benches(c: &mut Criterion) {
    let cfg = GearboxConfig::embedded_default();
    let (model, mut sim, q, v, exc) = settled(&cfg);

    let mut acc = vec![0.0; model.dof_count()];
    let mut out = MeshOutputs::new(model.meshes().len());
    c.bench_function("mesh_forces_20_meshes", |b| {
        b.iter(|| {
            model.add_mesh_forces(&exc, black_box(&q), black_box(&v), &mut acc, &mut out);
            black_box(acc[0])
        })
    });
    c.bench_function("rhs_42_dof", |b| {
        b.iter(|| {
            model.accelerations(&exc, black_box(&q), black_box(&v), &mut acc, &mut out);
            black_box(acc[0])
        })
    });
    c.bench_function("one_sample_step", |b| {
        b.iter(|| sim.advance(1, &mut NullSink).expect("finite"))
    });
    flexible(c);
    let mut g = c.benchmark_group("simulated_second");
    g.sample_size(10);
    g.bench_function("one_simulated_second_51200_samples", |b| {
        b.iter(|| sim.advance(51_200, &mut NullSink).expect("finite"))
    });
    g.finish();
}

/// The reduced flexible default model (issue 7): right-hand side, the shaft blocks alone
/// (lane groups and the block-by-block formulation) and one sample step.
fn flexible(c: &mut Criterion) {
    let mut cfg = GearboxConfig::embedded_default();
    cfg.set_path("model.fidelity", "flexible_reduced")
        .expect("flexible_reduced");
    let (model, mut sim, q, v, exc) = settled(&cfg);
    let n = model.dof_count();
    let mut acc = vec![0.0; n];
    let mut out = MeshOutputs::new(model.meshes().len());
    c.bench_function("rhs_flexible_reduced_134_dof", |b| {
        b.iter(|| {
            model.accelerations(&exc, black_box(&q), black_box(&v), &mut acc, &mut out);
            black_box(acc[0])
        })
    });
    let flex = model.flex().expect("flexible blocks");
    let f0 = vec![1.0; n];
    c.bench_function("flex_blocks_lane_groups", |b| {
        b.iter(|| {
            acc.copy_from_slice(&f0);
            flex.apply(942.48, 0.0, black_box(&q), black_box(&v), &mut acc);
            black_box(acc[0])
        })
    });
    c.bench_function("flex_blocks_blockwise", |b| {
        b.iter(|| {
            acc.copy_from_slice(&f0);
            flex.apply_blockwise(942.48, 0.0, black_box(&q), black_box(&v), &mut acc);
            black_box(acc[0])
        })
    });
    c.bench_function("one_sample_step_flexible_reduced", |b| {
        b.iter(|| sim.advance(1, &mut NullSink).expect("finite"))
    });
}

criterion_group!(engine, benches);
criterion_main!(engine);
