//! `art-train`: everything that turns samples into weights — training
//! samples ([`data`]), the losses of paper Sec. 3.4, schedules, and the
//! training loop with checkpoints and logs, and the articulation-head refit
//! on frozen tokens ([`refit`]) that finishes the bundled weights.

pub mod curves;
pub mod data;
pub mod loader;
pub mod losses;
pub mod refit;
pub mod train;
pub mod val;
