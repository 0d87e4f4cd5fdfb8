//! Axis arithmetic shared by the charts: which values can be drawn, padded
//! axis ranges, round ticks on a log axis, and the number formats of tick
//! and value labels.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};

/// Values beyond this magnitude are skipped like non-finite ones: the axis
/// arithmetic (padding, spans, ticks) would overflow.
const LIMIT: f64 = 1e300;

/// Smallest and largest of `values` (already finite), `None` when empty.
pub(crate) fn min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Whether `v` can be drawn: finite and at most [`LIMIT`] in magnitude (and,
/// on a log axis, positive and at least `1 / LIMIT`).
pub(crate) fn plottable(v: f64, log: bool) -> bool {
    v.is_finite() && v.abs() <= LIMIT && (!log || v >= 1.0 / LIMIT)
}

/// The axis range for `values` (all [`plottable`]): a little wider than the
/// data, never empty nor narrower than a millionth of its magnitude (so the
/// ticks stay distinct numbers), a default one for no data.
pub(crate) fn padded_range(values: impl Iterator<Item = f64>, log: bool) -> std::ops::Range<f64> {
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
pub(crate) fn format_tick(v: &f64) -> String {
    format_number(*v, 4)
}

/// Tick labels of a linear axis spanning `span`: as [`format_tick`], with
/// the rounding noise of a zero tick (like `-5.6e-17`) printed as 0.
pub(crate) fn linear_tick_format(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| if v.abs() <= span.abs() * 1e-9 { "0".to_string() } else { format_tick(v) }
}

/// A value printed on a bar: 3 significant digits.
pub(crate) fn format_value(v: f64) -> String {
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

/// A log axis over a positive range, with round ticks even when the range
/// spans less than a decade: powers of ten, else 1-2-5 or 1…9 times them,
/// else (a range narrower than a factor of about 1.5) evenly spaced ones.
#[derive(Debug, Clone)]
pub(crate) struct LogAxis(pub(crate) std::ops::Range<f64>);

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
