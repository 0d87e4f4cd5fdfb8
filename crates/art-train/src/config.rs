//! How a run is configured and scheduled (paper Sec. 3.4): the stage, the
//! [`TrainConfig`] saved in `RUN/train.json`, the learning-rate schedule
//! (linear warm-up, then cosine decay: [`WarmupCosine`], shared with the
//! refit), the `1/β` annealing, and the AdamW optimiser of training and of
//! the refit ([`adamw`]).

use crate::losses::LossWeights;
use art_model::ModelConfig;
use art_render::{FieldConfig, RenderOptions};
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamWConfig, ModuleOptimizer};
use serde::{Deserialize, Serialize};

fn default_free_space_margin() -> f64 {
    0.05
}

fn default_lpips_crop() -> usize {
    32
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
    /// Supervise each part's depth in its own render, where the sample has
    /// per-part depth maps (`partdepth/`), instead of only where it is the
    /// composite's nearest surface. Off by default: one object fits much
    /// better with it (+2.1 dB on novel views in 1,500 steps), seven at once
    /// a little worse (−0.5 dB; docs/experiments.md, "Per-part depth").
    #[serde(default)]
    pub part_depth: bool,
    /// How far in front of each part's nearest known surface around a ray
    /// the free-space term (`weights.free_space`) begins, in object units
    /// (0.05: 0.02 cost the fit 1.4 dB on novel views; docs/experiments.md,
    /// "Free space").
    #[serde(default = "default_free_space_margin")]
    pub free_space_margin: f64,
    /// Half-width of the frame's scale jitter (beyond the paper): each
    /// sample of a step is seen in an object frame scaled by a factor drawn
    /// uniformly from `[1 − j, 1 + j]` (cameras, boxes, pivots, travel and
    /// depths alike, [`crate::data::TrainSample::scaled`]), so that the
    /// network reads the object's size from the cameras rather than
    /// assuming radius 1: `art reconstruct`'s estimated frames are off in
    /// scale by a few per cent (issue 28). 0 (the default) leaves the
    /// samples as generated.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub frame_scale_jitter: f64,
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

fn is_zero(x: &f64) -> bool {
    *x == 0.0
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
            part_depth: false,
            free_space_margin: default_free_space_margin(),
            frame_scale_jitter: 0.0,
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

    /// The run's learning-rate schedule: `warmup` steps of linear warm-up
    /// to `lr`, then a cosine decay to `lr · min_lr_fraction` at `steps`.
    pub fn lr_schedule(&self) -> WarmupCosine {
        WarmupCosine {
            peak: self.lr,
            floor: self.min_lr_fraction,
            warmup: self.warmup,
            steps: self.steps,
            form: CosineForm::Interpolate,
        }
    }

    /// Learning rate at `step` (0-based): warm-up then cosine.
    pub fn lr_at(&self, step: usize) -> f64 {
        self.lr_schedule().at(step)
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

pub use art_model::schedule::{CosineForm, WarmupCosine};

/// The optimiser of training and of the refit (paper Sec. 3.4): AdamW with
/// (β1, β2) = (0.9, 0.95), weight decay `weight_decay`, and the gradients
/// clipped to norm `clip_norm`.
pub fn adamw(weight_decay: f32, clip_norm: f32) -> ModuleOptimizer {
    AdamWConfig::new()
        .with_beta_1(0.9)
        .with_beta_2(0.95)
        .with_weight_decay(weight_decay)
        .with_grad_clipping(Some(GradientClippingConfig::Norm(clip_norm)))
        .init()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `TrainConfig::lr_at` as it was written before the shared schedule.
    fn training_lr(cfg: &TrainConfig, step: usize) -> f64 {
        if step < cfg.warmup {
            return cfg.lr * (step + 1) as f64 / cfg.warmup as f64;
        }
        let span = (cfg.steps.saturating_sub(cfg.warmup)).max(1) as f64;
        let p = ((step - cfg.warmup) as f64 / span).min(1.0);
        let min = cfg.lr * cfg.min_lr_fraction;
        min + (cfg.lr - min) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
    }

    /// The refit's learning rate as it was written inline before.
    fn refit_lr(lr: f64, step: usize, total_steps: usize) -> f64 {
        let progress_frac = (step as f64 / total_steps as f64).min(1.0);
        lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * progress_frac).cos()))
    }

    #[test]
    fn the_training_schedule_keeps_its_values_bit_for_bit() {
        for (steps, warmup, lr) in [(1, 1, 4e-4), (40, 2, 4e-4), (1000, 50, 3e-4), (7, 0, 1e-3)] {
            let cfg = TrainConfig {
                warmup,
                lr,
                ..TrainConfig::new(ModelConfig::tiny(), Stage::Pretrain, steps)
            };
            for step in 0..steps + 5 {
                assert_eq!(cfg.lr_at(step).to_bits(), training_lr(&cfg, step).to_bits(), "{step}");
            }
        }
    }

    #[test]
    fn the_refit_schedule_keeps_its_values_bit_for_bit() {
        for (total, lr) in [(1, 1e-3), (60, 1e-3), (1234, 3e-4), (977, 0.0123)] {
            let s = WarmupCosine {
                peak: lr,
                floor: 0.05,
                warmup: 0,
                steps: total,
                form: CosineForm::Scale,
            };
            for step in 0..total + 3 {
                assert_eq!(s.at(step).to_bits(), refit_lr(lr, step, total).to_bits(), "{step}");
            }
        }
    }

    #[test]
    fn the_two_forms_are_the_same_schedule() {
        let f = |form| WarmupCosine { peak: 1e-3, floor: 0.05, warmup: 10, steps: 100, form };
        for step in 0..110 {
            let (a, b) = (f(CosineForm::Interpolate).at(step), f(CosineForm::Scale).at(step));
            assert!((a - b).abs() <= 1e-15, "{step}: {a} vs {b}");
        }
        assert!((f(CosineForm::Interpolate).at(0) - 1e-4).abs() < 1e-18);
        assert!((f(CosineForm::Scale).at(200) - 5e-5).abs() < 1e-18);
    }
}
