//! The training loop (paper Sec. 3.4): AdamW with (β1, β2) = (0.9, 0.95),
//! linear warm-up then cosine decay, gradient-norm clipping; per-part
//! rendering losses on random ray subsets, articulation losses; `1/β`
//! annealed linearly; resolution annealing of the supervision (half
//! resolution for the first part of the run, then full); two stages
//! (`pretrain`: rendering + box losses; `articulated`: all losses).
//!
//! Runs are robust: checkpoints (model + field decoder as safetensors,
//! optimizer state, step, RNG state, config) are written atomically every N
//! steps and at the end; `resume` continues from the last one; a non-finite
//! loss stops the run with a clear error and leaves the last good checkpoint.
//! A *light* checkpoint (the safetensors weights and `state.json` only, what
//! a session commits so that a long run grows the repository by one copy of
//! the weights, not three) resumes too: the optimizer's moments restart from
//! zero and the learning rate ramps back up over [`REWARM_STEPS`].
//! Every step appends a JSON line to `metrics.jsonl`.
//!
//! This module is the run itself; what it is made of lives beside it:
//! [`crate::config`] (the configuration and schedules), `step` (one
//! step's losses), [`crate::metrics`] (what a step measures and the
//! log), [`crate::trainable`] (the modules and their seeded
//! initialisation), [`crate::error`].

pub use crate::config::{Stage, TrainConfig};
pub use crate::error::TrainError;
pub use crate::metrics::{articulation_error, StepMetrics, StepSplit};
pub use crate::trainable::Trainable;

use crate::config::adamw;
use crate::data::{sample_dirs, TrainSample};
use crate::loader::{picks_for_step, Prefetcher};
use crate::metrics::{accumulate, scale, truncate_metrics, JsonlLog};
use crate::step::{object_losses, sync};
use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsAccumulator, GradientsParams};
use burn::store::{BurnpackStore, ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The bytes of decoded sample images the loader keeps in memory: 6 GiB,
/// about 1,000 samples with 8 extra supervision views per state at 64² (a
/// count of samples, 3,000 until session 22, grew to 18 GB once samples
/// had supervision views; this machine has 24 GB and CI runs beside
/// training).
const CACHE_BYTES: usize = 6 << 30;

/// Steps over which the learning rate ramps back up (linearly, from
/// 1/`REWARM_STEPS` of the schedule's value) after resuming from a light
/// checkpoint. AdamW's bias correction makes its first updates full-sized
/// whatever the gradients' scale, so fresh moments at a mid-schedule rate
/// would jolt the weights: the same reason the run starts with a warm-up.
pub const REWARM_STEPS: usize = 100;

/// A training run in a folder.
pub struct Trainer {
    pub cfg: TrainConfig,
    pub run: PathBuf,
    pub net: Trainable,
    optim: burn::optim::ModuleOptimizer,
    pub step: usize,
    /// Threads a step's samples are spread over (default: the cores); the
    /// step's result does not depend on it.
    pub workers: usize,
    rng: ChaCha8Rng,
    samples: Vec<PathBuf>,
    device: Device,
    loader: Prefetcher,
    /// The sample of the validation grids (default: the first of the data).
    val_sample: Option<PathBuf>,
    val_loaded: Option<TrainSample>,
    /// LPIPS (frozen, on the training device) when its loss weight is > 0.
    lpips: Option<art_lpips::Lpips>,
    /// The step a light checkpoint resumed at (fresh optimizer moments):
    /// the learning rate ramps up from there ([`REWARM_STEPS`]).
    rewarm_from: Option<usize>,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer").field("run", &self.run).field("step", &self.step).finish()
    }
}

/// The state saved beside the weights.
#[derive(Debug, Serialize, Deserialize)]
struct RunState {
    step: usize,
    rng: ChaCha8Rng,
    /// Where a light resume's learning-rate ramp started, so that a run
    /// resumed again (from a full checkpoint) inside the ramp keeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rewarm_from: Option<usize>,
}

