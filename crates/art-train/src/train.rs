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
//! Every step appends a JSON line to `metrics.jsonl`.

use crate::data::{sample_dirs, SupervisionView, TrainSample};
use crate::loader::{picks_for_step, Prefetcher};
use crate::losses::{articulation_losses, existence_loss, LossWeights};
use art_core::JointKind;
use art_model::{ArtModel, ModelConfig};
use art_render::{render, FieldConfig, FieldDecoder, Parts, Rays, RenderOptions};
use burn::module::Module;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::store::{BurnpackStore, ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors of training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error(transparent)]
    Model(#[from] art_model::ModelError),
    #[error(transparent)]
    Render(#[from] art_render::RenderError),
    #[error("{0}")]
    Invalid(String),
    #[error("{path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    #[error(
        "step {step}: loss is {value} (not finite); stopped, the last good checkpoint is kept"
    )]
    NonFinite { step: usize, value: f32 },
}

/// Serialises "seed the device, then initialise" across threads; every
/// module initialisation in this file takes it.
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn default_lpips_crop() -> usize {
    32
}

/// Points per part and step of the eikonal term, uniform in the box.
const EIKONAL_POINTS: usize = 256;

/// Central-difference step of the eikonal term's gradient (object units):
/// about a third of a texel of a 32² plane over a unit box.
const EIKONAL_STEP: f64 = 0.01;

/// Decoded samples kept in memory by the loader (≈ 2 MB each at the tiny
/// preset's resolutions).
const CACHE_BUDGET: usize = 3000;

/// Parameters are initialised lazily, on first use: touch every one now
/// (under [`INIT_LOCK`]) so the random draws happen right after seeding.
fn materialise<M: Module>(module: &M) {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
}

/// Which stage of the paper's schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Static multi-part objects: rendering losses and box MSE only.
    Pretrain,
    /// Articulated objects: every loss.
    Articulated,
}

/// Everything a run is configured by (saved in `RUN/train.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub model: ModelConfig,
    pub field: FieldConfig,
    pub stage: Stage,
    pub steps: usize,
    /// Objects per step (their losses are averaged).
    pub batch: usize,
    /// Random rays per state and object for the rendering losses.
    pub rays_per_state: usize,
    /// Share of each state's random rays drawn among the pixels that some
    /// part covers (the rest: among all pixels); 0 in configurations
    /// written before it existed (all rays uniform over the views).
    #[serde(default)]
    pub foreground_rays: f64,
    /// Uniform samples (strata) per part along each ray.
    pub samples_per_part: usize,
    /// Importance samples per part along each ray, beyond the paper
    /// (`RenderOptions::importance_samples`); 0 in configurations written
    /// before they existed.
    #[serde(default)]
    pub importance_samples: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// Linear warm-up steps, then cosine decay to `lr · min_lr_fraction`.
    pub warmup: usize,
    pub min_lr_fraction: f64,
    pub weight_decay: f32,
    /// Gradient-norm clipping.
    pub clip_norm: f32,
    /// `1/β` goes linearly from `inv_beta_start` to `inv_beta_end`.
    pub inv_beta_start: f64,
    pub inv_beta_end: f64,
    /// Fraction of the run supervised at half resolution (resolution
    /// annealing, the paper's 128 → 256 scaled to the preset).
    pub low_res_fraction: f64,
    /// Probability that a step runs all slots and trains the existence logit.
    pub all_slots_probability: f64,
    pub weights: LossWeights,
    pub seed: u64,
    /// Checkpoint every this many steps (and at the end).
    pub checkpoint_every: usize,
    /// Side of the square crop (pixels of the supervision images, at least
    /// LPIPS' 31) for the LPIPS loss.
    #[serde(default = "default_lpips_crop")]
    pub lpips_crop: usize,
    /// Write a validation grid every this many steps (0: never).
    #[serde(default)]
    pub val_every: usize,
    /// Detach the renders from the graph (a control for tests: nothing
    /// learns from the rendering losses then). Off in real runs, and then
    /// not written to train.json.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub cut_render_gradients: bool,
}

