//! `art-model`: the ART network (paper Sec. 3.2) in burn 0.22 — image tokens
//! (patches + Plücker rays + stage embeddings), learnable part slots, a
//! transformer of cross- and self-attention blocks, a hexa-plane head and an
//! articulation head with the paper's remaps; presets, checkpoints
//! (safetensors + config JSON) and a FLOP count.
//!
//! DINOv2 features (the paper's third kind of token side information): the
//! ViT-S/14 encoder with the official Hugging Face names ([`dino`]), wired in
//! through `ModelConfig::dino_features` and [`ArtModel::attach_dino`]; off in
//! every preset here, since no DINOv2 weights can be downloaded.

pub mod checkpoint;
pub mod config;
pub mod dino;
pub mod flops;
pub mod heads;
pub mod model;
pub mod schedule;
pub mod tokens;
pub mod transformer;

pub use config::{BlockKind, CrossDirection, ModelConfig, Readout};
pub use model::{ArtModel, Articulation, ModelOutput};
pub use tokens::View;

/// Draws every parameter of `module` now. burn-flex initialises a
/// parameter lazily, on its first use, from the process-wide RNG, so
/// seeded initialisation must touch every parameter while it holds the
/// seed (the trainer's lock, art-recon's seeded tests); otherwise the
/// weights are drawn later, after whatever other threads drew.
pub fn materialise<M: burn::module::Module>(module: &M) {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(
            &mut self,
            param: &burn::module::Param<burn::tensor::Tensor<D>>,
        ) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
}

/// The default device: burn's `flex` CPU backend.
pub fn default_device() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}

/// A device by name: `cpu` (flex) or, in a build with the `wgpu` cargo
/// feature, `wgpu` (burn's WGPU backend on the adapter wgpu prefers: a
/// high-power GPU, or `CUBECL_WGPU_DEFAULT_DEVICE`).
pub fn device_by_name(name: &str) -> Result<burn::tensor::Device, ModelError> {
    match name {
        "cpu" => Ok(default_device()),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(not(feature = "wgpu"))]
        "wgpu" => Err(ModelError::Config(
            "--device wgpu: this binary was built without the `wgpu` feature; build it with \
             `cargo build --release --features wgpu`"
                .into(),
        )),
        other => Err(ModelError::Config(format!("--device: expected cpu or wgpu, got `{other}`"))),
    }
}

/// Errors of the model crate.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("model config: {0}")]
    Config(String),
    #[error("model input: {0}")]
    Input(String),
    #[error("{path}: {message}")]
    Checkpoint { path: std::path::PathBuf, message: String },
}
