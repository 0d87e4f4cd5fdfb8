//! Contact sheets of reconstructions. One reconstruction (`art demo`): a
//! row of the input views of every state, then for the prediction and the
//! ground truth a row each with, per state, the textured meshes and the
//! parts in false colour, seen from the first input camera of that state.
//! Several (`art benchmark`'s `reconstructions.png`): the same, one row an
//! object, with the first input view of each state only.

use art_core::formats::capture::Capture;
use art_core::{ArticulatedObject, Error};
use art_data::preview::{labelled, part_color, tile_grid, write_png};
use art_plot::{GridLabels, RowLabels};
use art_raster::{MeshInstance, RenderSettings, Renderer};
use image::{Rgb, RgbImage};
use std::path::{Path, PathBuf};

fn to_image(w: u32, h: u32, f: impl Fn(usize) -> [u8; 3]) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| Rgb(f((y * w + x) as usize)))
}

/// Renders `obj` posed at state `t` from `camera`: (textured, part colours).
fn object_tiles(
    renderer: &mut Renderer,
    obj: &ArticulatedObject,
    t: usize,
    camera: &art_core::camera::Camera,
    settings: &RenderSettings,
) -> (RgbImage, RgbImage) {
    let r =
        renderer.render(&MeshInstance::object_at(obj, &obj.values_at_state(t)), camera, settings);
    let (w, h) = (r.width, r.height);
    let rgb = to_image(w, h, |i| {
        std::array::from_fn(|c| (r.rgb[3 * i + c].clamp(0.0, 1.0) * 255.0).round() as u8)
    });
    let parts = to_image(w, h, |i| part_color(r.part[i]));
    (rgb, parts)
}

/// Builds the sheet of the sample folder `sample` (its capture and
/// background), the prediction and the ground truth, `tile` pixels a tile.
pub fn comparison_sheet(
    sample: &Path,
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    tile: u32,
) -> Result<RgbImage, Error> {
    let cap = Capture::read(sample)?;
    let settings = RenderSettings { background: cap.background, ..Default::default() };
    let resize = |img: &RgbImage| {
        image::imageops::resize(img, tile, tile, image::imageops::FilterType::Triangle)
    };
    let mut inputs = Vec::new();
    let (mut pred_row, mut gt_row) = (Vec::new(), Vec::new());
    let (mut input_captions, mut object_captions) = (Vec::new(), Vec::new());
    let mut renderer = Renderer::new();
    for t in 0..cap.state_count {
        let frames: Vec<usize> = cap.frames_of_state(t).collect();
        for (v, &i) in frames.iter().enumerate() {
            input_captions.push(format!("state {t} · view {v}"));
            inputs.push(resize(&input_tile(&cap, i)?));
        }
        if let Some(&first) = frames.first() {
            object_captions.push(format!("state {t} · view 0"));
            object_captions.push(format!("state {t} · parts"));
            let cam = &cap.frames[first].camera;
            for (obj, row) in [(pred, &mut pred_row), (gt, &mut gt_row)] {
                let (rgb, parts) = object_tiles(&mut renderer, obj, t, cam, &settings);
                row.push(resize(&rgb));
                row.push(image::imageops::resize(
                    &parts,
                    tile,
                    tile,
                    image::imageops::FilterType::Nearest,
                ));
            }
        }
    }
    let name = sample.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let labels = GridLabels {
        title: format!("{name}: inputs, then prediction and truth (meshes; parts in false colour)"),
        rows: vec![
            RowLabels { name: "input".into(), tiles: input_captions },
            RowLabels { name: "prediction".into(), tiles: object_captions.clone() },
            RowLabels { name: "truth".into(), tiles: object_captions },
        ],
    };
    labelled(&tile_grid(&[inputs, pred_row, gt_row], tile), tile, &labels)
}

/// Writes [`comparison_sheet`] as PNG to `out`, atomically.
pub fn write_comparison_sheet(
    sample: &Path,
    pred: &ArticulatedObject,
    gt: &ArticulatedObject,
    tile: u32,
    out: &Path,
) -> Result<(), Error> {
    write_png(&comparison_sheet(sample, pred, gt, tile)?, out)
}

/// The input image of frame `i` of `cap`, as 8-bit RGB.
fn input_tile(cap: &Capture, i: usize) -> Result<RgbImage, Error> {
    let img = cap.load_image(i)?;
    Ok(to_image(img.width, img.height, |p| {
        std::array::from_fn(|c| (img.rgb[3 * p + c].clamp(0.0, 1.0) * 255.0).round() as u8)
    }))
}

