//! Rotor modal analysis of a 100-element shaft line at 50 speeds (goal: < 1 s).
//!
//! `cargo bench --no-default-features --bench shaft_modes`

use criterion::{Criterion, criterion_group, criterion_main};
use gearbox_twin::shaft::{RotorModalModel, ShaftLine, ShaftLineConfig, campbell};

/// 1.5 m hollow steel shaft, 100 elements, two disks, two anisotropic cross-coupled bearings.
fn line(retained_modes: Option<usize>) -> ShaftLine {
    let yaml = "
material: { youngs_modulus_pa: 2.06e11, poissons_ratio: 0.3, density_kg_m3: 7850 }
segments:
  - { length_m: 0.5, outer_diameter_m: 0.08, inner_diameter_m: 0.03, subdivisions: 34 }
  - { length_m: 0.5, outer_diameter_m: 0.10, inner_diameter_m: 0.03, subdivisions: 33 }
  - { length_m: 0.5, outer_diameter_m: 0.08, inner_diameter_m: 0.03, subdivisions: 33 }
disks:
  - { station: 1, outer_diameter_m: 0.4, inner_diameter_m: 0.08, width_m: 0.05 }
  - { station: 2, outer_diameter_m: 0.3, inner_diameter_m: 0.08, width_m: 0.04 }
bearings:
  - { station: 0, kxx_n_per_m: 5.0e7, kyy_n_per_m: 8.0e7, kxy_n_per_m: 1.0e7, kyx_n_per_m: -1.0e7,
      kzz_n_per_m: 1.0e8, cxx_n_s_per_m: 2000, cyy_n_s_per_m: 2000 }
  - { station: 3, kxx_n_per_m: 5.0e7, kyy_n_per_m: 8.0e7, kzz_n_per_m: 1.0e8,
      cxx_n_s_per_m: 2000, cyy_n_s_per_m: 2000 }
rayleigh: { beta_s: 1.0e-6 }
analysis: { max_modes: 20 }
";
    let mut cfg = ShaftLineConfig::from_yaml_str(yaml).expect("bench config parses");
    cfg.analysis.retained_modes = retained_modes;
    cfg.validate().expect("bench config validates")
}

fn speeds() -> Vec<f64> {
    (0..50).map(|i| 20.0 * i as f64).collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("shaft_modes");
    g.sample_size(10);
    // Modal truncation: 20 undamped modes per DOF group (x–z, y–z, axial, torsion).
    let reduced = line(Some(20));
    g.bench_function(
        "100 elements, 50 speeds, 20 retained modes/group (build + solve)",
        |b| {
            b.iter(|| {
                let model = RotorModalModel::new(&reduced).expect("model");
                campbell(&model, &speeds(), &[1.0]).expect("campbell")
            })
        },
    );
    // Complete basis (exact): one speed only, the cost per speed of the full problem.
    let full = line(None);
    let model = RotorModalModel::new(&full).expect("model");
    g.bench_function("100 elements, 1 speed, complete basis (solve only)", |b| {
        b.iter(|| model.modes_at(500.0).expect("modes"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
