//! `art`: the command line of ART, the Articulated Reconstruction Transformer.
//! Thin by design: it parses arguments, calls the libraries, reports.

use anyhow::{bail, Context, Result};
use art_core::formats::{obj, parts_json, write_object_folder};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "art",
    version,
    about = "Articulated objects from a few images: reconstruct, export, evaluate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Write a hand-built three-part object (base, revolute door, prismatic
    /// drawer) in every output format: parts.json, object.urdf, meshes/, object.glb.
    ExportExample {
        /// Output folder (written atomically).
        #[arg(short, long)]
        out: PathBuf,
    },
    /// Pose an object folder (one holding parts.json) at joint values and
    /// write each part's posed mesh (object frame, vertex order kept) as
    /// OUT/part_K.obj, plus the whole object as OUT/posed.obj.
    Pose {
        /// Folder with parts.json and meshes/.
        object: PathBuf,
        /// One value per movable part, in part order (radians / object units).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "state")]
        values: Option<Vec<f64>>,
        /// Pose at the stored values of this state instead.
        #[arg(long)]
        state: Option<usize>,
        /// Output folder (written atomically).
        #[arg(short, long)]
        out: PathBuf,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::ExportExample { out } => {
            let obj = art_core::example::example_object();
            write_object_folder(&obj, &out, "example")
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} parts)", out.display(), obj.parts.len());
        }
        Command::Pose { object, values, state, out } => pose(object, values, state, out)?,
    }
    Ok(())
}

fn pose(
    object: PathBuf,
    values: Option<Vec<f64>>,
    state: Option<usize>,
    out: PathBuf,
) -> Result<()> {
    let obj = parts_json::read_parts_json(&object.join("parts.json"), true)?;
    let movable = obj.movable().count();
    let per_part: Vec<f64> = match (values, state) {
        (Some(v), _) => {
            if v.len() != movable {
                bail!(
                    "--values has {} entries, but the object has {movable} movable parts",
                    v.len()
                );
            }
            if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                bail!("--values: {bad} is not a finite number");
            }
            std::iter::once(0.0).chain(v).collect()
        }
        (None, Some(t)) => {
            if t >= obj.state_count() {
                bail!(
                    "--state {t}: the object has {} states (0..{})",
                    obj.state_count(),
                    obj.state_count()
                );
            }
            obj.values_at_state(t)
        }
        (None, None) => bail!("give --values or --state"),
    };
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
