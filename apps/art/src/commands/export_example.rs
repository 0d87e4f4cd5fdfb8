//! `art export-example`: write a hand-built three-part object (base,
//! revolute door, prismatic drawer) in every output format: parts.json,
//! object.urdf, meshes/, object.glb.

use anyhow::{Context, Result};
use art_core::atomic::claim_output;
use art_core::formats::write_object_folder;
use std::path::PathBuf;

/// Arguments of `art export-example`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder, written atomically. An existing one is replaced only
    /// if an art command wrote it (or with --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { out, force } = args;
    let _claim = claim_output(&out, &[], force)?;
    let obj = art_core::example::example_object();
    write_object_folder(&obj, &out, "example")
        .with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {} ({} parts)", out.display(), obj.parts.len());
    Ok(())
}
