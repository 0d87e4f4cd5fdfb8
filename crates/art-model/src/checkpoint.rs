//! Checkpoints: the weights as safetensors (through burn-store) and the
//! config as JSON beside them (`NAME.safetensors` + `NAME.json`); the config
//! is also stored in the safetensors metadata so a weights file alone says
//! what it is. Loading checks that every tensor is there with the right
//! shape, so a file of another preset, or a corrupt one, is a clear error.
//!
//! The config file also holds the SHA-256 of its weights file
//! ([`WEIGHTS_SHA256_KEY`]); [`verify_weights`] checks it, and that every
//! tensor in the file is finite, before any weights are used, so damaged or
//! NaN-filled weights fail at load naming the file (and the tensor), not
//! later as nonsense boxes. The decoder's `decoder.safetensors` +
//! `decoder.json` are checked the same way.

use crate::{ArtModel, ModelConfig, ModelError};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use std::path::{Path, PathBuf};

/// Metadata key holding the config JSON.
pub const CONFIG_KEY: &str = "art_model_config";

/// The key, in a weights file's `.json` config, of the file's SHA-256 (hex).
pub const WEIGHTS_SHA256_KEY: &str = "weights_sha256";

/// The config file beside a weights file.
pub fn config_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

fn err(path: &Path, message: impl Into<String>) -> ModelError {
    ModelError::Checkpoint { path: path.to_path_buf(), message: message.into() }
}

/// Writes `weights` (and its `.json` config, with the file's checksum)
/// atomically.
pub fn save(model: &ArtModel, weights: &Path) -> Result<(), ModelError> {
    let json =
        serde_json::to_string_pretty(&model.config).map_err(|e| err(weights, e.to_string()))?;
    let tmp = weights.with_extension("safetensors.tmp");
    let mut store = SafetensorsStore::from_file(&tmp).metadata(CONFIG_KEY, json).overwrite(true);
    model.save_into(&mut store).map_err(|e| err(weights, format!("writing weights: {e}")))?;
    std::fs::rename(&tmp, weights).map_err(|e| err(weights, e.to_string()))?;
    write_config(&model.config, weights)
}

/// Writes `weights`' `.json` config atomically: `config` with the weights
/// file's SHA-256 under [`WEIGHTS_SHA256_KEY`].
pub fn write_config(config: &impl serde::Serialize, weights: &Path) -> Result<(), ModelError> {
    let cfg_path = config_path(weights);
    let mut value = serde_json::to_value(config).map_err(|e| err(&cfg_path, e.to_string()))?;
    let Some(map) = value.as_object_mut() else {
        return Err(err(&cfg_path, "a config must be a JSON object"));
    };
    map.insert(WEIGHTS_SHA256_KEY.into(), sha256_hex(weights)?.into());
    let json = serde_json::to_string_pretty(&value).map_err(|e| err(&cfg_path, e.to_string()))?;
    let cfg_tmp = cfg_path.with_extension("json.tmp");
    std::fs::write(&cfg_tmp, json).map_err(|e| err(&cfg_path, e.to_string()))?;
    std::fs::rename(&cfg_tmp, &cfg_path).map_err(|e| err(&cfg_path, e.to_string()))
}

/// The SHA-256 of a file, as lower-case hex.
pub fn sha256_hex(path: &Path) -> Result<String, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| err(path, e.to_string()))?;
    Ok(sha256_of(&bytes))
}

fn sha256_of(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Checks a weights file before it is used: its SHA-256 is the one its
/// `.json` config records, and every floating-point tensor in it is finite.
/// Errors name the file (and the tensor, or the config key).
pub fn verify_weights(weights: &Path) -> Result<(), ModelError> {
    let cfg_path = config_path(weights);
    let text = std::fs::read_to_string(&cfg_path).map_err(|e| err(&cfg_path, e.to_string()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| err(&cfg_path, e.to_string()))?;
    // Read once: hashed, then parsed.
    let bytes = std::fs::read(weights).map_err(|e| err(weights, e.to_string()))?;
    let actual = sha256_of(&bytes);
    match value.get(WEIGHTS_SHA256_KEY).and_then(|v| v.as_str()) {
        Some(expected) if expected == actual => {}
        Some(expected) => {
            return Err(err(
                weights,
                format!(
                    "the file is damaged or was changed: its SHA-256 is {actual}, {} records \
                     {expected}",
                    cfg_path.display()
                ),
            ))
        }
        None => {
            return Err(err(
                &cfg_path,
                format!(
                    "has no \"{WEIGHTS_SHA256_KEY}\" (the SHA-256 of {}); if the weights are \
                     known to be good, add \"{WEIGHTS_SHA256_KEY}\": \"{actual}\"",
                    weights.display()
                ),
            ))
        }
    }
    let file = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| err(weights, format!("not a safetensors file: {e}")))?;
    for (name, view) in file.tensors() {
        let finite = match view.dtype() {
            safetensors::Dtype::F32 => view
                .data()
                .chunks_exact(4)
                .all(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]).is_finite()),
            safetensors::Dtype::F64 => view.data().chunks_exact(8).all(|b| {
                f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]).is_finite()
            }),
            _ => true,
        };
        if !finite {
            return Err(err(weights, format!("tensor {name} holds a value that is not finite")));
        }
    }
    Ok(())
}

/// One line for a burn-store load error (its text can be kilobytes long and
/// carry hints for burn's API, not for a user of art).
pub fn first_line(text: &str) -> String {
    let line = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
    let mut line: String = line.chars().take(200).collect();
    if line.len() < text.trim().len() {
        line.push_str(" …");
    }
    line
}

/// Loads a module's weights from a checked safetensors file
/// ([`verify_weights`]): every tensor the module has must be in the file,
/// with its shape, and the file may hold no other tensor (a config that does
/// not match its tensors is an error, not a silently smaller model).
pub fn load_module<M: ModuleSnapshot>(module: &mut M, weights: &Path) -> Result<(), ModelError> {
    if !weights.is_file() {
        return Err(err(weights, "weights file does not exist"));
    }
    verify_weights(weights)?;
    let mut store = SafetensorsStore::from_file(weights).validate(true).allow_partial(true);
    let result = module.load_from(&mut store).map_err(|e| {
        let text = first_line(&e.to_string());
        err(weights, format!("the weights do not fit the config, or are corrupt: {text}"))
    })?;
    let problem = if let Some(e) = result.errors.first() {
        Some(format!(
            "{} tensors do not fit, first: {}",
            result.errors.len(),
            first_line(&format!("{e}"))
        ))
    } else if let Some((name, _)) = result.missing.first() {
        Some(format!("{} tensors are missing, first: {name}", result.missing.len()))
    } else {
        result.unused.first().map(|name| {
            format!(
                "{} tensors are not used by the config, first: {name} (does the .json config \
                 match the weights?)",
                result.unused.len()
            )
        })
    };
    match problem {
        Some(p) => Err(err(weights, format!("the weights do not fit the config: {p}"))),
        None => Ok(()),
    }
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
    load_module(&mut model, weights).map_err(|e| match e {
        ModelError::Checkpoint { path, message } => {
            ModelError::Checkpoint { path, message: format!("{message} (preset `{}`)", cfg.preset) }
        }
        other => other,
    })?;
    Ok(model)
}
