//! Refitting the articulation head on frozen tokens: a last training stage,
//! beyond the paper, for a small compute budget.
//!
//! Why: in the joint run the articulation head shares every step with the
//! rendering losses and sees each object a few times (≈ 8 passes over 5,600
//! samples in ≈ 12 CPU-hours), at a learning rate that the cosine has
//! already brought down; its box and joint losses were still falling when
//! the run had to stop. The transformer's articulation tokens carry more
//! than the head has learnt to read. Here the whole network is frozen, every
//! training sample goes through it once, and its articulation tokens are
//! cached (≈ 0.06 s a sample on two threads); the two-layer head is then
//! trained on the cache for many epochs (≈ 0.2 s an epoch), starting from
//! its jointly trained weights, with the articulation losses of Sec. 3.4.
//! The planes and the field decoder are untouched, but a part's field lives
//! in its box (`x̂ = (x − centre)/(size/2)`), so the refitted boxes also move
//! and rescale the part geometry: on the bundled run the box metrics gained
//! far more than the surface lost (docs/training.md has both).
//!
//! Two outputs beyond the paper are learnt here: the upper joint limit
//! (`ModelConfig::limit_output`, added to the head as a zero column so the
//! other outputs start unchanged), and a gIoU term on the rest boxes
//! ([`crate::losses::giou_loss`]) beside the box MSE.
//!
//! With `readout: Readout::PerState` (`art refit --per-state`), a
//! cross-attention block is trained with the head (`ModelConfig::readout`):
//! each part's articulation token queries each state's final image tokens
//! on their own, and the head runs once per state, so a state's dynamics
//! are read from that state's views alone (the joint run's tokens gave the
//! same values whichever state the images showed) and the head is no longer
//! limited to what the joint run put in the token. It is added with zeroed
//! residual branches (an identity, so epoch 0 is still the starting head)
//! and otherwise as a copy of the network's last block, whose attention
//! already routes image tokens to part tokens. The image tokens are cached
//! with the articulation tokens, and the readout's key/value projections
//! are kept as copied, so that every object's keys and values are computed
//! once ([`KeysValues`]) and split by the state of their views.
//!
//! Held out: every `holdout_every`-th object (by sorted object name, a
//! sample folder's name without its `_sN` sequence suffix, so that no
//! sequence of a held-out object is trained on) scores each epoch; the
//! epoch with the lowest held-out loss is kept, and the starting head is
//! epoch 0 — so the refit never ships a head that does worse on held-out
//! objects than the one it started from. The test split is never read.
//!
//! Existence: as in the joint run, every `existence_every`-th sample is also
//! run with all slots, and those tokens train the existence logit (BCE).
//!
//! Losses are averaged over the rows (parts) of a minibatch rather than per
//! object first: with batches of hundreds of rows the difference is a
//! reweighting towards objects with more parts, which we accept.

//!
//! The parts: `cache` (the token rows and their file), `readout` (what is
//! trained, and the head's inputs), `fit` (the losses and the epoch loop); this module holds the configuration, the report and the steps
//! from a weights folder to the refitted one.

mod cache;
mod fit;
mod readout;

use crate::data::sample_dirs;
use crate::error::TrainError;
use crate::losses::LossWeights;
use crate::metrics::JsonlLog;
use art_model::heads::ArticulationHead;
use art_model::transformer::Block;
use art_model::{ArtModel, Readout};
use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use readout::{state_groups, KeysValues, Reader};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// How the head is refitted (saved in `OUT/refit.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitConfig {
    /// Passes over the cached training rows.
    pub epochs: usize,
    /// Rows (parts) per optimisation step.
    pub batch: usize,
    /// Peak learning rate of a cosine decay over all steps, to 5 %.
    pub lr: f64,
    pub weight_decay: f32,
    /// Every this-many-th object (sorted by name) is held out.
    pub holdout_every: usize,
    /// Every this-many-th sample is also run with all slots, for the
    /// existence logit.
    pub existence_every: usize,
    /// The articulation terms of these weights are used (the rendering
    /// terms do not apply).
    pub weights: LossWeights,
    pub seed: u64,
    /// `Readout::PerState`: train a per-state readout block with the head
    /// (`ModelConfig::readout`), added as an identity so the refit starts
    /// from the same outputs. Weights that have one keep it (and it is
    /// trained again). Files written before this was one field said
    /// `readout` and `per_state` (booleans); they are not read back.
    #[serde(default)]
    pub readout: Readout,
}