impl Trainer {
    /// Starts a new run (or, with `resume`, continues the one in `run`).
    /// `init`: weights to start from (a pre-training checkpoint's
    /// `model.safetensors`; its `decoder.safetensors` beside it is loaded too).
    pub fn new(
        cfg: TrainConfig,
        data: &Path,
        run: &Path,
        resume: bool,
        init: Option<&Path>,
        device: Device,
    ) -> Result<Self, TrainError> {
        let mut cfg = cfg;
        if cfg.weights.free_space > 0.0 && !cfg.part_depth {
            return Err(TrainError::Invalid(
                "loss weight `free_space` needs per-part depth (`--part-depth`, `part_depth`): \
                 the term is taken where each part's own depth map is known"
                    .into(),
            ));
        }
        let ckpt = run.join("checkpoint");
        let resuming = resume;
        if resume && !ckpt.join("state.json").is_file() {
            return Err(TrainError::Invalid(format!(
                "--resume: {} has no checkpoint to continue ({} is missing); start the run \
                 without --resume",
                run.display(),
                ckpt.join("state.json").display()
            )));
        }
        if resuming {
            // A run keeps the network it started with: a preset whose
            // defaults changed since (e.g. `tiny` gaining `plane_refine`)
            // continues with the architecture its checkpoint was made with.
            let saved = art_model::checkpoint::load_config(&ckpt.join("model.safetensors"))?;
            if saved.preset != cfg.model.preset {
                return Err(TrainError::checkpoint(
                    &ckpt,
                    format!(
                        "checkpoint is of preset `{}`, the run's is `{}`",
                        saved.preset, cfg.model.preset
                    ),
                ));
            }
            cfg.model = saved;
            // ... and the field decoder it started with: its SDF prior above
            // all (a run begun on the sphere stays on it, whatever today's
            // default). Checkpoints from before `decoder.json` keep the run's.
            if let Some(field) = saved_field_config(&ckpt.join("decoder.safetensors"))? {
                cfg.field = field;
            }
        }
        cfg.model.validate().map_err(TrainError::Invalid)?;
        let samples = sample_dirs(data)?;
        std::fs::create_dir_all(run).map_err(|e| art_core::Error::io(run, e))?;
        // Seeded, under the process-wide initialisation lock.
        let net = Trainable::init(&cfg, &device)?;
        let optim = adamw(cfg.weight_decay, cfg.clip_norm);
        let loader =
            Prefetcher::new(samples.clone(), cfg.model.clone(), cfg.part_depth, CACHE_BYTES);
        let lpips = if cfg.weights.lpips > 0.0 {
            let path = art_lpips::Lpips::default_weights_path();
            Some(art_lpips::Lpips::load(&path, &device)?)
        } else {
            None
        };
        let mut t = Trainer {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            run: run.to_path_buf(),
            net,
            optim,
            step: 0,
            workers: cores(),
            samples,
            device,
            loader,
            val_sample: None,
            val_loaded: None,
            lpips,
            rewarm_from: None,
        };
        if resuming {
            t.load_checkpoint(&ckpt)?;
            // The steps run after this checkpoint (before a kill) are run
            // again: their lines go, so that each step is logged once.
            truncate_metrics(&run.join("metrics.jsonl"), t.step)?;
        } else if let Some(init) = init {
            art_model::checkpoint::load_module(&mut t.net.model, init)?;
            // The field decoder of the same checkpoint, when it is there.
            let decoder = init.with_file_name("decoder.safetensors");
            if decoder.is_file() {
                art_model::checkpoint::load_module(&mut t.net.decoder, &decoder)?;
                // ... with the SDF prior it was trained with (a sphere
                // before the box prior existed), whatever today's default.
                if let Some(field) = saved_field_config(&decoder)? {
                    t.cfg.field.prior = field.prior;
                    t.net.decoder.config.prior = field.prior;
                }
            }
        }
        let cfg_text = serde_json::to_string_pretty(&t.cfg)
            .map_err(|e| TrainError::json(&run.join("train.json"), e))?;
        std::fs::write(run.join("train.json"), cfg_text)
            .map_err(|e| art_core::Error::io(run, e))?;
        Ok(t)
    }

