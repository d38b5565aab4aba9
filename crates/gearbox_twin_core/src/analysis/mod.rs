//! Analyses over the model and its outputs: linearized modal analysis and spectra.

pub mod modal;
pub mod spectrum;
