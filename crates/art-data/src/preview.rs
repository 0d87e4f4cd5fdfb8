//! Contact sheets of dataset samples: a row per sample with its input views
//! in every state and, per state, the part-index image of the first view in
//! false colour, each captioned. `art preview` writes them;
//! `docs/categories.png` is one.

use art_core::formats::capture::Capture;
use art_core::Error;
use art_plot::{GridLabels, RowLabels};
use image::{Rgb, RgbImage};
use std::path::Path;

/// A fixed palette for part indices (background white).
pub fn part_color(k: u8) -> [u8; 3] {
    const P: [[u8; 3]; 8] = [
        [120, 120, 120],
        [230, 80, 60],
        [60, 160, 230],
        [90, 200, 90],
        [240, 190, 50],
        [170, 90, 210],
        [40, 200, 190],
        [240, 120, 180],
    ];
    if k == 255 {
        [255, 255, 255]
    } else {
        P[k as usize % P.len()]
    }
}

fn load_rgb(path: &Path, tile: u32) -> Result<RgbImage, Error> {
    let img =
        image::open(path).map_err(|source| Error::Image { path: path.to_path_buf(), source })?;
    Ok(image::imageops::resize(&img.to_rgb8(), tile, tile, image::imageops::FilterType::Triangle))
}

fn load_partmask(path: &Path, tile: u32) -> Result<RgbImage, Error> {
    let img = image::open(path)
        .map_err(|source| Error::Image { path: path.to_path_buf(), source })?
        .to_luma8();
    let colored = RgbImage::from_fn(img.width(), img.height(), |x, y| {
        Rgb(part_color(img.get_pixel(x, y)[0]))
    });
    Ok(image::imageops::resize(&colored, tile, tile, image::imageops::FilterType::Nearest))
}

/// Builds the sheet for the given sample folders (`tile` pixels per image):
/// a row per sample (named in the margin), each tile captioned with its
/// state and view ("s1 v2") or "s1 parts" for the part-index image, under
/// the title `title`.
pub fn contact_sheet(samples: &[&Path], tile: u32, title: &str) -> Result<RgbImage, Error> {
    let mut rows: Vec<Vec<RgbImage>> = vec![];
    let mut labels = GridLabels { title: title.to_string(), rows: vec![] };
    for dir in samples {
        let cap = Capture::read(dir)?;
        let mut row = vec![];
        let name = dir.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let mut captions = RowLabels { name, tiles: vec![] };
        for t in 0..cap.state_count {
            let frames: Vec<usize> = cap.frames_of_state(t).collect();
            for (v, &i) in frames.iter().enumerate() {
                row.push(load_rgb(&cap.frames[i].image, tile)?);
                captions.tiles.push(format!("s{t} v{v}"));
            }
            if let Some(pm) = frames.first().and_then(|&i| cap.frames[i].partmask.as_ref()) {
                row.push(load_partmask(pm, tile)?);
                captions.tiles.push(format!("s{t} parts"));
            }
        }
        rows.push(row);
        labels.rows.push(captions);
    }
    labelled(&tile_grid(&rows, tile), tile, &labels)
}

/// [`tile_grid`]'s picture with `labels` around it (the grid's 2-pixel gaps).
pub fn labelled(grid: &RgbImage, tile: u32, labels: &GridLabels) -> Result<RgbImage, Error> {
    art_plot::label_grid(grid, (tile, tile), TILE_GAP, labels, Path::new("<contact sheet>"))
        .map_err(|e| Error::Invalid(e.to_string()))
}

/// Pixels between the tiles of [`tile_grid`].
pub const TILE_GAP: u32 = 2;

/// Rows of `tile × tile` images laid out on a dark grid, 2 pixels apart
/// (rows may differ in length).
pub fn tile_grid(rows: &[Vec<RgbImage>], tile: u32) -> RgbImage {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0) as u32;
    let gap = TILE_GAP;
    let mut sheet = RgbImage::from_pixel(
        (cols * (tile + gap)).max(1),
        (rows.len() as u32 * (tile + gap)).max(1),
        Rgb([40, 40, 40]),
    );
    for (r, row) in rows.iter().enumerate() {
        for (c, img) in row.iter().enumerate() {
            image::imageops::replace(
                &mut sheet,
                img,
                (c as u32 * (tile + gap)) as i64,
                (r as u32 * (tile + gap)) as i64,
            );
        }
    }
    sheet
}

/// Writes `img` as PNG to `out`, atomically.
pub fn write_png(img: &RgbImage, out: &Path) -> Result<(), Error> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|source| Error::Image { path: out.to_path_buf(), source })?;
    art_core::atomic::write_file(out, &bytes)
}

/// Writes the sheet of every sample folder directly under `dataset` (sorted
/// by name) to `out` as PNG.
pub fn write_contact_sheet(
    dataset: &Path,
    out: &Path,
    tile: u32,
    limit: usize,
) -> Result<usize, Error> {
    let mut dirs: Vec<_> = std::fs::read_dir(dataset)
        .map_err(|e| Error::io(dataset, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("transforms.json").is_file())
        .collect();
    dirs.sort();
    dirs.truncate(limit);
    let refs: Vec<&Path> = dirs.iter().map(|p| p.as_path()).collect();
    let title = format!(
        "{} — {} sample{}",
        dataset
            .file_name()
            .map_or_else(|| dataset.display().to_string(), |n| n.to_string_lossy().into_owned()),
        dirs.len(),
        if dirs.len() == 1 { "" } else { "s" }
    );
    write_png(&contact_sheet(&refs, tile, &title)?, out)?;
    Ok(dirs.len())
}
