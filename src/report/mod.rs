//! Front-end helpers for the offline program: PNG line plots and the generated paper report. This module writes files and
//! is used only by the front ends, never by the physics core.

pub mod paper;
pub mod plot;
