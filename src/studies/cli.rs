//! CLI front-end functions.
