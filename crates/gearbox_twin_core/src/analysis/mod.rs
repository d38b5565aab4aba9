//! Analyses over the model and its outputs: linearized modal analysis and spectra.

pub mod convergence;
pub mod modal;
pub mod spectrum;
