//! Captions for pictures made of tiles (the demo's contact sheet, `art
//! preview`, the validation grids): a title above the whole picture, and per
//! row of tiles a name in a left margin and a caption over each tile
//! ("state 0 · view 1", "prediction", "part 2"), in the embedded font.

use super::{ensure_font, PlotError, FAMILY};
use image::{Rgb, RgbImage};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// What to write on a tiled picture.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridLabels {
    /// One line above everything (empty: no title band).
    pub title: String,
    /// One entry per row of tiles, top to bottom.
    pub rows: Vec<RowLabels>,
}

/// The labels of one row of tiles.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RowLabels {
    /// Written in the left margin, level with the row.
    pub name: String,
    /// One caption per tile, left to right (cut to the tile's width).
    pub tiles: Vec<String>,
}

// even sizes (see the note on font sizes in lib.rs)
const TITLE_SIZE: f64 = 16.0;
const CAPTION_SIZE: f64 = 10.0;
const TITLE_BAND: u32 = 24;
const CAPTION_BAND: u32 = 14;
const PAD: u32 = 6;

/// `grid`, made of rows of `tile = (w, h)` tiles laid `gap` pixels apart
/// from its top-left corner, returned with `labels` around it: the title
/// band on top, a caption band above each row, the row names on the left.
/// `out` is the file the picture is for (named in errors).
pub fn label_grid(
    grid: &RgbImage,
    tile: (u32, u32),
    gap: u32,
    labels: &GridLabels,
    out: &Path,
) -> Result<RgbImage, PlotError> {
    let draw_error = |message: String| PlotError::Draw { path: out.to_path_buf(), message };
    if !ensure_font() {
        return Err(draw_error("the embedded font (DejaVu Sans) could not be loaded".into()));
    }
    let (tw, th) = (tile.0.max(1), tile.1.max(1));
    let caption = TextStyle::from((FAMILY, CAPTION_SIZE).into_font()).color(&RGBColor(30, 30, 30));
    let name_style = TextStyle::from((FAMILY, CAPTION_SIZE + 2.0).into_font()).color(&BLACK);
    let title_style = TextStyle::from((FAMILY, TITLE_SIZE).into_font()).color(&BLACK);

    // the left margin fits the widest row name
    let mut scratch = [0u8; 3];
    let measure = BitMapBackend::with_buffer(&mut scratch, (1, 1)).into_drawing_area();
    let mut margin = 0u32;
    for row in &labels.rows {
        if !row.name.is_empty() {
            let (w, _) = measure
                .estimate_text_size(&row.name, &name_style)
                .map_err(|e| draw_error(e.to_string()))?;
            margin = margin.max(w + 2 * PAD);
        }
    }
    let title_band = if labels.title.is_empty() { 0 } else { TITLE_BAND };
    let rows = labels.rows.len().max(((grid.height() + gap) / (th + gap)) as usize) as u32;
    // no captions at all: no caption bands
    let band = if labels.rows.is_empty() { 0 } else { CAPTION_BAND };
    let (w, h) = (margin + grid.width(), title_band + rows * band + grid.height());
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        let text = |s: &str, style: &TextStyle, x: i32, y: i32| {
            root.draw(&Text::new(s.to_string(), (x, y), style.clone()))
                .map_err(|e| draw_error(e.to_string()))
        };
        if title_band > 0 {
            let style = title_style.pos(Pos::new(HPos::Left, VPos::Center));
            text(&labels.title, &style, PAD as i32, (TITLE_BAND / 2) as i32)?;
        }
        for (r, row) in labels.rows.iter().enumerate() {
            let top = title_band + r as u32 * (band + th + gap);
            if !row.name.is_empty() {
                let style = name_style.pos(Pos::new(HPos::Left, VPos::Center));
                text(&row.name, &style, PAD as i32, (top + CAPTION_BAND + th / 2) as i32)?;
            }
            for (c, s) in row.tiles.iter().enumerate() {
                let fitted = fit(&measure, s, &caption, tw.saturating_sub(2))
                    .map_err(|e| draw_error(e.to_string()))?;
                let style = caption.pos(Pos::new(HPos::Center, VPos::Center));
                let x = margin + c as u32 * (tw + gap) + tw / 2;
                text(&fitted, &style, x as i32, (top + CAPTION_BAND / 2) as i32)?;
            }
        }
        root.present().map_err(|e| draw_error(e.to_string()))?;
    }
    let mut image = RgbImage::from_raw(w, h, buffer)
        .ok_or_else(|| draw_error("the pixel buffer has the wrong size".into()))?;
    // each row of tiles (with the gap under it) moves down by its bands
    for r in 0..rows {
        let y0 = r * (th + gap);
        if y0 >= grid.height() {
            break;
        }
        let strip_h = (th + gap).min(grid.height() - y0);
        let strip = image::imageops::crop_imm(grid, 0, y0, grid.width(), strip_h).to_image();
        let y = title_band + r * (band + th + gap) + band;
        image::imageops::replace(&mut image, &strip, margin as i64, y as i64);
    }
    // a thin rule under the title
    if title_band > 0 {
        for x in 0..w {
            image.put_pixel(x, title_band - 1, Rgb([200, 200, 200]));
        }
    }
    Ok(image)
}

