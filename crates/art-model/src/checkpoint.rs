//! Checkpoints: the weights as safetensors (through burn-store) and the
//! config as JSON beside them (`NAME.safetensors` + `NAME.json`); the config
//! is also stored in the safetensors metadata so a weights file alone says
//! what it is. Loading checks that every tensor is there with the right
//! shape, so a file of another preset, or a corrupt one, is a clear error.

use crate::{ArtModel, ModelConfig, ModelError};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use std::path::{Path, PathBuf};

/// Metadata key holding the config JSON.
pub const CONFIG_KEY: &str = "art_model_config";

/// The config file beside a weights file.
pub fn config_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

fn err(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Checkpoint { path: path.to_path_buf(), message: message.into() }
}

/// Writes `weights` (and its `.json` config) atomically.
pub fn save(model: &ArtModel, weights: &Path) -> Result<(), ModelError> {
    let json =
        serde_json::to_string_pretty(&model.config).map_err(|e| err(weights, e.to_string()))?;
    let tmp = weights.with_extension("safetensors.tmp");
    let mut store =
        SafetensorsStore::from_file(&tmp).metadata(CONFIG_KEY, json.clone()).overwrite(true);
    model.save_into(&mut store).map_err(|e| err(weights, format!("writing weights: {e}")))?;
    std::fs::rename(&tmp, weights).map_err(|e| err(weights, e.to_string()))?;
    let cfg_path = config_path(weights);
    let cfg_tmp = cfg_path.with_extension("json.tmp");
    std::fs::write(&cfg_tmp, json).map_err(|e| err(&cfg_path, e.to_string()))?;
    std::fs::rename(&cfg_tmp, &cfg_path).map_err(|e| err(&cfg_path, e.to_string()))
}

/// Reads the config beside `weights`.
pub fn load_config(weights: &Path) -> Result<ModelConfig, ModelError> {
    let cfg_path = config_path(weights);
    let text = std::fs::read_to_string(&cfg_path)
        .map_err(|e| err(&cfg_path, format!("model config: {e}")))?;
    let cfg: ModelConfig =
        serde_json::from_str(&text).map_err(|e| err(&cfg_path, format!("model config: {e}")))?;
    cfg.validate().map_err(|m| err(&cfg_path, m))?;
    Ok(cfg)
}

/// Loads a checkpoint. With `expected`, a checkpoint of another config is an
/// error naming both presets.
pub fn load(
    weights: &Path,
    expected: Option<&ModelConfig>,
    device: &Device,
) -> Result<ArtModel, ModelError> {
    if !weights.is_file() {
        return Err(err(weights, "weights file does not exist"));
    }
    let cfg = load_config(weights)?;
    if let Some(e) = expected {
        if e != &cfg {
            return Err(err(
                weights,
                format!(
                    "checkpoint is of preset `{}`, expected `{}` (configs differ)",
                    cfg.preset, e.preset
                ),
            ));
        }
    }
    let mut model = ArtModel::new(&cfg, device)?;
    let mut store = SafetensorsStore::from_file(weights).validate(true).allow_partial(false);
    let result = model
        .load_from(&mut store)
        .map_err(|e| err(weights, format!("corrupt or incompatible weights: {e}")))?;
    if !result.errors.is_empty() || !result.missing.is_empty() {
        let first = result
            .errors
            .first()
            .map(|e| format!("{e:?}"))
            .or_else(|| result.missing.first().map(|m| format!("missing tensor {}", m.0)))
            .unwrap_or_default();
        return Err(err(
            weights,
            format!(
                "weights do not fit preset `{}` ({} errors, {} missing; first: {first})",
                cfg.preset,
                result.errors.len(),
                result.missing.len()
            ),
        ));
    }
    Ok(model)
}