impl Default for RefitConfig {
    fn default() -> Self {
        RefitConfig {
            epochs: 60,
            batch: 256,
            lr: 1e-3,
            weight_decay: 0.05,
            holdout_every: 10,
            existence_every: 5,
            weights: LossWeights { bbox: 4.0, giou: 1.0, motion: 1.0, ..LossWeights::default() },
            seed: 0,
            readout: Readout::None,
        }
    }
}

impl RefitConfig {
    /// Whether a readout block is trained (and image tokens are cached).
    pub fn with_readout(&self) -> bool {
        self.readout != Readout::None
    }
}

/// The articulation losses of a set of rows, unweighted, and their weighted
/// total.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct HeadLosses {
    pub total: f32,
    pub bbox: f32,
    pub giou: f32,
    pub motion: f32,
    pub axis: f32,
    pub pivot: f32,
    pub dynamics: f32,
    pub existence: f32,
    pub limit: f32,
}

/// One line of `OUT/refit.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitEpoch {
    /// 0: the starting head, before any step.
    pub epoch: usize,
    /// Mean of the steps' weighted losses over the epoch (0 at epoch 0).
    pub train_loss: f32,
    pub holdout: HeadLosses,
    pub lr: f64,
    pub seconds: f64,
}

/// What the refit did (in `OUT/refit.json` beside the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefitReport {
    pub config: RefitConfig,
    /// The weights folder the network and the starting head came from.
    pub source: PathBuf,
    pub train_samples: usize,
    pub holdout_samples: usize,
    pub train_rows: usize,
    pub holdout_rows: usize,
    pub extract_seconds: f64,
    /// The kept epoch (0: the starting head was not beaten).
    pub best_epoch: usize,
    pub start: HeadLosses,
    pub best: HeadLosses,
}

/// Progress of a refit, for a progress bar.
#[derive(Debug, Clone)]
pub enum RefitProgress {
    /// Tokens of `done` of `total` samples cached.
    Extract {
        done: usize,
        total: usize,
    },
    Epoch(RefitEpoch),
}

/// A sample folder's object: its name without a trailing `_sN`.
fn object_name(dir: &Path) -> String {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    match name.rsplit_once("_s") {
        Some((obj, seq)) if !seq.is_empty() && seq.bytes().all(|b| b.is_ascii_digit()) => {
            obj.to_string()
        }
        _ => name,
    }
}

/// Which samples are held out: those of every `every`-th object by name.
fn holdout_mask(dirs: &[PathBuf], every: usize) -> Vec<bool> {
    let objects: BTreeSet<String> = dirs.iter().map(|d| object_name(d)).collect();
    let held: BTreeSet<&String> = objects
        .iter()
        .enumerate()
        .filter(|(i, _)| every > 0 && i % every == 0)
        .map(|e| e.1)
        .collect();
    dirs.iter().map(|d| held.contains(&object_name(d))).collect()
}

