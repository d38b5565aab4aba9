//! Offline command-line program over the gearbox_twin physics core.
fn main() {
    println!("gearbox_twin {}", env!("CARGO_PKG_VERSION"));
}
