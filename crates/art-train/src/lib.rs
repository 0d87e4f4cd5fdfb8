//! `art-train`: everything that turns samples into weights — training
//! samples ([`data`]), the losses of paper Sec. 3.4, schedules, and the
//! training loop with checkpoints and logs.

pub mod curves;
pub mod data;
pub mod loader;
pub mod losses;
pub mod train;
pub mod val;