impl TrainConfig {
    /// Defaults for a preset and stage.
    pub fn new(model: ModelConfig, stage: Stage, steps: usize) -> Self {
        let field = FieldConfig::from_model(&model);
        TrainConfig {
            model,
            field,
            stage,
            steps,
            batch: 2,
            rays_per_state: 512,
            foreground_rays: 0.8,
            samples_per_part: 32,
            importance_samples: 32,
            lr: 4e-4,
            warmup: (steps / 20).clamp(1, 500),
            min_lr_fraction: 0.05,
            weight_decay: 0.05,
            clip_norm: 1.0,
            inv_beta_start: 20.0,
            inv_beta_end: 200.0,
            low_res_fraction: 0.3,
            all_slots_probability: 0.2,
            weights: LossWeights::default(),
            seed: 0,
            checkpoint_every: 100,
            val_every: 0,
            lpips_crop: default_lpips_crop(),
            cut_render_gradients: false,
        }
    }

    /// Learning rate at `step` (0-based): warm-up then cosine.
    pub fn lr_at(&self, step: usize) -> f64 {
        if step < self.warmup {
            return self.lr * (step + 1) as f64 / self.warmup as f64;
        }
        let span = (self.steps.saturating_sub(self.warmup)).max(1) as f64;
        let p = ((step - self.warmup) as f64 / span).min(1.0);
        let min = self.lr * self.min_lr_fraction;
        min + (self.lr - min) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
    }

    /// How the run renders at `step` (its samples and `β`) on `background`.
    pub fn render_options(
        &self,
        step: usize,
        background: [f32; 3],
        sampling: art_render::Sampling,
    ) -> RenderOptions {
        RenderOptions {
            samples_per_part: self.samples_per_part,
            importance_samples: self.importance_samples,
            beta: self.beta_at(step),
            background,
            sampling,
            ..Default::default()
        }
    }

    /// `β` at `step`: `1/β` linear from start to end over the run.
    pub fn beta_at(&self, step: usize) -> f64 {
        let p = step as f64 / self.steps.max(1) as f64;
        1.0 / (self.inv_beta_start + (self.inv_beta_end - self.inv_beta_start) * p.min(1.0))
    }
}

/// The trainable modules: the network and the field decoder.
#[derive(Module, Debug)]
pub struct Trainable {
    pub model: ArtModel,
    pub decoder: FieldDecoder,
}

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

/// Rays and per-part targets of one state of one object.
struct RayBatch {
    rays: Vec<art_core::Ray>,
    /// `[P][N]` RGB on the background and alpha.
    rgb: Vec<Vec<[f32; 3]>>,
    alpha: Vec<Vec<f32>>,
}

