//! `art refit`: refit the articulation head of trained weights on the
//! frozen network's tokens of a training split (the bundled weights' last
//! stage, docs/training.md); writes a weights folder.

use super::common::{progress_bar, set_loss_weights};
use anyhow::Result;
use art_core::atomic::claim_output;
use std::path::PathBuf;

/// Arguments of `art refit`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Weights folder to start from (model.safetensors + decoder.safetensors,
    /// e.g. RUN/checkpoint).
    #[arg(long)]
    pub weights: PathBuf,
    /// Training split (sample folders from `art generate`); every 10th object
    /// is held out to pick the epoch.
    #[arg(long)]
    pub data: PathBuf,
    /// Passes over the cached tokens.
    #[arg(long, default_value_t = 60, value_parser = crate::args::at_least_one::<usize>())]
    pub epochs: usize,
    /// Rows (parts) per step.
    #[arg(long, default_value_t = 256, value_parser = crate::args::at_least_one::<usize>())]
    pub batch: usize,
    /// Peak learning rate (cosine to 5 %).
    #[arg(long, default_value_t = 1e-3, value_parser = crate::args::positive)]
    pub lr: f64,
    /// Loss weights to change from the refit's (box MSE 4, box gIoU 1,
    /// motion 1, the training defaults otherwise), e.g. `bbox=8`.
    #[arg(long, value_delimiter = ',')]
    pub loss_weights: Vec<String>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also train a per-state readout block (beyond the paper): the
    /// articulation tokens query each state's final image tokens once more
    /// before the head, so that each state's joint value is read from its
    /// own images (`"readout": "per_state"` in model.json; weights that
    /// have one keep it). Its image tokens take ≈ 0.3 MB a sample in memory
    /// (and in `--tokens FILE.images`).
    #[arg(long)]
    pub per_state: bool,
    /// Keep the cached tokens in this file (JSON), to refit the same weights
    /// on the same data again without running the network (recomputed when
    /// the file is of other weights or data).
    #[arg(long)]
    pub tokens: Option<PathBuf>,
    /// Where the refit runs (wgpu needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value_t = crate::args::Device::Cpu)]
    pub device: crate::args::Device,
    /// Output weights folder, written atomically: the model with the
    /// refitted head, the decoder, refit.json, refit.jsonl, refit.png. An
    /// existing one is replaced only if an art command wrote it (or with
    /// --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    use art_model::Readout;
    use art_train::refit::{refit_articulation_head, RefitConfig, RefitProgress};
    let _claim = claim_output(&args.out, &[&args.weights, &args.data], args.force)?;
    let mut cfg = RefitConfig {
        epochs: args.epochs,
        batch: args.batch,
        lr: args.lr,
        seed: args.seed,
        readout: if args.per_state { Readout::PerState } else { Readout::None },
        ..RefitConfig::default()
    };
    set_loss_weights(&mut cfg.weights, &args.loss_weights)?;
    let device = args.device.open()?;
    let bar = progress_bar(0, "{msg}");
    let epochs = cfg.epochs as u64;
    let report = refit_articulation_head(
        &args.weights,
        &args.data,
        &args.out,
        &cfg,
        args.tokens.as_deref(),
        &device,
        &mut |p| match p {
            RefitProgress::Extract { done, total } => {
                bar.set_length(*total as u64);
                bar.set_position(*done as u64);
                bar.set_message("samples: caching articulation tokens");
            }
            RefitProgress::Epoch(e) => {
                if e.epoch == 0 {
                    bar.set_length(epochs);
                }
                bar.set_position(e.epoch as u64);
                bar.set_message(format!(
                    "epochs: held-out loss {:.4} (box {:.4})",
                    e.holdout.total, e.holdout.bbox
                ));
            }
        },
    )?;
    bar.finish();
    println!(
        "refit: {} training samples ({} rows), {} held out ({} rows); tokens cached in {:.0} s",
        report.train_samples,
        report.train_rows,
        report.holdout_samples,
        report.holdout_rows,
        report.extract_seconds
    );
    println!(
        "held-out loss {:.4} → {:.4} (box {:.4} → {:.4}, motion {:.4} → {:.4}, axis {:.4} → {:.4}), epoch {} kept; weights in {}",
        report.start.total, report.best.total, report.start.bbox, report.best.bbox,
        report.start.motion, report.best.motion, report.start.axis, report.best.axis,
        report.best_epoch, args.out.display()
    );
    Ok(())
}
