//! `art train`: train ART on a generated dataset (or continue a run with
//! --resume); writes RUN/checkpoint/, RUN/metrics.jsonl, RUN/train.json and
//! the validation grids.

use super::common::{progress_bar, set_loss_weights};
use anyhow::{bail, Result};
use art_core::atomic::claim_growing_folder;
use std::path::PathBuf;

/// Arguments of `art train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model preset.
    #[arg(long, value_enum, default_value_t = crate::args::Preset::Tiny)]
    pub preset: crate::args::Preset,
    /// Dataset folder (sample folders from `art generate`).
    #[arg(long)]
    pub data: PathBuf,
    /// Total optimisation steps (the learning-rate and β schedules span them).
    #[arg(long, default_value_t = 1000, value_parser = crate::args::at_least_one::<usize>())]
    pub steps: usize,
    /// Stop (with a checkpoint) after this many steps, short of --steps: for
    /// a run split across sessions; continue it later with --resume.
    #[arg(long)]
    pub stop_at: Option<usize>,
    /// Training stage.
    #[arg(long, value_enum, default_value_t = crate::args::Stage::Articulated)]
    pub stage: crate::args::Stage,
    /// Start from these model weights (a pre-training checkpoint's model.safetensors, or a weights folder's; the decoder.safetensors beside it is loaded too, and the network is the one of the model.json beside it, whatever --preset says).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Objects per step.
    #[arg(long, default_value_t = 2, value_parser = crate::args::at_least_one::<usize>())]
    pub batch: usize,
    /// Random rays per state and object.
    #[arg(long, default_value_t = 512, value_parser = crate::args::at_least_one::<usize>())]
    pub rays: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = 4e-4, value_parser = crate::args::positive)]
    pub lr: f64,
    /// Checkpoint every this many steps.
    #[arg(long, default_value_t = 100, value_parser = crate::args::at_least_one::<usize>())]
    pub checkpoint_every: usize,
    /// Write a validation grid (RUN/val/step_N.png) every this many steps (0: never).
    #[arg(long, default_value_t = 500)]
    pub val_every: usize,
    /// Sample folder for the validation grids (default: the first training sample).
    #[arg(long)]
    pub val: Option<PathBuf>,
    /// Loss weights to change, e.g. `motion=0.5,bbox=2` (names: rgb, mask,
    /// lpips, motion, bbox, giou, axis, pivot, dynamics, existence, limit,
    /// eikonal, depth, free_space; free_space needs --part-depth).
    #[arg(long, value_delimiter = ',')]
    pub loss_weights: Vec<String>,
    /// Supervise each part's depth in its own render, where the samples have
    /// per-part depth maps (`partdepth/`), not only where the part is the
    /// nearest surface: one object fits much better, several at once a
    /// little worse (docs/experiments.md, "Per-part depth").
    #[arg(long)]
    pub part_depth: bool,
    /// Show every sample in an object frame scaled by a random factor in
    /// [1 − J, 1 + J] (cameras, boxes, joints and depths alike), so that
    /// the network learns to read the object's size from the cameras
    /// (default 0: as generated).
    #[arg(long, default_value_t = 0.0, value_parser = crate::args::half_width)]
    pub frame_scale_jitter: f64,
    /// Continue trained weights (with --init): `β` at its final value from
    /// the first step and no half-resolution phase, instead of annealing
    /// both again from the start of the schedule.
    #[arg(long)]
    pub fine_tune: bool,
    /// Upsampling of each plane's grid of tokens (the preset's; `tiny`'s 8
    /// makes 32² planes): 16 gives 64² planes, which fit one object better
    /// and several at once no better (docs/experiments.md, "Plane
    /// resolution"). A new run only: --resume keeps the run's network.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub plane_upsample: Option<u32>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where training runs (wgpu needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value_t = crate::args::Device::Cpu)]
    pub device: crate::args::Device,
    /// Run folder: checkpoint/, metrics.jsonl, train.json. A new run needs a
    /// new or empty folder; --resume continues the run already in it. It may
    /// not be or hold --data, --val or --init, and one run is written by one
    /// art process at a time.
    #[arg(short, long)]
    pub out: PathBuf,
}

