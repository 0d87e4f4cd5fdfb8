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

use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

mod labels;
pub use labels::{label_grid, GridLabels, RowLabels};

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

/// Series with at most this many points also get a marker at each point, so
/// a single point (or a handful) is visible.
const MARKER_MAX_POINTS: usize = 50;
/// Bar charts with at most this many bars print each value at its bar's end.
const VALUE_LABEL_MAX_BARS: usize = 30;
/// Values beyond this magnitude are skipped like non-finite ones: the axis
/// arithmetic (padding, spans, ticks) would overflow.
const LIMIT: f64 = 1e300;
/// Category names longer than this are cut under a bar chart.
const MAX_CATEGORY_CHARS: usize = 18;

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

/// A grouped bar chart: one group of bars per category (`groups[i].0`, along
/// the x axis), in each group one bar per method (e.g. "ART" and "mean
/// prior"), coloured by method with a legend. Methods are ordered by first
/// appearance; a method missing from a group leaves a gap, non-finite values
/// are skipped. With few bars each value is printed at the end of its bar.
pub fn bar_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<(String, f64)>)],
) -> Result<(), PlotError> {
    let mut methods: Vec<&str> = Vec::new();
    for (_, bars) in groups {
        for (m, _) in bars {
            if !methods.contains(&m.as_str()) {
                methods.push(m);
            }
        }
    }
    let values = || {
        groups.iter().flat_map(|(_, b)| b.iter().map(|(_, v)| *v)).filter(|&v| plottable(v, false))
    };
    let (lo, hi) = match min_max(values()) {
        None => (0.0, 1.0),
        Some((lo, hi)) => {
            let (lo, hi) = (lo.min(0.0), hi.max(0.0));
            if lo == hi {
                (0.0, 1.0)
            } else {
                // Room beyond the bars for their value labels and the legend.
                let span = hi - lo;
                let bottom = if lo < 0.0 { lo - 0.08 * span } else { lo };
                let top = if hi > 0.0 { hi + 0.22 * span } else { hi + 0.05 * span };
                (bottom, top)
            }
        }
    };
    let n_groups = groups.len().max(1);
    let n_methods = methods.len().max(1);
    let n_bars = values().count();
    let bar_width = 0.8 / n_methods as f64;
    // Category names: smaller when there are many, long ones cut.
    let tick_size = if n_groups > 8 { 12.0 } else { TICK_SIZE };
    let names: Vec<String> =
        groups.iter().map(|(name, _)| truncate(name, MAX_CATEGORY_CHARS)).collect();
    // Bars of one method: (group, value), finite values only.
    let bars_of = |method: &str| -> Vec<(usize, f64)> {
        groups
            .iter()
            .enumerate()
            .flat_map(|(g, (_, bars))| {
                bars.iter()
                    .filter(|(name, v)| name == method && plottable(*v, false))
                    .map(move |(_, v)| (g, *v))
            })
            .collect()
    };
    let gap = 0.06 * bar_width;
    let bar_corners = |g: usize, m: usize, v: f64| {
        let x0 = g as f64 - 0.4 + m as f64 * bar_width;
        [(x0 + gap, 0.0), (x0 + bar_width - gap, v)]
    };
    let value_labels = n_bars <= VALUE_LABEL_MAX_BARS;
    let value_size = if n_bars > 12 { 10.0 } else { 12.0 };

    render(path, |root| {
        let x_range = CategoryAxis { n: n_groups };
        let mut chart = chart_builder(root, title).build_cartesian_2d(x_range, lo..hi)?;
        // When the names do not fit under their groups, only every `step`-th
        // is written.
        let tick_style = TextStyle::from((FAMILY, tick_size).into_font());
        let mut widest = 0;
        for name in &names {
            widest = widest.max(root.estimate_text_size(name, &tick_style)?.0);
        }
        let plot_width = chart.plotting_area().dim_in_pixel().0;
        let step = ((widest + 8) as usize * n_groups).div_ceil(plot_width.max(1) as usize).max(1);
        let category = |x: &f64| {
            let i = x.round();
            if i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        };
        let y_format = linear_tick_format(hi - lo);
        grid(&mut chart.configure_mesh(), &format_tick, &y_format)
            .disable_x_mesh()
            .x_labels(n_groups.div_ceil(step))
            .x_label_formatter(&category)
            .x_label_style(tick_style)
            .y_desc(y_label)
            .draw()?;
        if lo < 0.0 {
            let zero = [(-0.5, 0.0), (n_groups as f64 - 0.5, 0.0)];
            chart.draw_series(std::iter::once(PathElement::new(zero, BLACK.stroke_width(1))))?;
        }
        let mut obstacles = Vec::new();
        for (m, &method) in methods.iter().enumerate() {
            let colour = PALETTE[m % PALETTE.len()];
            let bars = bars_of(method);
            for &(g, v) in &bars {
                let [a, b] = bar_corners(g, m, v);
                let (a, b) = (chart.backend_coord(&a), chart.backend_coord(&b));
                // The value label sits beyond the bar's end.
                let label = if value_labels { value_size as i32 + 4 } else { 0 };
                let (top, bottom) = if v >= 0.0 { (b.1 - label, a.1) } else { (a.1, b.1 + label) };
                obstacles.push([a.0, top, b.0, bottom]);
            }
            chart
                .draw_series(
                    bars.iter()
                        .map(|&(g, v)| Rectangle::new(bar_corners(g, m, v), colour.filled())),
                )?
                .label(method)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 14, y + 6)], colour.filled())
                });
        }
        if value_labels {
            for (m, &method) in methods.iter().enumerate() {
                chart.draw_series(bars_of(method).into_iter().map(|(g, v)| {
                    let [(x0, _), (x1, _)] = bar_corners(g, m, v);
                    let (anchor, dy) = if v >= 0.0 { (VPos::Bottom, -2) } else { (VPos::Top, 2) };
                    let style = TextStyle::from((FAMILY, value_size).into_font())
                        .pos(Pos::new(HPos::Center, anchor));
                    EmptyElement::at(((x0 + x1) / 2.0, v))
                        + Text::new(format_value(v), (0, dy), style)
                }))?;
            }
        }
        if !methods.is_empty() {
            legend(&mut chart, &methods, &obstacles)?;
        }
        if n_bars == 0 {
            no_data(root)?;
        }
        Ok(())
    })
}

