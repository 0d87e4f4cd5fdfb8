//! `art repose`: copies of dataset samples whose input cameras are carried
//! into a random world frame (scale 0.1–10, translation up to ±100, any
//! rotation), the ground truth recording it as `capture_from_object`: the
//! check that automatic normalisation (`art reconstruct --normalise`)
//! recovers the object frame (`art benchmark` on the copies scores in the
//! truth's frame). `--recrop WxH` also re-crops the input views to another
//! size and aspect (a phone's 4:3), `--keep-frame` leaves the cameras where
//! they were (a re-crop alone).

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
    /// Also re-crop the input views to WIDTHxHEIGHT (e.g. 256x192): each
    /// image scaled to fit, centred (a side where the object is cut by the
    /// image's border kept on the new border), padded with the background,
    /// the intrinsics following.
    #[arg(long, value_parser = parse_size)]
    pub recrop: Option<(u32, u32)>,
    /// Keep the cameras in the object frame (with --recrop: a re-crop
    /// alone).
    #[arg(long)]
    pub keep_frame: bool,
    /// Output dataset folder (one re-posed copy per sample, same names).
    #[arg(short, long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let samples = art_data::dataset::sample_dirs(&args.data)?;
    let _claim = art_core::atomic::claim_growing_folder(&args.out, &[&args.data])?;
    art_data::repose::repose_dataset(&samples, args.seed, args.keep_frame, args.recrop, &args.out)?;
    println!("wrote {} re-posed samples to {}", samples.len(), args.out.display());
    Ok(())
}

/// `WIDTHxHEIGHT`, both positive.
fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{text}`: expected WIDTHxHEIGHT, e.g. 256x192");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    match (w.trim().parse::<u32>(), h.trim().parse::<u32>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(bad()),
    }
}
