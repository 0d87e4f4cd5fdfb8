//! Grouped bar charts: [`bar_chart`] draws one group of bars per category
//! (e.g. the per-category metrics of a benchmark report), one bar per
//! method, on a category x axis.

use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{format_tick, format_value, linear_tick_format, min_max, plottable};
use crate::common::{chart_builder, grid, legend, no_data};
use crate::{render, PlotError, FAMILY, PALETTE, TICK_SIZE};

/// Bar charts with at most this many bars print each value at its bar's end.
const VALUE_LABEL_MAX_BARS: usize = 30;
/// Category names longer than this are cut under a bar chart.
const MAX_CATEGORY_CHARS: usize = 18;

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