/// Refits the articulation head of the weights folder `weights` (as
/// `art train` writes `RUN/checkpoint/`: `model.safetensors` + `.json`,
/// `decoder.safetensors` + `.json`) on the samples of `data`, and writes a
/// weights folder to `out` (atomically): the same network and decoder with
/// the refitted head, plus `refit.json` (config and report),
/// `refit.jsonl` (one line per epoch) and `refit.png` (the held-out loss).
/// `tokens_file`: where to keep the cached tokens between refits of the
/// same weights on the same data (JSON; recomputed when it is of other
/// weights, data or split). `device` is a plain (non-autodiff) device.
pub fn refit_articulation_head(
    weights: &Path,
    data: &Path,
    out: &Path,
    cfg: &RefitConfig,
    tokens_file: Option<&Path>,
    device: &Device,
    progress: &mut dyn FnMut(&RefitProgress),
) -> Result<RefitReport, TrainError> {
    if cfg.epochs == 0 || cfg.batch == 0 {
        return Err(TrainError::Invalid("refit: epochs and batch must be at least 1".into()));
    }
    let model_path = weights.join("model.safetensors");
    let mcfg = art_model::checkpoint::load_config(&model_path)?;
    let dirs = sample_dirs(data)?;
    let held = holdout_mask(&dirs, cfg.holdout_every);
    if held.iter().all(|h| *h) || !held.iter().any(|h| *h) {
        return Err(TrainError::Invalid(format!(
            "{}: refit needs objects both to train on and to hold out ({} samples, every {}-th object held out)",
            data.display(),
            dirs.len(),
            cfg.holdout_every
        )));
    }
    // Weights with a readout keep it.
    let readout = if mcfg.readout == Readout::None { cfg.readout } else { mcfg.readout };
    let cfg = &RefitConfig { readout, ..cfg.clone() };
    // 1. The tokens: from the cache file when it is of this network, data
    // and split, else computed (and written there).
    let mut tokens =
        cache::load_or_extract(weights, &dirs, &held, cfg, tokens_file, device, progress)?;

    // 2. Train the head (and the readout) on the cache, from the jointly
    // trained weights.
    let ad = device.clone().autodiff();
    let mut model = art_model::checkpoint::load(&model_path, None, &ad)?;
    let mut head = model.articulation_head.clone();
    if !mcfg.limit_output {
        head = with_limit_output(head, &ad);
        model.config.limit_output = true;
    }
    model.config.readout = cfg.readout;
    let mcfg = model.config.clone();
    let groups = if cfg.with_readout() { state_groups(&dirs, &mcfg)? } else { vec![] };
    let readout = match (&model.readout, model.blocks.last()) {
        (Some(block), _) => Some(block.clone()),
        (None, Some(last)) if cfg.with_readout() => Some(Block::readout_from(last)),
        _ => None,
    };
    let contexts = std::mem::take(&mut tokens.contexts);
    let kv = readout.as_ref().map(|b| KeysValues::new(b, &contexts, &ad));
    drop(contexts);
    let reader = Reader { head, readout };
    let kv_groups = kv.as_ref().map(|kv| (kv, groups.as_slice()));
    let fitted = fit::fit(reader, &tokens, kv_groups, &mcfg, cfg, &ad, progress)?;

    // 3. Write the weights folder.
    let fit::Fitted { start, best, best_epoch, best_reader, lines } = fitted;
    model.articulation_head = best_reader.head;
    model.readout = best_reader.readout;
    let report = RefitReport {
        config: cfg.clone(),
        source: weights.to_path_buf(),
        train_samples: held.iter().filter(|h| !**h).count(),
        holdout_samples: held.iter().filter(|h| **h).count(),
        train_rows: tokens.train.len(),
        holdout_rows: tokens.holdout.len(),
        extract_seconds: tokens.extract_seconds,
        best_epoch,
        start,
        best,
    };
    write_refit(&model, weights, out, &report, &lines)?;
    Ok(report)
}

/// `head` with one more output, the upper limit (`ModelConfig::limit_output`),
/// appended after the existing ones: a zero column and bias, so every other
/// output is unchanged and the limit starts at `ψ(0) = ½`. The new
/// parameters are rebuilt from values, so they are leaves of their own.
fn with_limit_output(head: ArticulationHead, device: &Device) -> ArticulationHead {
    let [h, n] = head.fc2.weight.dims();
    let w: Vec<f32> = head.fc2.weight.val().into_data().iter::<f32>().collect();
    let wide: Vec<f32> = w.chunks(n).flat_map(|row| row.iter().copied().chain([0.0])).collect();
    let weight = Tensor::<2>::from_data(TensorData::new(wide, [h, n + 1]), device);
    let bias = head.fc2.bias.map(|b| {
        let mut v: Vec<f32> = b.val().into_data().iter::<f32>().collect();
        v.push(0.0);
        Param::from_tensor(Tensor::<1>::from_data(TensorData::new(v, [n + 1]), device))
    });
    ArticulationHead { fc1: head.fc1, fc2: Linear { weight: Param::from_tensor(weight), bias } }
}