/// The x axis of a bar chart: group `i` is centred on `i`, the axis runs from
/// -0.5 to `n - 0.5`, and the ticks (category names) sit on group centres.
#[derive(Debug, Clone, Copy)]
struct CategoryAxis {
    n: usize,
}

impl Ranged for CategoryAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value + 0.5) / self.n as f64;
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        let max = hint.max_num_points();
        if max == 0 {
            return Vec::new();
        }
        let step = self.n.div_ceil(max).max(1);
        (0..self.n).step_by(step).map(|i| i as f64).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        -0.5..self.n as f64 - 0.5
    }
}

/// A log axis over a positive range, with round ticks even when the range
/// spans less than a decade: powers of ten, else 1-2-5 or 1…9 times them,
/// else (a range narrower than a factor of about 1.5) evenly spaced ones.
#[derive(Debug, Clone)]
struct LogAxis(std::ops::Range<f64>);

impl Ranged for LogAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (lo, hi) = (self.0.start.ln(), self.0.end.ln());
        let t = (value.ln() - lo) / (hi - lo);
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        let max = hint.max_num_points();
        if max == 0 {
            return Vec::new();
        }
        let (lo, hi) = (self.0.start, self.0.end);
        if !(lo > 0.0 && lo < hi && hi.is_finite()) {
            return Vec::new();
        }
        let ticks = |multiples: &[f64]| -> Vec<f64> {
            let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
            (first..=last)
                .flat_map(|k| multiples.iter().map(move |m| m * 10f64.powi(k)))
                .filter(|&v| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9))
                .collect::<Vec<f64>>()
        };
        let decades = ticks(&[1.0]);
        if decades.len() > max {
            let step = decades.len().div_ceil(max);
            return decades.into_iter().step_by(step).collect();
        }
        let mut best = decades;
        for multiples in [&[1.0, 2.0, 5.0][..], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]] {
            if best.len() >= 3 {
                break;
            }
            let richer = ticks(multiples);
            if richer.len() > max {
                break;
            }
            best = richer;
        }
        if best.len() >= 2 {
            best
        } else {
            linear_ticks(lo, hi, max.min(6))
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.0.clone()
    }
}

