//! `art pose`: pose an object folder (one holding parts.json) at joint
//! values and write each part's posed mesh (object frame, vertex order kept)
//! as OUT/part_K.obj, plus the whole object as OUT/posed.obj.

use super::common::per_part_values;
use anyhow::Result;
use art_core::atomic::claim_output;
use art_core::formats::{obj, parts_json};
use std::path::PathBuf;

/// Arguments of `art pose`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder with parts.json and meshes/.
    pub object: PathBuf,
    /// One value per movable part, in part order (radians / object units).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "state")]
    pub values: Option<Vec<f64>>,
    /// Pose at the stored values of this state instead.
    #[arg(long)]
    pub state: Option<usize>,
    /// Output folder, written atomically. An existing one is replaced only
    /// if an art command wrote it (or with --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { object, values, state, out, force } = args;
    let _claim = claim_output(&out, &[&object], force)?;
    let obj = parts_json::read_parts_json(&object.join("parts.json"), true)?;
    let per_part = per_part_values(&obj, values, state)?;
    let dir = art_core::atomic::AtomicDir::create(&out)?;
    for (k, (part, v)) in obj.parts.iter().zip(&per_part).enumerate() {
        if let Some(m) = part.posed_mesh(*v) {
            obj::write_obj(&m, dir.path(), &format!("part_{k}"))?;
        }
    }
    obj::write_obj(&obj.posed_mesh(&per_part), dir.path(), "posed")?;
    dir.commit()?;
    println!("wrote {}", out.display());
    Ok(())
}
