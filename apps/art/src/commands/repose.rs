//! `art repose`: copies of dataset samples whose input cameras are carried
//! into a random world frame (scale 0.1–10, translation up to ±100, any
//! rotation), the ground truth recording it as `capture_from_object`: the
//! check that automatic normalisation (`art reconstruct --normalise`)
//! recovers the object frame (`art benchmark` on the copies scores in the
//! truth's frame).

use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `art repose`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset folder (holding sample folders).
    pub data: PathBuf,
    /// Seed of the similarities (one per sample, in sample order).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output dataset folder (one re-posed copy per sample, same names).
    #[arg(short, long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let samples = art_data::dataset::sample_dirs(&args.data)?;
    let _claim = art_core::atomic::claim_growing_folder(&args.out, &[&args.data])?;
    art_data::repose::repose_dataset(&samples, args.seed, &args.out)?;
    println!("wrote {} re-posed samples to {}", samples.len(), args.out.display());
    Ok(())
}
