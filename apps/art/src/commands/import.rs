//! `art import`: captures from other tools' formats into FORMATS.md's
//! (`art import colmap`: a COLMAP text model; `art import nerfstudio`: a
//! nerfstudio `transforms.json`).

use anyhow::{bail, Result};
use art_core::formats::import::{ImportOptions, States};
use std::path::PathBuf;

/// The formats `art import` reads.
#[derive(clap::Subcommand, Debug)]
pub enum Import {
    /// A COLMAP sparse text model (cameras.txt, images.txt; PINHOLE,
    /// SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV; distorted images are
    /// undistorted) into a capture folder. The world frame stays COLMAP's;
    /// `art reconstruct` estimates the object frame.
    Colmap {
        /// The folder with cameras.txt and images.txt (COLMAP's
        /// `model_converter --output_type TXT` writes them).
        model: PathBuf,
        /// The folder of the images, by the names images.txt gives.
        #[arg(long)]
        images: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// A nerfstudio transforms.json (`ns-process-data`'s: OpenGL cameras,
    /// OPENCV/PINHOLE intrinsics at the top or per frame, per-frame
    /// mask_path) into a capture folder. Its world frame is kept; `art
    /// reconstruct` estimates the object frame.
    Nerfstudio {
        /// The transforms.json (its file_paths are relative to its folder).
        transforms: PathBuf,
        #[command(flatten)]
        common: Common,
    },
}

/// What every importer takes.
#[derive(clap::Args, Debug)]
pub struct Common {
    /// A CSV of `image,state` rows (the state each image shows, 0-based; an
    /// image by its name in the source or its file name).
    #[arg(long, conflicts_with = "state_dirs")]
    pub states: Option<PathBuf>,
    /// The state is the folder each image is in, one folder per state in
    /// name order (`open/IMG_1.jpg`, `shut/IMG_7.jpg`: open 0, shut 1).
    #[arg(long)]
    pub state_dirs: bool,
    /// Masks by the images' names or file names (or their stems with
    /// .png), object white, for images the source gives none.
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Background colour R,G,B in [0, 1] (FORMATS.md's `background`).
    #[arg(long, value_delimiter = ',', default_value = "1,1,1")]
    pub background: Vec<f64>,
    /// Output capture folder (written atomically; must not exist).
    #[arg(short, long)]
    pub out: PathBuf,
}

impl Common {
    /// The options, with `given` the states when neither flag is set
    /// (`None`: the source has none, so one flag is required).
    fn options(&self, given: Option<States>) -> Result<ImportOptions> {
        let states = match (&self.states, self.state_dirs, given) {
            (Some(csv), false, _) => States::Csv(csv.clone()),
            (None, true, _) => States::Folders,
            (None, false, Some(g)) => g,
            _ => bail!("say which state each image shows: --states STATES.csv or --state-dirs"),
        };
        let b = &self.background;
        if b.len() != 3 || b.iter().any(|c| !(0.0..=1.0).contains(c)) {
            bail!("--background: expected R,G,B in [0, 1], got {b:?}");
        }
        if self.out.exists() {
            bail!("{}: already exists; import into a new folder", self.out.display());
        }
        Ok(ImportOptions { states, masks: self.masks.clone(), background: [b[0], b[1], b[2]] })
    }
}

pub fn run(import: Import) -> Result<()> {
    let (n, out) = match import {
        Import::Colmap { model, images, common } => {
            let opts = common.options(None)?;
            (
                art_core::formats::colmap::import_colmap(&model, &images, &opts, &common.out)?,
                common.out,
            )
        }
        Import::Nerfstudio { transforms, common } => {
            // nerfstudio's frames may carry a `state` (ART's own captures do).
            let opts = common.options(Some(States::Given))?;
            (
                art_core::formats::nerfstudio::import_nerfstudio(&transforms, &opts, &common.out)?,
                common.out,
            )
        }
    };
    println!("wrote {} ({n} frames)", out.display());
    Ok(())
}
