//! Fixtures shared by the integration tests (`mod common;` in each test file that uses them).

#![allow(dead_code)] // each test crate uses its own subset

use std::ffi::OsStr;
use std::process::{Command, Output};

/// Runs the `gearbox_twin` binary of this build with `args` and returns its output.
pub fn gearbox_twin<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_gearbox_twin"))
        .args(args)
        .output()
        .expect("runs the gearbox_twin binary")
}
