//! Line charts: [`Series`], [`smooth`] and [`line_chart`] (training curves
//! such as `loss.png` on a log axis and `psnr.png`), with the line drawing
//! that keeps noisy raw curves thin and smoothed ones bold.

use std::path::Path;

use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::axis::{format_tick, linear_tick_format, min_max, padded_range, plottable, LogAxis};
use crate::common::{chart_builder, grid, legend, no_data};
use crate::{render, DrawResult, PlotError, PALETTE};

/// Series with at most this many points also get a marker at each point, so
/// a single point (or a handful) is visible.
const MARKER_MAX_POINTS: usize = 50;

/// One named curve of a line chart. An empty name leaves it out of the legend.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a name and its `(x, y)` points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points }
    }
}

/// Centred running mean of `points` over `window` points (truncated at the
/// ends), for drawing a smoothed curve over a noisy one. Points with a
/// non-finite coordinate are dropped first; the result has one point per
/// remaining point, at the same x, so it does not lag behind the raw curve.
/// `window` 0 or 1 returns the finite points unchanged.
pub fn smooth(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> =
        points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    if window <= 1 || finite.len() <= 1 {
        return finite;
    }
    let n = finite.len();
    let mut prefix = Vec::with_capacity(n + 1);
    let mut sum = 0.0f64;
    prefix.push(sum);
    for &(_, y) in &finite {
        sum += y;
        prefix.push(sum);
    }
    let before = (window - 1) / 2;
    let after = window / 2;
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(before);
            let hi = (i + after + 1).min(n);
            (finite[i].0, (prefix[hi] - prefix[lo]) / (hi - lo) as f64)
        })
        .collect()
}

/// A line chart of `series` (one colour each, a legend for the named ones):
/// training curves such as `loss.png` (`log_y = true`) and `psnr.png`.
/// Points with a non-finite coordinate are skipped (so are magnitudes beyond
/// 1e300), and so are points with `y <= 0` (or below 1e-300) on a log axis. Thousands of points per series are fine.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<(), PlotError> {
    let kept: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|s| {
            let points = s
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| plottable(x, false) && plottable(y, log_y))
                .collect();
            (s.name.as_str(), points)
        })
        .collect();
    let all = || kept.iter().flat_map(|(_, p)| p.iter().copied());
    let empty = all().next().is_none();
    let x_range = padded_range(all().map(|p| p.0), false);
    let y_range = padded_range(all().map(|p| p.1), log_y);

    let x_format = linear_tick_format(x_range.end - x_range.start);
    let y_format = linear_tick_format(y_range.end - y_range.start);

    render(path, |root| {
        let mut builder = chart_builder(root, title);
        if log_y {
            let mut chart = builder.build_cartesian_2d(x_range, LogAxis(y_range))?;
            grid(&mut chart.configure_mesh(), &x_format, &format_tick)
                .x_desc(x_label)
                .y_desc(y_label)
                .draw()?;
            draw_lines(&mut chart, &kept)?;
        } else {
            let mut chart = builder.build_cartesian_2d(x_range, y_range)?;
            grid(&mut chart.configure_mesh(), &x_format, &y_format)
                .x_desc(x_label)
                .y_desc(y_label)
                .draw()?;
            draw_lines(&mut chart, &kept)?;
        }
        if empty {
            no_data(root)?;
        }
        Ok(())
    })
}

/// Draws each series and the legend of the named ones. A smooth series is a
/// 2-pixel line; a jagged one (noisy raw values: its path is much longer
/// than it is wide) a thin, lighter line, so a smoothed curve drawn over it
/// stands out. Series with few points also get a marker at each point.
///
/// Lines are drawn as 1-pixel polylines (thickened by drawing copies one
/// pixel apart) rather than with plotters' wide strokes, whose mitred
/// corners throw long spikes at the sharp turns of noisy data.
fn draw_lines<'a, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, Y>>,
    series: &[(&str, Vec<(f64, f64)>)],
) -> DrawResult
where
    Y: Ranged<ValueType = f64>,
{
    let area = chart.plotting_area().strip_coord_spec();
    let (ox, oy) = area.get_base_pixel();
    let mut names = Vec::new();
    let mut obstacles = Vec::new();
    for (i, (name, points)) in series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        // Pixels relative to the plotting area, repeated ones dropped.
        let mut pixels: Vec<(i32, i32)> = Vec::with_capacity(points.len());
        for p in points {
            let (x, y) = chart.backend_coord(p);
            let pixel = (x - ox, y - oy);
            if pixels.last() != Some(&pixel) {
                pixels.push(pixel);
            }
        }
        let jagged = is_jagged(&pixels);
        let style = if jagged { colour.mix(0.55).stroke_width(1) } else { colour.stroke_width(1) };
        let offsets: &[(i32, i32)] =
            if jagged { &[(0, 0)] } else { &[(0, 0), (1, 0), (0, 1), (1, 1)] };
        if pixels.len() >= 2 {
            for &(dx, dy) in offsets {
                let shifted: Vec<(i32, i32)> =
                    pixels.iter().map(|&(x, y)| (x + dx, y + dy)).collect();
                area.draw(&PathElement::new(shifted, style))?;
            }
        }
        if points.len() <= MARKER_MAX_POINTS {
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        }
        if !name.is_empty() {
            names.push(*name);
            let key = if jagged { style } else { colour.stroke_width(3) };
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], key));
        }
        // What the legend should not hide: the curve, sampled every few pixels.
        for (k, &(x, y)) in pixels.iter().enumerate() {
            let (x, y) = (x + ox, y + oy);
            obstacles.push([x - 3, y - 3, x + 3, y + 3]);
            if let Some(&(nx, ny)) = pixels.get(k + 1) {
                let (nx, ny) = (nx + ox, ny + oy);
                let steps = (x - nx).abs().max((y - ny).abs()) / 4;
                for s in 1..steps {
                    let t = f64::from(s) / f64::from(steps);
                    let px = x + (t * f64::from(nx - x)) as i32;
                    let py = y + (t * f64::from(ny - y)) as i32;
                    obstacles.push([px - 1, py - 1, px + 1, py + 1]);
                }
            }
        }
    }
    if !names.is_empty() {
        legend(chart, &names, &obstacles)?;
    }
    Ok(())
}

/// Whether a pixel path zigzags: it is more than 4 times as long as it is
/// wide (a smooth curve across a chart is 1 to 2 times).
fn is_jagged(pixels: &[(i32, i32)]) -> bool {
    let Some((lo, hi)) = min_max(pixels.iter().map(|p| f64::from(p.0))) else {
        return false;
    };
    let length: f64 = pixels
        .windows(2)
        .map(|w| f64::from(w[1].0 - w[0].0).hypot(f64::from(w[1].1 - w[0].1)))
        .sum();
    length > 4.0 * (hi - lo).max(20.0)
}