/// At most `max` round, evenly spaced values in `[lo, hi]`.
fn linear_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    let raw = (hi - lo) / max.max(1) as f64;
    if !(raw > 0.0 && raw.is_finite()) {
        return vec![lo];
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

type DrawResult = Result<(), Box<dyn StdError>>;
type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// The layout every chart shares: the title on top, room for tick labels
/// and axis descriptions.
fn chart_builder<'a, 'b>(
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
fn grid<'m, 'a, 'b, X, Y>(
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

/// Draws the legend of `chart` (entries `names`) in the corner of the
/// plotting area where it covers the least of `obstacles` (rectangles
/// `[x0, y0, x1, y1]` in root pixels), the upper right one on a tie.
fn legend<'a, CT>(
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
fn no_data(root: &Root<'_>) -> DrawResult {
    let style = TextStyle::from((FAMILY, 20.0).into_font())
        .color(&RGBColor(120, 120, 120))
        .pos(Pos::new(HPos::Center, VPos::Center));
    root.draw(&Text::new("no data", (WIDTH as i32 / 2, HEIGHT as i32 / 2), style))?;
    Ok(())
}

/// Smallest and largest of `values` (already finite), `None` when empty.
fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Whether `v` can be drawn: finite and at most [`LIMIT`] in magnitude (and,
/// on a log axis, positive and at least `1 / LIMIT`).
fn plottable(v: f64, log: bool) -> bool {
    v.is_finite() && v.abs() <= LIMIT && (!log || v >= 1.0 / LIMIT)
}

/// The axis range for `values` (all [`plottable`]): a little wider than the
/// data, never empty nor narrower than a millionth of its magnitude (so the
/// ticks stay distinct numbers), a default one for no data.
fn padded_range(values: impl Iterator<Item = f64>, log: bool) -> std::ops::Range<f64> {
    match (min_max(values), log) {
        (None, false) => 0.0..1.0,
        (None, true) => 0.1..10.0,
        (Some((lo, hi)), true) => {
            // Padded in decades: 5 % of the span, at least 0.3 (a factor 2).
            let (l, h) = (lo.log10(), hi.log10());
            let pad = ((h - l) * 0.05).max(if h > l { 0.02 } else { 0.3 });
            let bound = |e: f64| 10f64.powf(e.clamp(-305.0, 305.0));
            bound(l - pad)..bound(h + pad)
        }
        (Some((lo, hi)), false) => {
            let magnitude = lo.abs().max(hi.abs());
            let pad = if magnitude == 0.0 {
                1.0
            } else if hi > lo {
                ((hi - lo) * 0.05).max(magnitude * 1e-6)
            } else {
                magnitude * 0.1
            };
            lo - pad..hi + pad
        }
    }
}

/// A tick label: ticks are round numbers, so up to 4 significant digits.
fn format_tick(v: &f64) -> String {
    format_number(*v, 4)
}

/// Tick labels of a linear axis spanning `span`: as [`format_tick`], with
/// the rounding noise of a zero tick (like `-5.6e-17`) printed as 0.
fn linear_tick_format(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| if v.abs() <= span.abs() * 1e-9 { "0".to_string() } else { format_tick(v) }
}

/// A value printed on a bar: 3 significant digits.
fn format_value(v: f64) -> String {
    format_number(v, 3)
}

/// `v` with at most `digits` significant digits and no trailing zeros,
/// scientific notation for very large or small magnitudes.
fn format_number(v: f64, digits: usize) -> String {
    let a = v.abs();
    let digits = digits.max(1);
    if a == 0.0 {
        return "0".to_string();
    }
    if !a.is_finite() {
        return v.to_string();
    }
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.prec$e}", prec = digits - 1);
        match s.split_once('e') {
            Some((mantissa, exponent)) => format!("{}e{exponent}", trim(mantissa)),
            None => s,
        }
    } else {
        let decimals = (digits as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
        trim(&format!("{v:.decimals$}"))
    }
}

/// `name` cut to `max_chars` characters, with an ellipsis when cut.
fn truncate(name: &str, max_chars: usize) -> String {
    if name.chars().count() <= max_chars {
        name.to_string()
    } else {
        let mut s: String = name.chars().take(max_chars.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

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
