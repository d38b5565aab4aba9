//! `gearbox_twin_node`: the ROS 2 node of the gearbox_twin virtual sensor.
//! See `gearbox_twin::ros` and `config/gearbox_twin_node.yaml`.

fn main() -> std::process::ExitCode {
    match gearbox_twin::ros::node::run(std::env::args().skip(1).collect()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("[FATAL] [gearbox_twin]: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