    /// One optimisation step; returns its metrics.
    pub fn train_step(&mut self) -> Result<StepMetrics, TrainError> {
        let start = std::time::Instant::now();
        let step = self.step;
        let (seed, batch, n) = (self.cfg.seed, self.cfg.batch, self.samples.len());
        let picks = picks_for_step(seed, step, batch, n);
        let next = (step + 1 < self.cfg.steps)
            .then(|| (step + 1, picks_for_step(seed, step + 1, batch, n)));
        let clock = std::time::Instant::now();
        let samples = self.loader.fetch(step, &picks, next)?;
        let mut split = StepSplit { data: clock.elapsed().as_secs_f64(), ..Default::default() };
        // Each sample draws from its own stream, seeded from the run's in
        // sample order, so that what a sample sees does not depend on which
        // worker runs it.
        let seeds: Vec<u64> = samples.iter().map(|_| self.rng.random()).collect();
        let b = samples.len().max(1);
        let workers = self.workers.min(samples.len()).max(1);
        let clock = std::time::Instant::now();
        let results = sample_gradients(
            &self.net,
            self.lpips.as_ref(),
            &samples,
            &seeds,
            workers,
            (&self.cfg, step, b as f64),
            &self.device,
        )?;
        let wall = clock.elapsed().as_secs_f64();
        // Summed in sample order: the same gradients whatever the workers.
        let mut sum = StepMetrics::default();
        let mut value = 0.0f32;
        let mut grads = GradientsAccumulator::<Trainable>::new();
        for r in results {
            value += r.value;
            accumulate(&mut sum, &r.metrics);
            split.transformer += r.metrics.split.transformer;
            split.render += r.metrics.split.render;
            split.losses += r.metrics.split.losses;
            split.backward += r.backward;
            grads.accumulate(&self.net, r.grads);
        }
        if !value.is_finite() {
            return Err(TrainError::NonFinite { step, value });
        }
        let grads = grads.grads();
        sync(&self.device)?;
        // The parts of the split are per-sample times summed over the
        // samples; with several workers they add up to more than the wall
        // time, so they are scaled to it.
        let compute = split.transformer + split.render + split.losses + split.backward;
        if compute > 0.0 && workers > 1 {
            let k = wall / compute;
            split.transformer *= k;
            split.render *= k;
            split.losses *= k;
            split.backward *= k;
        }
        let clock = std::time::Instant::now();
        let lr = self.cfg.lr_at(step) * rewarm_factor(self.rewarm_from, step);
        let net =
            std::mem::replace(&mut self.net, Trainable::placeholder(&self.cfg, &self.device)?);
        self.net = self.optim.step(lr, net, grads);
        sync(&self.device)?;
        split.optimizer = clock.elapsed().as_secs_f64();
        self.step += 1;
        let mut m = scale(sum, 1.0 / b as f32);
        m.split = split;
        m.step = step;
        m.lr = lr;
        m.beta = self.cfg.beta_at(step);
        m.seconds = start.elapsed().as_secs_f64();
        Ok(m)
    }

    /// Uses this sample folder for the validation grids (instead of the
    /// first sample of the training data).
    pub fn set_validation_sample(&mut self, dir: PathBuf) {
        self.val_sample = Some(dir);
        self.val_loaded = None;
    }

    /// Writes `RUN/val/step_NNNNNN.png` (see [`crate::val`]).
    pub fn write_validation(&mut self) -> Result<PathBuf, TrainError> {
        if self.val_loaded.is_none() {
            let dir = self.val_sample.clone().unwrap_or_else(|| self.samples[0].clone());
            self.val_loaded = Some(crate::data::load_sample(&dir, &self.cfg.model, false)?);
        }
        let sample = self
            .val_loaded
            .as_ref()
            .ok_or_else(|| TrainError::Invalid("no validation sample".into()))?;
        let val = self.run.join("val");
        std::fs::create_dir_all(&val).map_err(|e| art_core::Error::io(&val, e))?;
        let path = val.join(format!("step_{:06}.png", self.step));
        crate::val::write_validation_grid(&self.net, sample, &self.cfg, self.step, &path)?;
        Ok(path)
    }

    /// Runs to `cfg.steps`, checkpointing (and redrawing `loss.png` and
    /// `psnr.png`), logging every step to `metrics.jsonl`, writing a
    /// validation grid every `val_every` steps, calling `progress` after
    /// each step.
    pub fn run(&mut self, progress: &mut dyn FnMut(&StepMetrics)) -> Result<(), TrainError> {
        self.run_until(self.cfg.steps, progress)
    }