/// `art train`; a run that writes no checkpoint (it failed before its
/// first, or `--stop-at 0` left it no step to run) leaves no run folder
/// behind (when it made the folder), so the same command can start it later.
pub fn run(args: Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = [Some(&args.data), args.val.as_ref(), args.init.as_ref()]
        .into_iter()
        .flatten()
        .map(|p| p.as_path())
        .collect();
    let _claim = claim_growing_folder(&args.out, &inputs)?;
    if args.resume && args.plane_upsample.is_some() {
        bail!("--plane-upsample: a resumed run keeps the network it started with; drop the flag");
    }
    if !args.resume && std::fs::read_dir(&args.out).is_ok_and(|mut e| e.next().is_some()) {
        let hint = if args.out.join("checkpoint").join("state.json").is_file() {
            "a training run; continue it with --resume, or name a new or empty folder"
        } else if args.out.join("train.json").is_file() {
            "a training run with no checkpoint yet (stopped before its first); remove it, or \
             name a new or empty folder"
        } else {
            "files; a new run needs a new or empty folder (--resume continues a run)"
        };
        bail!("{}: already holds {hint}", args.out.display());
    }
    crate::bundled::install_lpips()?;
    let (out, created) = (args.out.clone(), !args.out.exists());
    let result = run_training(args);
    if created && !out.join("checkpoint").exists() {
        let _ = std::fs::remove_dir_all(&out);
    }
    result
}

fn run_training(a: Args) -> Result<()> {
    use art_train::train::{Stage, TrainConfig, Trainer};
    // A start from other weights takes their network (model.json beside
    // them: a refitted model's heads differ from the preset's).
    let mut model = match &a.init {
        Some(init) if art_model::checkpoint::config_path(init).is_file() => {
            art_model::checkpoint::load_config(init)?
        }
        _ => a.preset.config(),
    };
    if let Some(u) = a.plane_upsample {
        model.plane_upsample = u as usize;
    }
    let stage = Stage::from(a.stage);
    let mut cfg = TrainConfig::new(model, stage, a.steps);
    cfg.batch = a.batch;
    cfg.rays_per_state = a.rays;
    cfg.lr = a.lr;
    cfg.seed = a.seed;
    cfg.checkpoint_every = a.checkpoint_every;
    cfg.val_every = a.val_every;
    cfg.part_depth = a.part_depth;
    cfg.frame_scale_jitter = a.frame_scale_jitter;
    if a.fine_tune {
        cfg.inv_beta_start = cfg.inv_beta_end;
        cfg.low_res_fraction = 0.0;
    }
    set_loss_weights(&mut cfg.weights, &a.loss_weights)?;
    let device = a.device.open()?.autodiff();
    let mut trainer = Trainer::new(cfg, &a.data, &a.out, a.resume, a.init.as_deref(), device)?;
    if let Some(v) = a.val {
        trainer.set_validation_sample(v);
    }
    let bar = progress_bar(a.steps as u64, "steps {msg}");
    bar.set_position(trainer.step as u64);
    trainer.run_until(a.stop_at.unwrap_or(a.steps), &mut |m| {
        bar.set_position(m.step as u64 + 1);
        bar.set_message(format!(
            "loss {:.4} psnr {:.1} dB art-err {:.3} {:.2} s/step",
            m.loss, m.psnr, m.articulation_error, m.seconds
        ));
    })?;
    bar.finish();
    if a.out.join("checkpoint").exists() {
        println!(
            "trained {} steps; checkpoint in {}",
            trainer.step,
            a.out.join("checkpoint").display()
        );
    } else {
        println!("no step to run (--stop-at {}): nothing written", a.stop_at.unwrap_or(a.steps));
    }
    Ok(())
}