/// `s`, cut (with "…") until it is at most `width` pixels wide.
fn fit<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    s: &str,
    style: &TextStyle,
    width: u32,
) -> Result<String, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chars: Vec<char> = s.chars().collect();
    let mut text = s.to_string();
    while !chars.is_empty() && area.estimate_text_size(&text, style)?.0 > width {
        chars.pop();
        text = chars.iter().collect::<String>() + "…";
    }
    Ok(if chars.is_empty() { String::new() } else { text })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(cols: u32, rows: u32, tile: u32, gap: u32) -> RgbImage {
        RgbImage::from_fn(cols * (tile + gap), rows * (tile + gap), |x, y| {
            if x % (tile + gap) < tile && y % (tile + gap) < tile {
                Rgb([200, 30, 30])
            } else {
                Rgb([40, 40, 40])
            }
        })
    }

    fn labels() -> GridLabels {
        GridLabels {
            title: "sample_0001".into(),
            rows: vec![
                RowLabels { name: "input".into(), tiles: vec!["s0 v0".into(), "s0 v1".into()] },
                RowLabels {
                    name: "prediction".into(),
                    tiles: vec!["s0 mesh".into(), "a very long caption indeed".into()],
                },
            ],
        }
    }

    #[test]
    fn labels_add_bands_and_keep_every_tile() {
        let g = grid(2, 2, 48, 2);
        let out = label_grid(&g, (48, 48), 2, &labels(), Path::new("x.png")).expect("labels");
        assert!(out.width() > g.width(), "a margin for the row names");
        assert_eq!(out.height(), g.height() + TITLE_BAND + 2 * CAPTION_BAND);
        // every tile pixel of the grid is in the output, moved by the bands
        let margin = out.width() - g.width();
        for r in 0..2u32 {
            for c in 0..2u32 {
                let (x, y) = (c * 50 + 10, r * 50 + 10);
                let (ox, oy) = (margin + x, TITLE_BAND + (r + 1) * CAPTION_BAND + y);
                assert_eq!(out.get_pixel(ox, oy), g.get_pixel(x, y), "tile {r},{c}");
            }
        }
        // some text was drawn in the title band and in the caption bands
        let dark = |y0: u32, y1: u32| {
            (y0..y1).any(|y| (0..out.width()).any(|x| out.get_pixel(x, y)[0] < 128))
        };
        assert!(dark(0, TITLE_BAND - 1), "title");
        assert!(dark(TITLE_BAND, TITLE_BAND + CAPTION_BAND), "captions of row 0");
    }

    #[test]
    fn long_captions_are_cut_to_their_tile() {
        let mut scratch = [0u8; 3];
        let area = BitMapBackend::with_buffer(&mut scratch, (1, 1)).into_drawing_area();
        assert!(ensure_font());
        let style = TextStyle::from((FAMILY, CAPTION_SIZE).into_font());
        let s = fit(&area, "a very long caption indeed", &style, 40).expect("fit");
        assert!(
            s.ends_with('…') && area.estimate_text_size(&s, &style).expect("size").0 <= 40,
            "{s}"
        );
        assert_eq!(fit(&area, "ok", &style, 40).expect("fit"), "ok");
    }

    #[test]
    fn no_labels_give_the_grid_back() {
        let g = grid(3, 1, 16, 0);
        let out = label_grid(&g, (16, 16), 0, &GridLabels::default(), Path::new("x.png"))
            .expect("labels");
        assert_eq!(out, g);
    }
}