/// The samples of a benchmark's [`reconstructions_sheet`], chosen before
/// any is reconstructed (so that the others need not be kept): of the
/// sorted categories of `samples` ([`crate::run::sample_category`]), at
/// most `count` spread evenly over the list, and of each the first sample
/// in `samples`' order.
pub fn sheet_samples(samples: &[PathBuf], count: usize) -> Vec<PathBuf> {
    let tagged: Vec<(PathBuf, String)> =
        samples.iter().map(|s| (s.clone(), crate::run::sample_category(s))).collect();
    let mut categories: Vec<&str> = tagged.iter().map(|(_, c)| c.as_str()).collect();
    categories.sort_unstable();
    categories.dedup();
    let n = categories.len().min(count);
    (0..n)
        .filter_map(|i| {
            let category = categories[i * categories.len() / n];
            tagged.iter().find(|(_, c)| c == category).map(|(s, _)| s.clone())
        })
        .collect()
}

/// One object of a [`reconstructions_sheet`]: its sample folder, the
/// prediction and the ground truth.
#[derive(Debug, Clone)]
pub struct SheetRow {
    pub sample: PathBuf,
    pub pred: ArticulatedObject,
    pub gt: ArticulatedObject,
}

/// A row per object: the first input view of every state, then per state
/// the prediction's meshes and parts in false colour, then the truth's,
/// all from that state's first input camera; `tile` pixels a tile.
pub fn reconstructions_sheet(rows: &[SheetRow], tile: u32) -> Result<RgbImage, Error> {
    let resize = |img: &RgbImage, filter| image::imageops::resize(img, tile, tile, filter);
    let (smooth, nearest) =
        (image::imageops::FilterType::Triangle, image::imageops::FilterType::Nearest);
    let mut renderer = Renderer::new();
    let (mut grid, mut labels) = (Vec::new(), Vec::new());
    for row in rows {
        let cap = Capture::read(&row.sample)?;
        let settings = RenderSettings { background: cap.background, ..Default::default() };
        let (mut tiles, mut captions) = (Vec::new(), Vec::new());
        let firsts: Vec<usize> =
            (0..cap.state_count).filter_map(|t| cap.frames_of_state(t).next()).collect();
        for (t, &i) in firsts.iter().enumerate() {
            tiles.push(resize(&input_tile(&cap, i)?, smooth));
            captions.push(format!("input s{t}"));
        }
        for (who, obj) in [("pred.", &row.pred), ("truth", &row.gt)] {
            for (t, &i) in firsts.iter().enumerate() {
                let cam = &cap.frames[i].camera;
                let (rgb, parts) = object_tiles(&mut renderer, obj, t, cam, &settings);
                tiles.push(resize(&rgb, smooth));
                tiles.push(resize(&parts, nearest));
                captions.push(format!("{who} s{t}"));
                captions.push(format!("{who} parts s{t}"));
            }
        }
        let name = row.sample.file_name().map_or_else(String::new, |n| n.to_string_lossy().into());
        labels.push(RowLabels { name, tiles: captions });
        grid.push(tiles);
    }
    let labels = GridLabels {
        title: "inputs, then prediction and truth per state (meshes; parts in false colour)".into(),
        rows: labels,
    };
    labelled(&tile_grid(&grid, tile), tile, &labels)
}

/// Writes [`reconstructions_sheet`] as PNG to `out`, atomically.
pub fn write_reconstructions_sheet(rows: &[SheetRow], tile: u32, out: &Path) -> Result<(), Error> {
    write_png(&reconstructions_sheet(rows, tile)?, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(paths: &[PathBuf]) -> Vec<String> {
        paths
            .iter()
            .map(|p| p.file_name().expect("a name").to_string_lossy().into_owned())
            .collect()
    }

    /// Folders without a ground truth: their categories come from their
    /// names. Each category's first sample in the list's order, the
    /// categories spread evenly when there are more than the sheet holds.
    #[test]
    fn the_sheet_takes_each_chosen_category_s_first_sample() {
        let dirs = |list: &[&str]| list.iter().map(|n| PathBuf::from("/nowhere").join(n)).collect();
        let few: Vec<PathBuf> =
            dirs(&["oven_2000001_s0", "door_2000000_s0", "oven_2000000_s0", "door_2000001_s0"]);
        assert_eq!(names(&sheet_samples(&few, 8)), ["door_2000000_s0", "oven_2000001_s0"]);
        let many: Vec<PathBuf> =
            (0..10).map(|i| PathBuf::from(format!("c{i}_2000000_s0"))).collect();
        let chosen = names(&sheet_samples(&many, 4));
        assert_eq!(chosen, ["c0_2000000_s0", "c2_2000000_s0", "c5_2000000_s0", "c7_2000000_s0"]);
        assert!(sheet_samples(&[], 8).is_empty());
    }
}
