//! Paper scenarios.
