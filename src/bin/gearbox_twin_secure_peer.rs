//! `gearbox_twin_secure_peer`: the secured DDS peer of the DDS Security interop tests
//! (feature `security`); see `gearbox_twin_node::secure_peer`.

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    std::process::ExitCode::from(gearbox_twin_node::secure_peer::main_with_args(&args))
}