    /// As [`Trainer::run`], but stops (with a checkpoint) once `stop` steps
    /// are done, short of `cfg.steps`: the learning-rate and β schedules
    /// still span `cfg.steps`, so a run split into sessions follows the same
    /// curve as one that never stopped. A run already at or past `stop`
    /// returns at once.
    pub fn run_until(
        &mut self,
        stop: usize,
        progress: &mut dyn FnMut(&StepMetrics),
    ) -> Result<(), TrainError> {
        let end = stop.min(self.cfg.steps);
        // A run folder seeded from committed training state (parameters
        // with ids, optimizer, step, as session 6's run was) has no exported
        // weights yet; export them, so that `RUN/checkpoint` is a weights
        // folder (`art refit --weights`) even when no step is left to run.
        if self.step > 0 && !self.run.join("checkpoint").join("model.safetensors").is_file() {
            self.save_checkpoint()?;
        }
        let mut log = JsonlLog::append(&self.run.join("metrics.jsonl"))?;
        while self.step < end {
            let m = self.train_step()?;
            log.write(&m)?;
            progress(&m);
            if self.step.is_multiple_of(self.cfg.checkpoint_every) || self.step == end {
                self.save_checkpoint()?;
                log.flush()?;
                crate::curves::write_curves(&self.run)?;
            }
            if self.cfg.val_every > 0
                && (self.step.is_multiple_of(self.cfg.val_every) || self.step == self.cfg.steps)
            {
                self.write_validation()?;
            }
        }
        Ok(())
    }

    /// Writes `RUN/checkpoint/` atomically: `model.safetensors` (+ `.json`),
    /// `decoder.safetensors` (+ `.json`), `trainable.bpk` (both with parameter
    /// ids, for resuming), `optimizer.bin`, `state.json`.
    pub fn save_checkpoint(&self) -> Result<(), TrainError> {
        let dir = art_core::atomic::AtomicDir::create(self.run.join("checkpoint"))?;
        let p = dir.path();
        art_model::checkpoint::save(&self.net.model, &p.join("model.safetensors"))?;
        let mut store = SafetensorsStore::from_file(p.join("decoder.safetensors")).overwrite(true);
        self.net.decoder.save_into(&mut store).map_err(|e| TrainError::checkpoint(p, e))?;
        art_model::checkpoint::write_config(&self.cfg.field, &p.join("decoder.safetensors"))?;
        // The burnpack copy keeps the parameter ids the optimizer state is
        // keyed by; the safetensors files are the exported weights.
        let mut pack =
            BurnpackStore::from_file(p.join("trainable.bpk")).overwrite(true).auto_extension(false);
        self.net.save_into(&mut pack).map_err(|e| TrainError::checkpoint(p, e))?;
        self.optim
            .to_record()
            .save(p.join("optimizer.bin"))
            .map_err(|e| TrainError::checkpoint(p, format!("{e:?}")))?;
        let state = serde_json::to_string(&RunState {
            step: self.step,
            rng: self.rng.clone(),
            rewarm_from: self.rewarm_from,
        })
        .map_err(|e| TrainError::json(&p.join("state.json"), e))?;
        std::fs::write(p.join("state.json"), state).map_err(|e| art_core::Error::io(p, e))?;
        dir.commit()?;
        Ok(())
    }

    fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        let pack_path = dir.join("trainable.bpk");
        if pack_path.is_file() {
            // The weights go into the modules built by `new` (not fresh
            // ones, and of the checkpoint's own config), so the parameter
            // ids the optimizer record is keyed by stay the same.
            let mut pack = BurnpackStore::from_file(&pack_path).auto_extension(false);
            let r = self.net.load_from(&mut pack).map_err(|e| TrainError::checkpoint(dir, e))?;
            if !r.errors.is_empty() || !r.missing.is_empty() {
                return Err(TrainError::checkpoint(
                    dir,
                    "checkpoint tensors do not fit the run's model",
                ));
            }
        } else {
            // A light checkpoint: the exported weights.
            art_model::checkpoint::load_module(
                &mut self.net.model,
                &dir.join("model.safetensors"),
            )?;
            art_model::checkpoint::load_module(
                &mut self.net.decoder,
                &dir.join("decoder.safetensors"),
            )?;
        }
        let text = std::fs::read_to_string(dir.join("state.json"))
            .map_err(|e| art_core::Error::io(dir, e))?;
        let state: RunState = serde_json::from_str(&text)
            .map_err(|e| TrainError::json(&dir.join("state.json"), e))?;
        let optim_path = dir.join("optimizer.bin");
        // The optimizer record is keyed by the burnpack's parameter ids, so
        // it is only meaningful beside it.
        if optim_path.is_file() && pack_path.is_file() {
            let record = burn::optim::OptimizerRecord::load(&optim_path)
                .map_err(|e| TrainError::checkpoint(dir, format!("{e:?}")))?;
            let optim = std::mem::replace(&mut self.optim, AdamWConfig::new().init());
            self.optim = optim.load_record(record);
            self.rewarm_from = state.rewarm_from;
        } else {
            self.rewarm_from = Some(state.step);
        }
        self.step = state.step;
        self.rng = state.rng;
        Ok(())
    }
}

