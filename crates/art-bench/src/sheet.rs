//! The contact sheet of one reconstruction (`art demo`): a row of the
//! input views of every state, then for the prediction and the ground truth
//! a row each with, per state, the textured meshes and the parts in false
//! colour, seen from the first input camera of that state.

use art_core::formats::capture::Capture;
use art_core::{ArticulatedObject, Error};
use art_data::preview::{labelled, part_color, tile_grid, write_png};
use art_plot::{GridLabels, RowLabels};
use art_raster::{MeshInstance, RenderSettings, Renderer};
use image::{Rgb, RgbImage};
use std::path::Path;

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
            let img = cap.load_image(i)?;
            let im = to_image(img.width, img.height, |p| {
                std::array::from_fn(|c| (img.rgb[3 * p + c].clamp(0.0, 1.0) * 255.0).round() as u8)
            });
            inputs.push(resize(&im));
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
