//! Drawing pieces every chart shares: the chart layout (title, margins,
//! label areas), gridlines and tick labels, the legend placed where it hides
//! the least of the data, and the "no data" note of an empty chart.

use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::CoordTranslate;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{DrawResult, Root, FAMILY, HEIGHT, LABEL_SIZE, MARGIN, TICK_SIZE, TITLE_SIZE, WIDTH};

/// The layout every chart shares: the title on top, room for tick labels
/// and axis descriptions.
pub(crate) fn chart_builder<'a, 'b>(
    root: &'a Root<'b>,
    title: &str,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut builder = ChartBuilder::on(root);
    // The title's room is reserved also for an empty title, so the plot sits
    // in the same place whatever the title.
    builder
        .caption(title, (FAMILY, TITLE_SIZE))
        .margin(MARGIN)
        .x_label_area_size(48)
        .y_label_area_size(72);
    builder
}

/// Gridlines, tick labels and axis descriptions shared by every chart.
pub(crate) fn grid<'m, 'a, 'b, X, Y>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, BitMapBackend<'a>>,
    x_format: &'b dyn Fn(&f64) -> String,
    y_format: &'b dyn Fn(&f64) -> String,
) -> &'m mut MeshStyle<'a, 'b, X, Y, BitMapBackend<'a>>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    mesh.x_label_formatter(x_format)
        .y_label_formatter(y_format)
        .label_style((FAMILY, TICK_SIZE))
        .axis_desc_style((FAMILY, LABEL_SIZE))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(TRANSPARENT)
}

/// Draws the legend of `chart` (entries `names`) in the corner of the
/// plotting area where it covers the least of `obstacles` (rectangles
/// `[x0, y0, x1, y1]` in root pixels), the upper right one on a tie.
pub(crate) fn legend<'a, CT>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    names: &[&str],
    obstacles: &[[i32; 4]],
) -> DrawResult
where
    CT: CoordTranslate,
{
    let font = (FAMILY, LABEL_SIZE).into_font();
    let area = chart.plotting_area();
    let (xs, ys) = area.get_pixel_range();
    let mut text_w = 0;
    for name in names {
        text_w =
            text_w.max(area.estimate_text_size(name, &TextStyle::from(font.clone()))?.0 as i32);
    }
    // As plotters lays it out: 30 px for the key, 10 px margins, lines of
    // about 1.25 font sizes.
    let w = text_w + 30 + 20;
    let h = (names.len() as f64 * LABEL_SIZE * 1.25) as i32 + 20;
    let (aw, ah) = (xs.end - xs.start, ys.end - ys.start);
    let corners = [
        (SeriesLabelPosition::UpperRight, aw - w - 5, 5),
        (SeriesLabelPosition::UpperLeft, 5, 5),
        (SeriesLabelPosition::LowerRight, aw - w - 5, ah - h - 5),
        (SeriesLabelPosition::LowerLeft, 5, ah - h - 5),
    ];
    let covered = |x: i32, y: i32| -> i64 {
        let (x0, y0) = (xs.start + x - 3, ys.start + y - 3);
        let (x1, y1) = (x0 + w + 6, y0 + h + 6);
        obstacles
            .iter()
            .map(|o| {
                let dx = i64::from((x1.min(o[2]) - x0.max(o[0])).max(0));
                let dy = i64::from((y1.min(o[3]) - y0.max(o[1])).max(0));
                dx * dy
            })
            .sum()
    };
    let mut best = (i64::MAX, SeriesLabelPosition::UpperRight);
    for (position, x, y) in corners {
        let cost = covered(x, y);
        if cost < best.0 {
            best = (cost, position);
        }
    }
    chart
        .configure_series_labels()
        .position(best.1)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(font)
        .draw()?;
    Ok(())
}

/// "no data" in the middle of an empty chart.
pub(crate) fn no_data(root: &Root<'_>) -> DrawResult {
    let style = TextStyle::from((FAMILY, 20.0).into_font())
        .color(&RGBColor(120, 120, 120))
        .pos(Pos::new(HPos::Center, VPos::Center));
    root.draw(&Text::new("no data", (WIDTH as i32 / 2, HEIGHT as i32 / 2), style))?;
    Ok(())
}