/// Random rays of state `t`: `n` (view, pixel) picks among the state's
/// supervision views at `1/factor` resolution; targets are the per-part
/// images box-filtered over each `factor × factor` block. A share
/// `foreground` of the picks (rounded) is drawn among the blocks that some
/// part covers, the rest among all blocks: the rendering losses then see
/// the object, not mostly the background (beyond the paper, which does not
/// say how its rays are drawn).
fn pick_rays(
    sample: &TrainSample,
    t: usize,
    n: usize,
    factor: usize,
    foreground: f64,
    rng: &mut ChaCha8Rng,
) -> Option<RayBatch> {
    let views: Vec<&SupervisionView> = sample.supervision.iter().filter(|v| v.state == t).collect();
    if views.is_empty() {
        return None;
    }
    let p = sample.parts;
    let bg = sample.background;
    // (view, block x, block y) of every block with any part in it
    let covered: Vec<(usize, usize, usize)> = if foreground > 0.0 {
        let mut list = vec![];
        for (vi, v) in views.iter().enumerate() {
            let (bw, bh) = ((v.width / factor).max(1), (v.height / factor).max(1));
            for by in 0..bh {
                for bx in 0..bw {
                    let any = (0..factor * factor).any(|d| {
                        let (x, y) = (bx * factor + d % factor, by * factor + d / factor);
                        x < v.width
                            && y < v.height
                            && v.parts.iter().any(|part| part[y * v.width + x][3] > 0.0)
                    });
                    if any {
                        list.push((vi, bx, by));
                    }
                }
            }
        }
        list
    } else {
        vec![]
    };
    let n_fg = if covered.is_empty() {
        0
    } else {
        (foreground.clamp(0.0, 1.0) * n as f64).round() as usize
    };
    let mut out = RayBatch {
        rays: Vec::with_capacity(n),
        rgb: vec![Vec::with_capacity(n); p],
        alpha: vec![Vec::with_capacity(n); p],
    };
    for i in 0..n {
        let (v, bx, by) = if i < n_fg {
            let (vi, bx, by) = covered[rng.random_range(0..covered.len())];
            (views[vi], bx, by)
        } else {
            let v = views[rng.random_range(0..views.len())];
            let (bw, bh) = ((v.width / factor).max(1), (v.height / factor).max(1));
            (v, rng.random_range(0..bw), rng.random_range(0..bh))
        };
        let (px, py) = ((bx as f64 + 0.5) * factor as f64, (by as f64 + 0.5) * factor as f64);
        out.rays.push(v.camera.ray_through(px, py));
        for k in 0..p {
            let (mut c, mut a) = ([0.0f32; 3], 0.0f32);
            let mut count = 0.0f32;
            for dy in 0..factor {
                for dx in 0..factor {
                    let (x, y) = (bx * factor + dx, by * factor + dy);
                    if x < v.width && y < v.height {
                        let texel = v.parts[k][y * v.width + x];
                        for ch in 0..3 {
                            c[ch] += texel[ch] * texel[3] + bg[ch] * (1.0 - texel[3]);
                        }
                        a += texel[3];
                        count += 1.0;
                    }
                }
            }
            out.rgb[k].push(c.map(|x| x / count.max(1.0)));
            out.alpha[k].push(a / count.max(1.0));
        }
    }
    Some(out)
}

/// The ground-truth joint kind of each part: the renderer poses part `k`
/// with the predicted axis and motion but the true type (teacher forcing,
/// as the losses compare against the true motion).
pub(crate) fn joint_kinds(sample: &TrainSample) -> Vec<Option<JointKind>> {
    sample
        .targets
        .motion
        .iter()
        .map(|m| m.map(|c| if c == 1 { JointKind::Revolute } else { JointKind::Prismatic }))
        .collect()
}

/// A square `c × c` crop of one supervision view of state `t`, around a
/// random foreground pixel (clamped inside the image): its rays and, per
/// part, the target RGB on the background, `[P][c·c]` row-major.
struct Crop {
    rays: Vec<art_core::Ray>,
    rgb: Vec<Vec<[f32; 3]>>,
}

fn pick_crop(sample: &TrainSample, t: usize, c: usize, rng: &mut ChaCha8Rng) -> Option<Crop> {
    let views: Vec<&SupervisionView> = sample.supervision.iter().filter(|v| v.state == t).collect();
    if views.is_empty() {
        return None;
    }
    let v = views[rng.random_range(0..views.len())];
    if v.width < c || v.height < c {
        return None;
    }
    let foreground: Vec<usize> =
        (0..v.width * v.height).filter(|&i| v.parts.iter().any(|p| p[i][3] > 0.5)).collect();
    let centre = if foreground.is_empty() {
        rng.random_range(0..v.width * v.height)
    } else {
        foreground[rng.random_range(0..foreground.len())]
    };
    let x0 = (centre % v.width).saturating_sub(c / 2).min(v.width - c);
    let y0 = (centre / v.width).saturating_sub(c / 2).min(v.height - c);
    let bg = sample.background;
    let mut crop = Crop {
        rays: Vec::with_capacity(c * c),
        rgb: vec![Vec::with_capacity(c * c); sample.parts],
    };
    for y in y0..y0 + c {
        for x in x0..x0 + c {
            crop.rays.push(v.camera.ray_through(x as f64 + 0.5, y as f64 + 0.5));
            for (k, part) in v.parts.iter().enumerate() {
                let px = part[y * v.width + x];
                crop.rgb[k].push(std::array::from_fn(|ch| px[ch] * px[3] + bg[ch] * (1.0 - px[3])));
            }
        }
    }
    Some(crop)
}

