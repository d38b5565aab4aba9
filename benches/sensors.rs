//! Cost of the virtual sensors and condition indicators against the engine step at the
//! default 51.2 kHz: `cargo bench --no-default-features --bench sensors`. `engine_only` runs
//! without any sensor (the embedded default's are removed); the 6 acceleration channels are
//! three times the default's two.

use criterion::{Criterion, criterion_group, criterion_main};
use gearbox_twin::indicators;
use gearbox_twin::sensors::{Direction, Shaft, TachSignal};
use gearbox_twin::simulation::NullSink;
use gearbox_twin::{GearboxConfig, Model, SampleView, Simulation};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{accelerometer, tachometer};

/// The embedded default with four accelerometers (one triaxial: 6 channels) and an input
/// angle and an output pulse tachometer.
fn with_sensors() -> GearboxConfig {
    let mut c = GearboxConfig::embedded_default();
    c.sensors.accelerometers = (0..4)
        .map(|i| {
            let mut a = accelerometer(&format!("acc{i}"), 18.0 + 90.0 * i as f64, 5e-4);
            a.range_m_s2 = 5e3;
            if i == 0 {
                a.direction = Direction::Triaxial;
            }
            a
        })
        .collect();
    c.sensors.tachometers = vec![
        tachometer("tach_in", Shaft::Input, TachSignal::Angle),
        tachometer("tach_out", Shaft::Output, TachSignal::Pulse),
    ];
    c
}

fn bench(c: &mut Criterion) {
    let n = 5120; // 0.1 s
    let mut g = c.benchmark_group("sensors_vs_engine_0.1s");
    g.sample_size(10);
    // the embedded default configures two accelerometers and two tachometers: clear them
    let mut bare = GearboxConfig::embedded_default();
    bare.sensors.accelerometers.clear();
    bare.sensors.tachometers.clear();
    let mut plain = Simulation::new(Model::from_config(&bare).unwrap());
    assert!(plain.sensor_channels().is_empty());
    g.bench_function("engine_only", |b| {
        b.iter(|| plain.advance(n, &mut NullSink).unwrap())
    });
    let mut sens = Simulation::new(Model::from_config(&with_sensors()).unwrap());
    g.bench_function("engine_with_6_accel_channels_2_tachs", |b| {
        b.iter(|| sens.advance(n, &mut NullSink).unwrap())
    });
    // indicators over a 0.1 s window of one channel (published at a low rate: once per window)
    let mut x = Vec::with_capacity(n);
    let mut a = Vec::with_capacity(n);
    let model = sens.model().clone();
    sens.advance(n, &mut |s: &SampleView<'_>| {
        x.push(s.sensors[0]);
        a.push(s.sensors[6]);
    })
    .unwrap();
    let ang = indicators::unwrap_angles(&a);
    g.bench_function("indicators_one_channel_per_0.1s_window", |b| {
        b.iter(|| indicators::compute(&model, &x, 51200.0, &ang))
    });
    g.finish();
    // the node's `features` topic: the indicators of one channel over a 1 s window, once per
    // simulated second (compare with 10 x engine_only above)
    let n1 = 51200;
    let (mut x1, mut a1) = (Vec::with_capacity(n1), Vec::with_capacity(n1));
    sens.advance(n1, &mut |s: &SampleView<'_>| {
        x1.push(s.sensors[0]);
        a1.push(s.sensors[6]);
    })
    .unwrap();
    let ang1 = indicators::unwrap_angles(&a1);
    let mut g = c.benchmark_group("features_1s_window");
    g.sample_size(10);
    g.bench_function("indicators_one_channel_per_1s_window", |b| {
        b.iter(|| indicators::compute(&model, &x1, 51200.0, &ang1))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
