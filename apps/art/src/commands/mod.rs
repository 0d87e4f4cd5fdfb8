//! The subcommands of `art`, one module each: its `Args` (the flags, their
//! defaults and `--help` text) and its `run`. `common` holds what several
//! share.

pub mod benchmark;
pub mod common;
pub mod demo;
pub mod eval;
pub mod export_example;
pub mod generate;
pub mod import;
pub mod model_info;
pub mod pose;
pub mod preview;
pub mod reconstruct;
pub mod refit;
pub mod render;
pub mod repose;
pub mod train;
pub mod view;