fn write_refit(
    model: &ArtModel,
    weights: &Path,
    out: &Path,
    report: &RefitReport,
    lines: &[RefitEpoch],
) -> Result<(), TrainError> {
    let dir = art_core::atomic::AtomicDir::create(out)?;
    let p = dir.path();
    art_model::checkpoint::save(model, &p.join("model.safetensors"))?;
    for name in ["decoder.safetensors", "decoder.json"] {
        let from = weights.join(name);
        std::fs::copy(&from, p.join(name)).map_err(|e| art_core::Error::io(&from, e))?;
    }
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| TrainError::json(&p.join("refit.json"), e))?;
    std::fs::write(p.join("refit.json"), text).map_err(|e| art_core::Error::io(p, e))?;
    let mut log = JsonlLog::create(&p.join("refit.jsonl"))?;
    for l in lines {
        log.write(l)?;
    }
    // Epoch 0 (the starting head) has a held-out score but no training loss.
    let series = |name: &str, from: usize, v: fn(&RefitEpoch) -> f32| {
        let points = lines.iter().filter(|l| l.epoch >= from);
        art_plot::Series::new(name, points.map(|l| (l.epoch as f64, v(l) as f64)).collect())
    };
    let png = p.join("refit.png");
    art_plot::line_chart(
        &png,
        "Articulation-head refit",
        "epoch",
        "weighted articulation loss",
        &[
            series("train (mean over the epoch)", 1, |l| l.train_loss),
            series("held-out objects", 0, |l| l.holdout.total),
            series("held-out box", 0, |l| l.holdout.bbox),
        ],
        true,
    )?;
    dir.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::cache::tensor_values;
    use super::*;
    use art_model::ModelConfig;

    #[test]
    fn object_names_drop_the_sequence_suffix_only() {
        assert_eq!(object_name(Path::new("d/storage_2000000_s0")), "storage_2000000");
        assert_eq!(object_name(Path::new("d/storage_2000000_s12")), "storage_2000000");
        assert_eq!(object_name(Path::new("d/my_sample")), "my_sample");
        assert_eq!(object_name(Path::new("d/oven_s")), "oven_s");
    }

    #[test]
    fn growing_the_head_keeps_its_outputs() {
        let device = Device::flex();
        let cfg = ModelConfig { dim: 16, ..ModelConfig::tiny() };
        device.seed(3);
        let head = ArticulationHead::new(&cfg, &device);
        let x = Tensor::<2>::random([5, 16], burn::tensor::Distribution::Default, &device);
        let before = tensor_values(head.forward(x.clone()));
        let n = cfg.articulation_outputs();
        let grown = with_limit_output(head, &device);
        assert_eq!(grown.fc2.weight.dims(), [16, n + 1]);
        let after = tensor_values(grown.forward(x));
        for (r, row) in after.chunks(n + 1).enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if j < n { before[r * n + j] } else { 0.0 };
                assert!((v - want).abs() < 1e-5, "row {r} output {j}: {v} vs {want}");
            }
        }
    }

    #[test]
    fn holdout_keeps_every_sequence_of_an_object_together() {
        let dirs: Vec<PathBuf> = (0..6)
            .flat_map(|o| (0..3).map(move |s| PathBuf::from(format!("d/obj{o}_s{s}"))))
            .collect();
        let held = holdout_mask(&dirs, 3);
        for chunk in held.chunks(3) {
            assert!(chunk.iter().all(|h| *h == chunk[0]));
        }
        // Objects 0 and 3 of 6 (sorted) are held out.
        assert_eq!(held.iter().filter(|h| **h).count(), 6);
        assert!(held[0] && held[9] && !held[3]);
    }
}
