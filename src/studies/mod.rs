//! Parameter studies: the pure core of grids, shards, merging and peak labelling
//! ([`gearbox_twin_core::studies`], re-exported here), and the front ends of the `sweep`,
//! `merge`, `spectrum` ([`cli`]) and `dataset` ([`dataset`]) commands.

pub use gearbox_twin_core::studies::*;

pub mod cli;
pub mod dataset;
