//! `art view`: write one self-contained HTML page (it needs no network or
//! server) that shows an object folder — a reconstruction or a sample's
//! gt/ — in a browser: orbit, a slider per joint, a button per state, joint
//! arrows, part colours and a part list.

use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// Arguments of `art view`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Object folder (parts.json, meshes/).
    pub object: PathBuf,
    /// Output HTML file. An existing file is replaced only if `art view`
    /// wrote it (or with --force).
    #[arg(short, long, default_value = "view.html")]
    pub out: PathBuf,
    /// A second object folder shown beside or over the first, its joints
    /// linked to the first's sliders (e.g. SAMPLE/gt).
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// A capture (folder or transforms.json) whose cameras the page can
    /// look through. Default for SAMPLE/gt: SAMPLE.
    #[arg(long)]
    pub capture: Option<PathBuf>,
    /// Replace OUT even when `art view` did not write it.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { object, out, compare, capture, force } = args;
    let capture = capture.or_else(|| art_view::sample_capture_of(&object));
    let opts = art_view::ViewOptions { compare, capture, title: None };
    let bytes = write_view_page(&object, &opts, &out, force)?;
    println!("wrote {} ({:.1} MB)", out.display(), bytes as f64 / 1e6);
    Ok(())
}

/// `art view`'s page, written atomically; an existing file at `out` is
/// replaced only when it is a page `art view` wrote, or with `force`.
fn write_view_page(
    object: &Path,
    opts: &art_view::ViewOptions,
    out: &Path,
    force: bool,
) -> Result<usize> {
    if out.is_dir() {
        bail!("{}: is a folder; -o names the HTML file to write", out.display());
    }
    if out.exists() && !force && !art_view::is_view_page(out) {
        bail!(
            "{}: exists and is not a page `art view` wrote; choose another -o or pass --force",
            out.display()
        );
    }
    Ok(art_view::write_view(object, opts, out)?)
}
