//! The errors of training and of the refit, one variant per kind of failure
//! (checkpoints, JSON files, plots, the LPIPS weights, the refit's token
//! cache, a dataset without samples, a non-finite loss).

use std::path::{Path, PathBuf};

/// Errors of training (and of the articulation-head refit).
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error(transparent)]
    Model(#[from] art_model::ModelError),
    #[error(transparent)]
    Render(#[from] art_render::RenderError),
    /// The curves (`loss.png`, `psnr.png`, `refit.png`) or a validation grid
    /// could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] art_plot::PlotError),
    /// The LPIPS weights could not be loaded.
    #[error(transparent)]
    Lpips(#[from] art_lpips::LpipsError),
    #[error("{0}")]
    Invalid(String),
    /// A dataset folder holds no samples.
    /// A checkpoint could not be written or read, or does not fit the run.
    #[error("{path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    /// A JSON file or line (config, run state, metrics log, token cache,
    /// report) could not be written or read.
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// The refit's token cache on disk is not what it should be.
    #[error("{path}: {message}")]
    Cache { path: PathBuf, message: String },
    #[error(
        "step {step}: loss is {value} (not finite); stopped, the last good checkpoint is kept"
    )]
    NonFinite { step: usize, value: f32 },
}

impl TrainError {
    /// A checkpoint error at `path`, with the first line of `e`'s text
    /// (burn-store errors can be kilobytes long).
    pub(crate) fn checkpoint(path: &Path, e: impl std::fmt::Display) -> Self {
        TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: art_model::checkpoint::first_line(&e.to_string()),
        }
    }

    /// A JSON error of the file at `path`.
    pub(crate) fn json(path: &Path, source: serde_json::Error) -> Self {
        TrainError::Json { path: path.to_path_buf(), source }
    }
}
