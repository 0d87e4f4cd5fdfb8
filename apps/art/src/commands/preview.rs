//! `art preview`: write a contact sheet of a dataset, a row per sample with
//! its input views in every state and the part-index image.

use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `art preview`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset folder (holding sample folders).
    pub dataset: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Pixels per tile.
    #[arg(long, default_value_t = 96, value_parser = crate::args::within::<u32>(8, 1024))]
    pub tile: u32,
    /// At most this many samples (rows).
    #[arg(long, default_value_t = 32, value_parser = crate::args::at_least_one::<usize>())]
    pub limit: usize,
}

pub fn run(args: Args) -> Result<()> {
    let Args { dataset, out, tile, limit } = args;
    let n = art_data::preview::write_contact_sheet(&dataset, &out, tile, limit)?;
    println!("wrote {} ({n} samples)", out.display());
    Ok(())
}
