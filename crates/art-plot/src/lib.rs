//! PNG charts for the rest of the workspace: training curves (`loss.png` on a
//! log axis, `psnr.png` linear), histograms, and grouped bar charts for the
//! per-category metrics of a benchmark report; and captions for tiled
//! pictures ([`label_grid`]).
//!
//! Charts are drawn with `plotters` into an in-memory RGB buffer, encoded with
//! `image` and written atomically (a temporary file in the same folder, then a
//! rename), so a reader never sees half a PNG and a failure leaves nothing
//! behind. Text uses DejaVu Sans, embedded in the crate (`fonts/`), so charts
//! render the same on a machine with no system fonts (CI, containers).
//!
//! Every function takes whatever the caller has: empty inputs draw an empty
//! chart with its title and "no data", non-finite values (and any beyond
//! ±1e300) are skipped, and a single point or a constant series still gets
//! sensible axes. Legends go in the corner of the plot where they hide the
//! least of the data.
//!
//! ```no_run
//! use art_plot::{line_chart, smooth, Series};
//! # fn main() -> Result<(), art_plot::PlotError> {
//! let loss: Vec<(f64, f64)> = vec![(0.0, 2.0), (1.0, 1.5), (2.0, 1.2)];
//! let curves = [Series::new("loss", loss.clone()), Series::new("mean of 101", smooth(&loss, 101))];
//! line_chart("run/loss.png".as_ref(), "Training loss", "step", "loss", &curves, true)?;
//! # Ok(())
//! # }
//! ```

use std::error::Error as StdError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

mod axis;
mod bars;
mod common;
mod histogram;
mod labels;
mod line;

pub use bars::bar_chart;
pub use histogram::histogram;
pub use labels::{label_grid, GridLabels, RowLabels};
pub use line::{line_chart, smooth, Series};

/// Width of every chart, in pixels.
pub const WIDTH: u32 = 800;
/// Height of every chart, in pixels.
pub const HEIGHT: u32 = 500;

/// The embedded font: DejaVu Sans 2.37 (see `fonts/README.md`).
const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");
/// The family every text style here asks for; the embedded font is
/// registered under it, so plotters' own defaults find it too.
const FAMILY: &str = "sans-serif";

// Font sizes are even: plotters' ab_glyph text places each glyph at half the
// size plus its top, truncated, so an odd size puts a "." one pixel above the
// baseline of the digits around it.
const TITLE_SIZE: f64 = 24.0;
const LABEL_SIZE: f64 = 16.0;
const TICK_SIZE: f64 = 14.0;
/// Margin around the chart, in pixels.
const MARGIN: u32 = 14;

/// Distinct colours (the "tab10" palette), cycled per series or method.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A chart could not be made; every variant names the output file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed (in plotters, or the embedded font could not be loaded).
    #[error("{path}: drawing the chart: {message}")]
    Draw { path: PathBuf, message: String },
    /// The image could not be encoded as PNG.
    #[error("{path}: encoding PNG: {source}")]
    Encode {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// The file (or its temporary sibling, or its folder) could not be written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl PlotError {
    /// The output file the failed call was asked to write.
    pub fn path(&self) -> &Path {
        match self {
            PlotError::Draw { path, .. }
            | PlotError::Encode { path, .. }
            | PlotError::Io { path, .. } => path,
        }
    }
}

type DrawResult = Result<(), Box<dyn StdError>>;
type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Registers the embedded font with plotters, once per process; whether it
/// could be loaded.
fn ensure_font() -> bool {
    static REGISTER: Once = Once::new();
    static LOADED: AtomicBool = AtomicBool::new(false);
    REGISTER.call_once(|| {
        let loaded = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok();
        LOADED.store(loaded, Ordering::SeqCst);
    });
    LOADED.load(Ordering::SeqCst)
}

/// Draws a `WIDTH`×`HEIGHT` chart on white with `draw` and writes it to
/// `path` as PNG, atomically.
fn render(path: &Path, draw: impl FnOnce(&Root<'_>) -> DrawResult) -> Result<(), PlotError> {
    let draw_error = |message: String| PlotError::Draw { path: path.to_path_buf(), message };
    if !ensure_font() {
        return Err(draw_error("the embedded font (DejaVu Sans) could not be loaded".into()));
    }
    let mut buffer = vec![0u8; WIDTH as usize * HEIGHT as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_error(e.to_string()))?;
        draw(&root).map_err(|e| draw_error(e.to_string()))?;
        root.present().map_err(|e| draw_error(e.to_string()))?;
    }
    let image = image::RgbImage::from_raw(WIDTH, HEIGHT, buffer)
        .ok_or_else(|| draw_error("the pixel buffer has the wrong size".into()))?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| PlotError::Encode { path: path.to_path_buf(), source })?;
    write_atomically(path, &png)
}

/// Writes `bytes` to a temporary file beside `path` (creating the folder if
/// needed) and renames it onto `path`; on failure the temporary is removed.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    let io_error = |source: std::io::Error| PlotError::Io { path: path.to_path_buf(), source };
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(folder).map_err(io_error)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut file = tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp-"))
        .tempfile_in(folder)
        .map_err(io_error)?;
    file.write_all(bytes).map_err(io_error)?;
    file.as_file().sync_all().map_err(io_error)?;
    file.persist(path).map_err(|e| io_error(e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests;
