//! `art eval`: score a reconstruction against a dataset sample with the
//! paper's metrics (FORMATS.md, "Metrics"); prints them and writes --json.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Arguments of `art eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reconstruction folder (parts.json, meshes/, optional timings.json).
    pub pred: PathBuf,
    /// Dataset sample folder (gt/, novel/).
    pub sample: PathBuf,
    /// Write the metrics here (JSON, atomically). An existing file is
    /// replaced only if it is a metrics file (or with --force).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Replace --json's file even when it is not a metrics file.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { pred, sample, json, force } = args;
    if let Some(j) = &json {
        check_json_target(j, force)?;
    }
    crate::bundled::install_lpips()?;
    let device = art_model::default_device();
    let lpips = art_lpips_model(&device)?;
    let bar = super::common::progress_bar(0, "{msg}");
    let shown = bar.clone();
    let opts = art_eval::EvalOptions {
        lpips: Some(art_eval::lpips_hook(lpips, device)),
        progress: Some(std::sync::Arc::new(move |step| match step {
            art_eval::EvalStep::Surfaces => shown.set_message("surfaces and boxes"),
            art_eval::EvalStep::NovelViews { done, total } => {
                shown.set_length(total as u64);
                shown.set_position(done as u64);
                shown.set_message("novel views rendered");
            }
            art_eval::EvalStep::Lpips => shown.set_message("LPIPS"),
        })),
        ..Default::default()
    };
    let m = art_eval::evaluate(&pred, &sample, &opts);
    bar.finish_and_clear();
    let m = m?;
    println!("{}", serde_json::to_string_pretty(&m)?);
    if let Some(j) = json {
        art_eval::write_metrics_json(&m, &j)?;
    }
    Ok(())
}

fn art_lpips_model(device: &burn::tensor::Device) -> Result<art_lpips::Lpips> {
    art_lpips::Lpips::load_default(device).context("loading the bundled LPIPS weights")
}

/// `--json`'s file may be written: not a folder, and if it exists, a
/// metrics file (a JSON object with every key `art eval` writes), so that a
/// slip of the flag cannot overwrite an input such as a `transforms.json`.
fn check_json_target(path: &Path, force: bool) -> Result<()> {
    if path.is_dir() {
        bail!("--json {}: is a folder; name the JSON file to write", path.display());
    }
    if !path.exists() || force {
        return Ok(());
    }
    let keys = serde_json::to_value(art_eval::Metrics::default())?;
    let existing: Option<serde_json::Value> =
        std::fs::read(path).ok().and_then(|b| serde_json::from_slice(&b).ok());
    let is_metrics = match (existing.as_ref().and_then(|v| v.as_object()), keys.as_object()) {
        (Some(have), Some(want)) => want.keys().all(|k| have.contains_key(k)),
        _ => false,
    };
    if !is_metrics {
        bail!(
            "--json {}: exists and is not a metrics file `art eval` wrote; choose another path or pass --force",
            path.display()
        );
    }
    Ok(())
}
