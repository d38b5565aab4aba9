use gearbox_twin::analysis::modal::modes;
use gearbox_twin::outputs::SummarySink;
use gearbox_twin::*;
fn main() {
    let mut cfg = GearboxConfig::embedded_default();
    let args: Vec<String> = std::env::args().collect();
    for a in args.iter().skip(1) {
        let (p, v) = a.split_once('=').unwrap();
        cfg.set_path(p, v).unwrap();
    }
    let model = Model::new(&cfg).unwrap();
    println!("dof {}", model.dof_count());
    let ms = modes(&model);
    for m in ms.iter() {
        print!("{:.0}({:?},{}) ", m.frequency_hz, m.class, m.multiplicity);
    }
    println!();
    println!(
        "ideal force {}",
        model.ideal_mesh_force_n(cfg.operating.load_torque_n_m)
    );
    let mut sim = Simulation::new(model);
    let mut sink = SummarySink::new(sim.model());
    let t = std::time::Instant::now();
    let n = (0.2 * sim.sample_rate_hz()) as usize;
    sim.advance(n, &mut sink).unwrap();
    let el = t.elapsed().as_secs_f64();
    sink.finish();
    println!("rtf {:.2}", 0.2 / el);
    for (name, m) in sim.model().mesh_names().iter().zip(&sink.mesh).take(4) {
        println!(
            "{name}: mean {:.1} rms {:.1} peak {:.1} min {:.1} loss {:.3}",
            m.mean_n, m.rms_n, m.peak_n, m.min_n, m.contact_loss_fraction
        );
    }
    if let Some(w) = sink.windows.last() {
        println!(
            "Bs {:.4} Bs' {:.4} Br {:.4} Br' {:.4}",
            w.b_s, w.b_s_prime, w.b_r, w.b_r_prime
        );
    }
}