/// The LPIPS loss (paper Sec. 3.4, "Training objectives") of one crop: every
/// part rendered alone over the crop against its per-part image, LPIPS
/// averaged over the parts.
#[allow(clippy::too_many_arguments)]
fn lpips_crop_loss(
    lpips: &art_lpips::Lpips,
    net: &Trainable,
    out: &art_model::ModelOutput,
    sample: &TrainSample,
    cfg: &TrainConfig,
    options: &RenderOptions,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<Option<Tensor<1>>, TrainError> {
    let c = cfg.lpips_crop.max(art_lpips::MIN_SIZE);
    let t = rng.random_range(0..net.model.config.states);
    let Some(crop) = pick_crop(sample, t, c, rng) else { return Ok(None) };
    let p = sample.parts;
    let parts = Parts::from_model_output(out, t, joint_kinds(sample))?;
    let r = render(&net.decoder, &parts, &Rays::from_core(&crop.rays, device), options)?;
    let mut rgb = r.parts.rgb.reshape([p, c, c, 3]).permute([0, 3, 1, 2]);
    if cfg.cut_render_gradients {
        rgb = rgb.detach();
    }
    let target: Vec<f32> = crop.rgb.iter().flatten().flatten().copied().collect();
    let target =
        Tensor::<4>::from_data(TensorData::new(target, [p, c, c, 3]), device).permute([0, 3, 1, 2]);
    Ok(Some(lpips.forward(rgb, target).mean().reshape([1])))
}

/// One optimisation step's losses for one object (a scalar tensor) and its
/// metrics.
fn object_losses(
    net: &Trainable,
    lpips: Option<&art_lpips::Lpips>,
    sample: &TrainSample,
    cfg: &TrainConfig,
    step: usize,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<(Tensor<1>, StepMetrics), TrainError> {
    let mcfg = &net.model.config;
    let articulated = cfg.stage == Stage::Articulated;
    let p = sample.parts;
    let all_slots = articulated && p < mcfg.slots && rng.random_bool(cfg.all_slots_probability);
    let run_slots = if all_slots { mcfg.slots } else { p };
    let mut split = StepSplit::default();
    let clock = std::time::Instant::now();
    let full = net.model.forward(&sample.views, run_slots)?;
    sync(device)?;
    split.transformer = clock.elapsed().as_secs_f64();
    let clock = std::time::Instant::now();
    let out = if all_slots {
        art_model::ModelOutput {
            planes: full.planes.clone().narrow(0, 0, p),
            articulation: full.articulation.first(p),
        }
    } else {
        full.clone()
    };
    let w = &cfg.weights;
    let zero = || Tensor::<1>::zeros([1], device);
    // Rendering losses, per part, on random rays of every state.
    let factor = if (step as f64) < cfg.low_res_fraction * cfg.steps as f64 { 2 } else { 1 };
    let kinds = joint_kinds(sample);
    let sampling = art_render::Sampling::Stratified { seed: rng.random() };
    let options = cfg.render_options(step, sample.background, sampling);
    let (mut rgb_loss, mut mask_loss) = (zero(), zero());
    let mut states = 0usize;
    for t in 0..mcfg.states {
        let Some(batch) =
            pick_rays(sample, t, cfg.rays_per_state, factor, cfg.foreground_rays, rng)
        else {
            continue;
        };
        let n = batch.rays.len();
        let parts = Parts::from_model_output(&out, t, kinds.clone())?;
        let r = render(&net.decoder, &parts, &Rays::from_core(&batch.rays, device), &options)?;
        let (mut rgb, mut opacity) = (r.parts.rgb, r.parts.opacity);
        if cfg.cut_render_gradients {
            rgb = rgb.detach();
            opacity = opacity.detach();
        }
        let target_rgb: Vec<f32> = batch.rgb.iter().flatten().flatten().copied().collect();
        let target_a: Vec<f32> = batch.alpha.iter().flatten().copied().collect();
        let target_rgb = Tensor::<3>::from_data(TensorData::new(target_rgb, [p, n, 3]), device);
        let target_a = Tensor::<2>::from_data(TensorData::new(target_a, [p, n]), device);
        rgb_loss = rgb_loss + (rgb - target_rgb).powf_scalar(2.0).mean().reshape([1]);
        mask_loss = mask_loss + (opacity - target_a).powf_scalar(2.0).mean().reshape([1]);
        states += 1;
    }
    if states > 0 {
        rgb_loss = rgb_loss / states as f64;
        mask_loss = mask_loss / states as f64;
    }
    let lpips_loss = match lpips {
        Some(l) if w.lpips > 0.0 => {
            lpips_crop_loss(l, net, &out, sample, cfg, &options, rng, device)?.unwrap_or_else(zero)
        }
        _ => zero(),
    };
    let eikonal = if w.eikonal > 0.0 {
        crate::losses::eikonal_loss(
            &net.decoder,
            out.planes.clone(),
            out.articulation.center.clone(),
            out.articulation.size.clone(),
            EIKONAL_POINTS,
            EIKONAL_STEP,
            rng,
        )
    } else {
        zero()
    };
    sync(device)?;
    split.render = clock.elapsed().as_secs_f64();
    let clock = std::time::Instant::now();
    let a = articulation_losses(&out.articulation, &sample.targets, articulated, device);
    let existence = if all_slots {
        existence_loss(full.articulation.existence.clone(), p, device)
    } else {
        zero()
    };
    let total = rgb_loss.clone() * w.rgb
        + mask_loss.clone() * w.mask
        + lpips_loss.clone() * w.lpips
        + a.weighted(w)
        + existence.clone() * w.existence
        + eikonal.clone() * w.eikonal;
    let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
    let rgb_mse = scalar(&rgb_loss);
    let metrics = StepMetrics {
        step,
        loss: scalar(&total),
        rgb: rgb_mse,
        mask: scalar(&mask_loss),
        motion: scalar(&a.motion),
        bbox: scalar(&a.bbox),
        giou: scalar(&a.giou),
        axis: scalar(&a.axis),
        pivot: scalar(&a.pivot),
        dynamics: scalar(&a.dynamics),
        existence: scalar(&existence),
        limit: scalar(&a.limit),
        eikonal: scalar(&eikonal),
        lpips: scalar(&lpips_loss),
        psnr: -10.0 * rgb_mse.max(1e-10).log10(),
        articulation_error: articulation_error(&out, sample),
        ..Default::default()
    };
    split.losses = clock.elapsed().as_secs_f64();
    Ok((total, StepMetrics { split, ..metrics }))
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

/// A training run in a folder.
pub struct Trainer {
    pub cfg: TrainConfig,
    pub run: PathBuf,
    pub net: Trainable,
    optim: burn::optim::ModuleOptimizer,
    pub step: usize,
    rng: ChaCha8Rng,
    samples: Vec<PathBuf>,
    device: Device,
    loader: Prefetcher,
    /// The sample of the validation grids (default: the first of the data).
    val_sample: Option<PathBuf>,
    val_loaded: Option<TrainSample>,
    /// LPIPS (frozen, on the training device) when its loss weight is > 0.
    lpips: Option<art_lpips::Lpips>,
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
}

fn ck_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: art_model::checkpoint::first_line(&e.to_string()),
    }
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
                return Err(ck_err(
                    &ckpt,
                    format!(
                        "checkpoint is of preset `{}`, the run's is `{}`",
                        saved.preset, cfg.model.preset
                    ),
                ));
            }
            cfg.model = saved;
        }
        cfg.model.validate().map_err(TrainError::Invalid)?;
        let samples = sample_dirs(data)?;
        if samples.is_empty() {
            return Err(TrainError::Invalid(format!(
                "{}: no dataset samples (folders with transforms.json and gt/parts.json)",
                data.display()
            )));
        }
        std::fs::create_dir_all(run).map_err(|e| art_core::Error::io(run, e))?;
        // The device's random stream is shared by the whole process: seed it
        // and initialise under one lock, so that runs started concurrently
        // (tests, tools) still get the weights their seed gives.
        let net = {
            let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            device.seed(cfg.seed);
            let net = Trainable {
                model: ArtModel::new(&cfg.model, &device)?,
                decoder: cfg.field.init(&device),
            };
            materialise(&net);
            net
        };
        let optim = AdamWConfig::new()
            .with_beta_1(0.9)
            .with_beta_2(0.95)
            .with_weight_decay(cfg.weight_decay)
            .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.clip_norm)))
            .init();
        let loader = Prefetcher::new(samples.clone(), cfg.model.clone(), CACHE_BUDGET);
        let lpips = if cfg.weights.lpips > 0.0 {
            let path = art_lpips::Lpips::default_weights_path();
            Some(art_lpips::Lpips::load(&path, &device).map_err(|e| ck_err(&path, e))?)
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
            samples,
            device,
            loader,
            val_sample: None,
            val_loaded: None,
            lpips,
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
            }
        }
        let cfg_text = serde_json::to_string_pretty(&t.cfg).map_err(|e| ck_err(run, e))?;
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
        let mut total: Option<Tensor<1>> = None;
        let mut sum = StepMetrics::default();
        for sample in &samples {
            let (loss, m) = object_losses(
                &self.net,
                self.lpips.as_ref(),
                sample,
                &self.cfg,
                step,
                &mut self.rng,
                &self.device,
            )?;
            total = Some(match total {
                None => loss,
                Some(t) => t + loss,
            });
            accumulate(&mut sum, &m);
            split.transformer += m.split.transformer;
            split.render += m.split.render;
            split.losses += m.split.losses;
        }
        let b = samples.len().max(1) as f32;
        let total = total.ok_or_else(|| TrainError::Invalid("empty batch".into()))? / b as f64;
        let value = total.clone().into_scalar::<f32>();
        if !value.is_finite() {
            return Err(TrainError::NonFinite { step, value });
        }
        let clock = std::time::Instant::now();
        let grads = total.backward();
        let grads = GradientsParams::from_grads(grads, &self.net);
        sync(&self.device)?;
        split.backward = clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        let lr = self.cfg.lr_at(step);
        let net = std::mem::replace(&mut self.net, placeholder(&self.cfg, &self.device)?);
        self.net = self.optim.step(lr, net, grads);
        sync(&self.device)?;
        split.optimizer = clock.elapsed().as_secs_f64();
        self.step += 1;
        let mut m = scale(sum, 1.0 / b);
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
            self.val_loaded = Some(crate::data::load_sample(&dir, &self.cfg.model)?);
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
        // with ids, optimizer, step: `weights/tiny/resume`) has no exported
        // weights yet; export them, so that `RUN/checkpoint` is a weights
        // folder (`art refit --weights`) even when no step is left to run.
        if self.step > 0 && !self.run.join("checkpoint").join("model.safetensors").is_file() {
            self.save_checkpoint()?;
        }
        let log_path = self.run.join("metrics.jsonl");
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| art_core::Error::io(&log_path, e))?;
        while self.step < end {
            let m = self.train_step()?;
            let line = serde_json::to_string(&m).map_err(|e| ck_err(&log_path, e))?;
            writeln!(log, "{line}").map_err(|e| art_core::Error::io(&log_path, e))?;
            progress(&m);
            if self.step.is_multiple_of(self.cfg.checkpoint_every) || self.step == end {
                self.save_checkpoint()?;
                log.flush().map_err(|e| art_core::Error::io(&log_path, e))?;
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
        self.net.decoder.save_into(&mut store).map_err(|e| ck_err(p, e))?;
        art_model::checkpoint::write_config(&self.cfg.field, &p.join("decoder.safetensors"))?;
        // The burnpack copy keeps the parameter ids the optimizer state is
        // keyed by; the safetensors files are the exported weights.
        let mut pack =
            BurnpackStore::from_file(p.join("trainable.bpk")).overwrite(true).auto_extension(false);
        self.net.save_into(&mut pack).map_err(|e| ck_err(p, e))?;
        self.optim
            .to_record()
            .save(p.join("optimizer.bin"))
            .map_err(|e| ck_err(p, format!("{e:?}")))?;
        let state = serde_json::to_string(&RunState { step: self.step, rng: self.rng.clone() })
            .map_err(|e| ck_err(p, e))?;
        std::fs::write(p.join("state.json"), state).map_err(|e| art_core::Error::io(p, e))?;
        dir.commit()?;
        Ok(())
    }

    fn load_checkpoint(&mut self, dir: &Path) -> Result<(), TrainError> {
        // The weights go into the modules built by `new` (not fresh ones,
        // and of the checkpoint's own config), so the parameter ids the
        // optimizer record is keyed by stay the same.
        let mut pack = BurnpackStore::from_file(dir.join("trainable.bpk")).auto_extension(false);
        let r = self.net.load_from(&mut pack).map_err(|e| ck_err(dir, e))?;
        if !r.errors.is_empty() || !r.missing.is_empty() {
            return Err(ck_err(dir, "checkpoint tensors do not fit the run's model"));
        }
        let record = burn::optim::OptimizerRecord::load(dir.join("optimizer.bin"))
            .map_err(|e| ck_err(dir, format!("{e:?}")))?;
        let optim = std::mem::replace(&mut self.optim, AdamWConfig::new().init());
        self.optim = optim.load_record(record);
        let text = std::fs::read_to_string(dir.join("state.json"))
            .map_err(|e| art_core::Error::io(dir, e))?;
        let state: RunState = serde_json::from_str(&text).map_err(|e| ck_err(dir, e))?;
        self.step = state.step;
        self.rng = state.rng;
        Ok(())
    }
}

