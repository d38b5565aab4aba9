//! `gearbox_twin_node`: the ROS 2 node of the gearbox_twin virtual sensor.
//! See the `gearbox_twin_node` crate and `config/gearbox_twin_node.yaml`.

#[cfg(feature = "ros")]
fn main() -> std::process::ExitCode {
    match gearbox_twin_node::node::run(std::env::args().skip(1).collect()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("[FATAL] [gearbox_twin]: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Built without the `ros` feature (`--no-default-features`): there is no node to run.
#[cfg(not(feature = "ros"))]
fn main() -> std::process::ExitCode {
    eprintln!(
        "[FATAL] [gearbox_twin]: this gearbox_twin_node was built without the `ros` feature; \
         rebuild with default features (cargo build --release --bin gearbox_twin_node)"
    );
    std::process::ExitCode::from(2)
}
