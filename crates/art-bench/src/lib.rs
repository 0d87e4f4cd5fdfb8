//! `art-bench`: the benchmark of a dataset split — every sample
//! reconstructed and scored ([`run`]), beside the mean-prior baseline
//! ([`baseline`]), summarised per category as Markdown with plots
//! ([`report`]), and the contact sheet of one reconstruction ([`sheet`]).

pub mod baseline;
pub mod overfit;
pub mod report;
pub mod run;
pub mod sheet;

pub use baseline::{BaselineError, MeanPrior};
pub use run::{run_benchmark, BenchError, BenchOptions, Failure, Record};