/// The field decoder's config saved beside `decoder` (its `decoder.json`),
/// or `None` where there is none. A file from before the box prior names no
/// `prior` and reads the sphere it was trained with.
fn saved_field_config(decoder: &Path) -> Result<Option<art_render::FieldConfig>, TrainError> {
    let json = decoder.with_file_name("decoder.json");
    if !json.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&json).map_err(|e| art_core::Error::io(&json, e))?;
    serde_json::from_str(&text).map(Some).map_err(|e| TrainError::json(&json, e))
}

/// The learning-rate factor after a light resume at `from`: linear from
/// 1/[`REWARM_STEPS`] to 1 over [`REWARM_STEPS`] steps; 1 otherwise.
fn rewarm_factor(from: Option<usize>, step: usize) -> f64 {
    match from {
        Some(from) if step >= from => ((step - from + 1) as f64 / REWARM_STEPS as f64).min(1.0),
        _ => 1.0,
    }
}

/// What one sample contributes to a step: its share of the loss (already
/// divided by the batch size), the gradients of that share, its metrics and
/// the time of its backward pass.
struct SampleGradients {
    value: f32,
    grads: GradientsParams,
    metrics: StepMetrics,
    backward: f64,
}

/// The cores of this machine: the default of [`Trainer::workers`].
fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The losses and gradients of every sample of a step, in sample order,
/// computed by `workers` threads (data parallelism: the flex backend runs
/// one sample's small kernels on one core, so a batch spreads over the
/// cores by samples). Each worker trains a fork of `net` (the same
/// parameters and ids on a separate autodiff graph, so the workers' graphs
/// never merge into one locked graph) and runs one backward pass per
/// sample.
fn sample_gradients(
    net: &Trainable,
    lpips: Option<&art_lpips::Lpips>,
    samples: &[std::sync::Arc<TrainSample>],
    seeds: &[u64],
    workers: usize,
    (cfg, step, batch): (&TrainConfig, usize, f64),
    device: &Device,
) -> Result<Vec<SampleGradients>, TrainError> {
    let one = |net: &Trainable,
               lpips: Option<&art_lpips::Lpips>,
               i: usize|
     -> Result<SampleGradients, TrainError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seeds[i]);
        let jittered = (cfg.frame_scale_jitter > 0.0).then(|| {
            let j = cfg.frame_scale_jitter;
            samples[i].scaled(rng.random_range(1.0 - j..=1.0 + j) as f32)
        });
        let sample = jittered.as_ref().unwrap_or(samples[i].as_ref());
        let (loss, metrics) = object_losses(net, lpips, sample, cfg, step, &mut rng, device)?;
        let loss = loss / batch;
        let value = loss.clone().into_scalar::<f32>();
        let clock = std::time::Instant::now();
        let grads = GradientsParams::from_grads(loss.backward(), net);
        sync(device)?;
        Ok(SampleGradients { value, grads, metrics, backward: clock.elapsed().as_secs_f64() })
    };
    if workers <= 1 {
        return (0..samples.len()).map(|i| one(net, lpips, i)).collect();
    }
    // Each worker takes a contiguous run of the samples; joined in order,
    // the runs give the samples' results in sample order.
    let per_worker = samples.len().div_ceil(workers);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..samples.len())
            .step_by(per_worker)
            .map(|start| {
                let net = net.clone().fork(device);
                let lpips = lpips.cloned();
                let one = &one;
                let end = (start + per_worker).min(samples.len());
                scope.spawn(move || {
                    (start..end).map(|i| one(&net, lpips.as_ref(), i)).collect::<Vec<_>>()
                })
            })
            .collect();
        let mut out = Vec::with_capacity(samples.len());
        for h in handles {
            let done =
                h.join().map_err(|_| TrainError::Invalid("a training worker panicked".into()))?;
            for r in done {
                out.push(r?);
            }
        }
        Ok(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rewarm_ramp_is_linear_and_ends_at_one() {
        assert_eq!(rewarm_factor(None, 5), 1.0);
        assert!((rewarm_factor(Some(1000), 1000) - 1.0 / REWARM_STEPS as f64).abs() < 1e-12);
        assert!((rewarm_factor(Some(1000), 1049) - 0.5).abs() < 1e-12);
        assert_eq!(rewarm_factor(Some(1000), 1000 + REWARM_STEPS - 1), 1.0);
        assert_eq!(rewarm_factor(Some(1000), 5000), 1.0);
    }
}
