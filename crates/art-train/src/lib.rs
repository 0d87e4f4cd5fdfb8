//! `art-train`: everything that turns samples into weights — training
//! samples ([`data`]) and their loading ([`loader`]), the losses of paper
//! Sec. 3.4 ([`losses`]), the configuration and schedules ([`config`]), one
//! step's losses (`step`), what a step measures and its log ([`metrics`]),
//! the training loop with checkpoints ([`train`]) and what it draws while it
//! runs ([`curves`], [`val`]), and the articulation-head refit on frozen
//! tokens ([`refit`]) that finishes the bundled weights.
//!
//! Modules depend on each other in one direction, without cycles: `error`
//! at the bottom; `data`, `losses`, `config`, `loader` on it; `metrics`,
//! `trainable`, `step`, `curves` and `val` on those; `train` and `refit` on
//! top (neither uses the other).

pub mod config;
pub mod curves;
pub mod data;
pub mod error;
pub mod loader;
pub mod losses;
pub mod metrics;
pub mod refit;
mod step;
pub mod train;
pub mod trainable;
pub mod val;
