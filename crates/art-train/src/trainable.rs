//! What a run trains — the network and the field decoder ([`Trainable`]) —
//! and their initialisation from the run's seed, which is reproducible
//! even when several runs start at once in one process.

use crate::config::TrainConfig;
use crate::error::TrainError;
use art_model::{materialise, ArtModel, ModelConfig};
use art_render::{FieldConfig, FieldDecoder};
use burn::module::Module;
use burn::tensor::Device;

/// Serialises "seed the device, then initialise" across threads; every
/// module initialisation of a run takes it.
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The trainable modules: the network and the field decoder.
#[derive(Module, Debug)]
pub struct Trainable {
    pub model: ArtModel,
    pub decoder: FieldDecoder,
}

impl Trainable {
    /// Fresh modules of `cfg`, initialised from `cfg.seed`. The device's
    /// random stream is shared by the whole process: it is seeded and the
    /// modules initialised under one lock, so that runs started
    /// concurrently (tests, tools) still get the weights their seed gives.
    pub(crate) fn init(cfg: &TrainConfig, device: &Device) -> Result<Self, TrainError> {
        let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        device.seed(cfg.seed);
        let net = Trainable {
            model: ArtModel::new(&cfg.model, device)?,
            decoder: cfg.field.init(device),
        };
        materialise(&net);
        Ok(net)
    }

    /// A minimal stand-in while the optimizer consumes the real modules
    /// (initialised under the lock: it draws from the device's stream too).
    pub(crate) fn placeholder(cfg: &TrainConfig, device: &Device) -> Result<Self, TrainError> {
        let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let tiny = ModelConfig {
            blocks: 1,
            dim: 8,
            heads: 1,
            slots: 1,
            plane_grid: 1,
            plane_upsample: 1,
            plane_channels: 1,
            plane_refine: 0,
            image_size: 8,
            ..cfg.model.clone()
        };
        let net = Trainable {
            model: ArtModel::new(&tiny, device)?,
            decoder: FieldConfig { plane_channels: 1, hidden: 1, ..cfg.field.clone() }.init(device),
        };
        materialise(&net);
        Ok(net)
    }
}