/// Keeps the lines of `metrics.jsonl` for steps before `step` (and any line
/// it cannot read as a step, which it leaves for the reader to report).
fn truncate_metrics(path: &Path, step: usize) -> Result<(), TrainError> {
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

/// Waits for the device's queued work (for the step's time split).
fn sync(device: &Device) -> Result<(), TrainError> {
    device.sync().map_err(|e| TrainError::Invalid(format!("device sync: {e:?}")))
}

fn placeholder(cfg: &TrainConfig, device: &Device) -> Result<Trainable, TrainError> {
    // A minimal stand-in while the optimizer consumes the real modules
    // (initialised under the lock: it draws from the device's stream too).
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

impl StepMetrics {
    /// The per-object values that a batch averages, in one list (so adding a
    /// metric means adding it here once).
    fn averaged_mut(&mut self) -> [&mut f32; 15] {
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
            &mut self.lpips,
            &mut self.psnr,
            &mut self.articulation_error,
        ]
    }
}

fn accumulate(sum: &mut StepMetrics, m: &StepMetrics) {
    let mut m = m.clone();
    for (s, v) in sum.averaged_mut().into_iter().zip(m.averaged_mut()) {
        *s += *v;
    }
}

fn scale(mut m: StepMetrics, k: f32) -> StepMetrics {
    for v in m.averaged_mut() {
        *v *= k;
    }
    m
}
