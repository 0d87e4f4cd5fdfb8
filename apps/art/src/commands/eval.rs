//! `art eval`: score a reconstruction against a dataset sample with the
//! paper's metrics (FORMATS.md, "Metrics"); prints them and writes --json.

use anyhow::{Context, Result};
use std::path::PathBuf;

/// Arguments of `art eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Reconstruction folder (parts.json, meshes/, optional timings.json).
    pub pred: PathBuf,
    /// Dataset sample folder (gt/, novel/).
    pub sample: PathBuf,
    /// Write the metrics here (JSON, atomically).
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let Args { pred, sample, json } = args;
    crate::bundled::install_lpips()?;
    let device = art_model::default_device();
    let lpips = art_lpips_model(&device)?;
    let opts = art_eval::EvalOptions {
        lpips: Some(art_eval::lpips_hook(lpips, device)),
        ..Default::default()
    };
    let m = art_eval::evaluate(&pred, &sample, &opts)?;
    println!("{}", serde_json::to_string_pretty(&m)?);
    if let Some(j) = json {
        art_eval::write_metrics_json(&m, &j)?;
    }
    Ok(())
}

fn art_lpips_model(device: &burn::tensor::Device) -> Result<art_lpips::Lpips> {
    art_lpips::Lpips::load_default(device).context("loading the bundled LPIPS weights")
}
