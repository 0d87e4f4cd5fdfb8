//! What a person watching a run sees besides the progress bar:
//! `loss.png` and `psnr.png` (raw per-step values and a running mean),
//! redrawn from `metrics.jsonl` at every checkpoint.

use crate::error::TrainError;
use crate::metrics::{read_jsonl, StepMetrics};
use art_plot::{line_chart, smooth, Series};
use std::path::Path;

/// Steps in the running mean of the curves.
const SMOOTHING: usize = 50;

/// Reads `metrics.jsonl` (lines that do not parse, e.g. a line cut by a
/// kill, are skipped).
pub fn read_metrics(path: &Path) -> Result<Vec<StepMetrics>, TrainError> {
    read_jsonl(path)
}

fn series(name: &str, m: &[StepMetrics], f: impl Fn(&StepMetrics) -> f32) -> Series {
    Series { name: name.into(), points: m.iter().map(|s| (s.step as f64, f(s) as f64)).collect() }
}

fn smoothed(s: &Series) -> Series {
    Series {
        name: format!("{} (mean of {SMOOTHING})", s.name),
        points: smooth(&s.points, SMOOTHING),
    }
}

/// Writes `RUN/loss.png` (total, rendering and box losses, log scale) and
/// `RUN/psnr.png` (per-part PSNR of the training rays) from `RUN/metrics.jsonl`.
pub fn write_curves(run: &Path) -> Result<(), TrainError> {
    let m = read_metrics(&run.join("metrics.jsonl"))?;
    let total = series("loss", &m, |s| s.loss);
    let render = series("rgb + mask", &m, |s| s.rgb + s.mask);
    let bbox = series("box", &m, |s| s.bbox);
    let motion = series("motion", &m, |s| s.motion);
    let loss_png = run.join("loss.png");
    line_chart(
        &loss_png,
        "Training loss",
        "step",
        "loss",
        &[total.clone(), smoothed(&total), smoothed(&render), smoothed(&bbox), smoothed(&motion)],
        true,
    )?;
    let psnr = series("per-part PSNR (dB)", &m, |s| s.psnr);
    let psnr_png = run.join("psnr.png");
    line_chart(
        &psnr_png,
        "Training PSNR (rendered rays)",
        "step",
        "dB",
        &[psnr.clone(), smoothed(&psnr)],
        false,
    )?;
    Ok(())
}
