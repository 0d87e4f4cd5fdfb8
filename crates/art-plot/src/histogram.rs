//! Histograms: [`histogram`] counts values in equal-width bins and draws
//! them as bars.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{linear_tick_format, min_max, plottable};
use crate::common::{chart_builder, grid, no_data};
use crate::{render, PlotError, FAMILY, PALETTE, TICK_SIZE};

/// A histogram of `values` in `bins` equal-width bins between their minimum
/// and maximum (`bins` 0 counts as 1); non-finite values are skipped. The
/// number of values counted is printed in the top-right corner.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<(), PlotError> {
    let finite: Vec<f64> = values.iter().copied().filter(|&v| plottable(v, false)).collect();
    let bins = bins.max(1);
    let (lo, hi) = match min_max(finite.iter().copied()) {
        None => (0.0, 1.0),
        Some((lo, hi)) if hi - lo <= lo.abs().max(hi.abs()) * 1e-6 => {
            let pad = if lo == 0.0 { 0.5 } else { lo.abs().max(hi.abs()) * 0.05 };
            (lo - pad, hi + pad)
        }
        Some(range) => range,
    };
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &v in &finite {
        let i = ((v - lo) / width).floor();
        let i = if i.is_finite() && i > 0.0 { (i as usize).min(bins - 1) } else { 0 };
        counts[i] += 1;
    }
    let max_count = counts.iter().copied().max().unwrap_or(0).max(1);

    let x_format = linear_tick_format(hi - lo);
    let y_format = linear_tick_format(max_count as f64);

    render(path, |root| {
        let y_range = 0.0..max_count as f64 * 1.1;
        let mut chart = chart_builder(root, title).build_cartesian_2d(lo..hi, y_range)?;
        grid(&mut chart.configure_mesh(), &x_format, &y_format)
            .disable_x_mesh()
            .x_desc(x_label)
            .y_desc("count")
            .draw()?;
        let bars = || {
            counts.iter().enumerate().filter(|(_, &c)| c > 0).map(|(i, &c)| {
                let x0 = lo + i as f64 * width;
                [(x0, 0.0), (x0 + width, c as f64)]
            })
        };
        let fill = PALETTE[0].mix(0.85).filled();
        chart.draw_series(bars().map(|corners| Rectangle::new(corners, fill)))?;
        // Thin white edges keep neighbouring bins apart.
        let edge = WHITE.stroke_width(1);
        chart.draw_series(bars().map(|corners| Rectangle::new(corners, edge)))?;
        if finite.is_empty() {
            no_data(root)?;
        } else {
            let style = TextStyle::from((FAMILY, TICK_SIZE).into_font())
                .pos(Pos::new(HPos::Right, VPos::Top));
            let (xs, ys) = chart.plotting_area().get_pixel_range();
            let n = format!("n = {}", finite.len());
            root.draw(&Text::new(n, (xs.end - 8, ys.start + 6), style))?;
        }
        Ok(())
    })
}
