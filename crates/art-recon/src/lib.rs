//! `art-recon`: reconstruction — a capture folder in, a simulation-ready
//! articulated object out (paper, "Inference details" and "Export into
//! simulator"): read and check the capture, preprocess every view (mask crop,
//! square, resize), one forward pass, joint axes near an axis of the object
//! frame turned onto it ([`snap_axis`]), articulation to physical values,
//! marching cubes of every part's SDF inside its box with colours from the
//! RGB field (evaluated on the host, [`host_field`]), and the files of
//! FORMATS.md written atomically (plus `mesh_report.json`, [`MeshReport`]).
//!
//! And back: [`load_field`] reads a reconstruction's `field.safetensors`,
//! [`field_parts`] poses it like its `parts.json`, and [`render_field`]
//! volume-renders it with `art-render` (`art render --field`).
//!
//! The modules: `pipeline` (capture → [`Reconstruction`], [`reconstruct`]),
//! `export` (the reconstruction folder, [`write_reconstruction`]), `field`
//! (`field.safetensors` back and its volume render) and [`host_field`]
//! (a part's field on the host, for meshing). Their items are all here, at
//! the crate's root. Beside them, [`frame`] (is a capture in the object
//! frame; estimate it) and [`edges`] (the heading from the images' edges),
//! and [`refine`] (`--refine`).

pub mod edges;
mod export;
mod field;
pub mod frame;
pub mod host_field;
mod pipeline;
pub mod refine;

pub use export::{mesh_report, write_reconstruction, MeshReport, PartMeshReport};
pub use field::{
    field_parts, load_field, render_field, FieldFile, FieldImage, FieldRenderOptions,
    FIELD_CONFIG_KEY,
};
pub use pipeline::{
    load_weights, object_from_output, reconstruct, snap_axis, Normalise, PartCount,
    PartMeshProfile, Progress, ProgressFn, ReconOptions, Reconstruction, Timings, Weights,
    DEFAULT_AXIS_SNAP_DEG, MIN_OBJECT_FRACTION, MIN_OBJECT_PIXELS, READ_MAX_SIDE,
};
pub use refine::{
    OtherKind, RefineOptions, RefineReport, RefineSplit, RefineView, DEFAULT_REFINE_STEPS,
};

use std::path::PathBuf;

/// Errors of reconstruction; each names what to fix.
#[derive(Debug, thiserror::Error)]
pub enum ReconError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error(transparent)]
    Model(#[from] art_model::ModelError),
    #[error(transparent)]
    Mesh(#[from] art_mesh::MeshError),
    #[error(transparent)]
    Render(#[from] art_render::RenderError),
    #[error("{path}: {message}")]
    Weights { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
}

/// Runs `make` with the flex backend's RNG seeded and no other test of this
/// crate drawing from it. The RNG is one per process and the tests run on
/// parallel threads, so a seeded test's random tensors otherwise changed
/// with the other tests' timing (and a refinement test failed on such a
/// draw). Modules made in `make` must be materialised in it
/// ([`art_model::materialise`]: burn-flex draws a parameter on first use).
#[cfg(test)]
pub(crate) fn seeded<T>(device: &burn::tensor::Device, seed: u64, make: impl FnOnce() -> T) -> T {
    static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _held = RNG.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    make()
}
