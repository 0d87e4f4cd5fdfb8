//! What a step measures and where it is logged: [`StepMetrics`] (with the
//! [`StepSplit`] of its time) and the averaging over a batch, the
//! articulation error, and the JSON-lines files of training
//! (`metrics.jsonl`) and of the refit (`refit.jsonl`): one writer
//! ([`JsonlLog`]) and one reader ([`read_jsonl`]) for both.

use crate::data::TrainSample;
use crate::error::TrainError;
use burn::tensor::Tensor;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What one step measured.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    pub step: usize,
    pub loss: f32,
    pub rgb: f32,
    pub mask: f32,
    pub motion: f32,
    pub bbox: f32,
    /// Box `1 − gIoU` at rest (logged whatever its weight).
    #[serde(default)]
    pub giou: f32,
    pub axis: f32,
    pub pivot: f32,
    pub dynamics: f32,
    pub existence: f32,
    /// Upper-limit MSE (0 without the limit output).
    #[serde(default)]
    pub limit: f32,
    /// Eikonal term (0 when its weight is 0).
    #[serde(default)]
    pub eikonal: f32,
    /// Depth term (0 when its weight is 0 or no view has a depth map).
    #[serde(default)]
    pub depth: f32,
    /// Free-space term (0 when its weight is 0 or no part's own depth is
    /// known on the step's rays).
    #[serde(default)]
    pub free_space: f32,
    /// Per-part LPIPS of the step's crop (0 when the loss is off).
    #[serde(default)]
    pub lpips: f32,
    /// Per-part PSNR of the rendered rays (dB).
    pub psnr: f32,
    /// Mean absolute error of box, axis, pivot and dynamics.
    pub articulation_error: f32,
    pub lr: f64,
    pub beta: f64,
    pub seconds: f64,
    /// Where the step's time went (seconds, summed over the batch).
    #[serde(default)]
    pub split: StepSplit,
}

/// The split of one step's wall time (the device is synchronised before
/// each clock reading, so the work lands in the phase that queued it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSplit {
    /// Waiting for the loader (zero when prefetching kept up).
    pub data: f64,
    /// The network's forward pass.
    pub transformer: f64,
    /// Ray picking and the renderer's forward pass.
    pub render: f64,
    /// The loss terms (articulation losses, sums, metrics).
    pub losses: f64,
    pub backward: f64,
    pub optimizer: f64,
}

/// Mean absolute error of box centre/size (all parts), axis, pivot and
/// dynamics (movable parts) against the targets.
pub fn articulation_error(out: &art_model::ModelOutput, sample: &TrainSample) -> f32 {
    let rows = |t: &Tensor<2>| -> Vec<f32> { t.clone().into_data().iter::<f32>().collect() };
    let (c, s, ax, pv, dy) = (
        rows(&out.articulation.center),
        rows(&out.articulation.size),
        rows(&out.articulation.axis),
        rows(&out.articulation.pivot),
        rows(&out.articulation.dynamics),
    );
    let tg = &sample.targets;
    let t_states = out.articulation.dynamics.dims()[1];
    let (mut sum, mut n) = (0.0f32, 0usize);
    for k in 0..sample.parts {
        for i in 0..3 {
            sum += (c[3 * k + i] - tg.center[k][i]).abs() + (s[3 * k + i] - tg.size[k][i]).abs();
            n += 2;
        }
        if tg.motion[k].is_some() {
            for i in 0..3 {
                sum +=
                    (ax[3 * k + i] - tg.axis[k][i]).abs() + (pv[3 * k + i] - tg.pivot[k][i]).abs();
                n += 2;
            }
            for t in 0..t_states.min(tg.dynamics[k].len()) {
                sum += (dy[k * t_states + t] - tg.dynamics[k][t]).abs();
                n += 1;
            }
        }
    }
    sum / n.max(1) as f32
}

impl StepMetrics {
    /// The per-object values that a batch averages, in one list (so adding a
    /// metric means adding it here once).
    fn averaged_mut(&mut self) -> [&mut f32; 17] {
        [
            &mut self.loss,
            &mut self.rgb,
            &mut self.mask,
            &mut self.motion,
            &mut self.bbox,
            &mut self.giou,
            &mut self.axis,
            &mut self.pivot,
            &mut self.dynamics,
            &mut self.existence,
            &mut self.limit,
            &mut self.eikonal,
            &mut self.depth,
            &mut self.free_space,
            &mut self.lpips,
            &mut self.psnr,
            &mut self.articulation_error,
        ]
    }
}

/// Adds the averaged values of `m` to `sum`.
pub(crate) fn accumulate(sum: &mut StepMetrics, m: &StepMetrics) {
    let mut m = m.clone();
    for (s, v) in sum.averaged_mut().into_iter().zip(m.averaged_mut()) {
        *s += *v;
    }
}

/// `m` with its averaged values times `k`.
pub(crate) fn scale(mut m: StepMetrics, k: f32) -> StepMetrics {
    for v in m.averaged_mut() {
        *v *= k;
    }
    m
}

/// A JSON-lines file open for writing: one serialised value per line,
/// written through as it comes (no buffering, so a killed run keeps every
/// line but possibly a cut last one, which [`read_jsonl`] skips).
#[derive(Debug)]
pub struct JsonlLog {
    path: PathBuf,
    file: std::fs::File,
}

impl JsonlLog {
    /// Opens `path` for appending (creating it if it is not there).
    pub fn append(path: &Path) -> Result<Self, TrainError> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| art_core::Error::io(path, e))?;
        Ok(JsonlLog { path: path.to_path_buf(), file })
    }

    /// Creates `path` empty (truncating it if it is there).
    pub fn create(path: &Path) -> Result<Self, TrainError> {
        let file = std::fs::File::create(path).map_err(|e| art_core::Error::io(path, e))?;
        Ok(JsonlLog { path: path.to_path_buf(), file })
    }

    /// Appends `value` as one line.
    pub fn write<T: Serialize>(&mut self, value: &T) -> Result<(), TrainError> {
        let line = serde_json::to_string(value).map_err(|e| TrainError::json(&self.path, e))?;
        writeln!(self.file, "{line}").map_err(|e| art_core::Error::io(&self.path, e))?;
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), TrainError> {
        self.file.flush().map_err(|e| art_core::Error::io(&self.path, e))?;
        Ok(())
    }
}

/// Reads a JSON-lines file; lines that do not parse (e.g. a line cut by a
/// kill) are skipped.
pub fn read_jsonl<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| art_core::Error::io(path, e))?;
    Ok(text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect())
}

/// Keeps the lines of `metrics.jsonl` for steps before `step` (and any line
/// it cannot read as a step, which it leaves for the reader to report).
pub(crate) fn truncate_metrics(path: &Path, step: usize) -> Result<(), TrainError> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let kept: Vec<&str> = text
        .lines()
        .filter(|line| {
            let at = serde_json::from_str::<serde_json::Value>(line)
                .ok()
                .and_then(|v| v.get("step").and_then(serde_json::Value::as_u64));
            at.is_none_or(|s| (s as usize) < step)
        })
        .collect();
    if kept.len() < text.lines().count() {
        let mut body = kept.join("\n");
        if !body.is_empty() {
            body.push('\n');
        }
        art_core::atomic::write_file(path, body.as_bytes())?;
    }
    Ok(())
}
