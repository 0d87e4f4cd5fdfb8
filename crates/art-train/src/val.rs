//! Validation image grids: every K steps, one fixed sample rendered by the
//! current network beside its ground truth — a row per state; columns: the
//! input image and the composite render, then for each part its
//! ground-truth image and its render (all on the sample's background).

use crate::config::TrainConfig;
use crate::data::{joint_kinds, TrainSample};
use crate::error::TrainError;
use crate::trainable::Trainable;
use art_core::formats::capture::Capture;
use art_render::{pixel_rays, render_on_host, Parts, Sampling};
use burn::module::Module;
use std::path::Path;

/// Rays per renderer call (bounds memory).
const CHUNK: usize = 4096;

/// Renders the grid of `sample` with the network as it is at `step` and
/// writes it to `path` (PNG, atomically).
pub fn write_validation_grid(
    net: &Trainable,
    sample: &TrainSample,
    cfg: &TrainConfig,
    step: usize,
    path: &Path,
) -> Result<(), TrainError> {
    let net = net.valid();
    let p = sample.parts;
    let out = net.model.forward(&sample.views, p)?;
    let options = cfg.render_options(step, sample.background, Sampling::Midpoint);
    let capture = Capture::read(&sample.dir)?;
    let states = net.model.config.states;
    let mut rows: Vec<Vec<Vec<[f32; 3]>>> = Vec::new(); // [state][tile][pixel]
    let mut labels = art_plot::GridLabels {
        title: format!(
            "{}: step {step} (per state: input, composite render; per part: truth, render)",
            sample.dir.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        ),
        rows: vec![],
    };
    let (mut tile_w, mut tile_h) = (0usize, 0usize);
    for t in 0..states {
        let Some(frame) = sample.supervision.iter().position(|v| v.state == t) else { continue };
        let view = &sample.supervision[frame];
        let (w, h) = (view.width, view.height);
        (tile_w, tile_h) = (w, h);
        let rays = pixel_rays(&view.camera, w, h);
        let parts = Parts::from_model_output(&out, t, joint_kinds(sample))?;
        let r = render_on_host(&net.decoder, &parts, &rays, &options, CHUNK)?;
        let (part_rgb, composite) = (r.parts_rgb, r.rgb);
        // The input image of the same frame, resized to the tile.
        let img = capture.load_image(frame)?;
        let (iw, ih) = (img.width as usize, img.height as usize);
        let input: Vec<[f32; 3]> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) * iw / w, (i / w) * ih / h);
                let o = 3 * (y * iw + x);
                [img.rgb[o], img.rgb[o + 1], img.rgb[o + 2]]
            })
            .collect();
        let bg = sample.background;
        let mut tiles = vec![input, composite];
        let mut captions = vec!["input".to_string(), "render".to_string()];
        for k in 0..part_rgb.len() {
            captions.push(format!("part {k} truth"));
            captions.push(format!("part {k} render"));
        }
        labels.rows.push(art_plot::RowLabels { name: format!("state {t}"), tiles: captions });
        for (k, rendered) in part_rgb.into_iter().enumerate() {
            let truth = view.parts[k]
                .iter()
                .map(|px| std::array::from_fn(|c| px[c] * px[3] + bg[c] * (1.0 - px[3])))
                .collect();
            tiles.push(truth);
            tiles.push(rendered);
        }
        rows.push(tiles);
    }
    let cols = rows.first().map_or(0, Vec::len);
    let (gw, gh) = (cols * tile_w, rows.len() * tile_h);
    let mut grid = image::RgbImage::new(gw.max(1) as u32, gh.max(1) as u32);
    for (r, tiles) in rows.iter().enumerate() {
        for (c, tile) in tiles.iter().enumerate() {
            for (i, px) in tile.iter().enumerate() {
                let (x, y) = (c * tile_w + i % tile_w, r * tile_h + i / tile_w);
                let v = px.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8);
                grid.put_pixel(x as u32, y as u32, image::Rgb(v));
            }
        }
    }
    let grid = art_plot::label_grid(&grid, (tile_w as u32, tile_h as u32), 0, &labels, path)?;
    let mut png = Vec::new();
    grid.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| art_core::Error::Image { path: path.to_path_buf(), source })?;
    art_core::atomic::write_file(path, &png)?;
    Ok(())
}

/// Per-part PSNR (dB) of `sample`'s training views, every pixel of every
/// supervision view: each part rendered alone by the network as it is,
/// against its per-part image on the background (the training loss's
/// targets, without its random choice of rays), the squared error averaged
/// over parts, pixels and channels. Samples at stratum midpoints.
pub fn training_view_psnr(
    net: &Trainable,
    sample: &TrainSample,
    cfg: &TrainConfig,
) -> Result<f64, TrainError> {
    let net = net.valid();
    let p = sample.parts;
    let out = net.model.forward(&sample.views, p)?;
    let options = cfg.render_options(cfg.steps, sample.background, Sampling::Midpoint);
    let bg = sample.background;
    let (mut sse, mut count) = (0.0f64, 0usize);
    for view in &sample.supervision {
        let (w, h) = (view.width, view.height);
        let rays = pixel_rays(&view.camera, w, h);
        let parts = Parts::from_model_output(&out, view.state, joint_kinds(sample))?;
        let r = render_on_host(&net.decoder, &parts, &rays, &options, CHUNK)?;
        for (k, rendered) in r.parts_rgb.iter().enumerate().take(p) {
            for (px, got) in view.parts[k].iter().zip(rendered) {
                for ch in 0..3 {
                    let truth = px[ch] * px[3] + bg[ch] * (1.0 - px[3]);
                    let d = (got[ch] - truth) as f64;
                    sse += d * d;
                    count += 1;
                }
            }
        }
    }
    let mse = sse / count.max(1) as f64;
    Ok(-10.0 * mse.max(1e-10).log10())
}
