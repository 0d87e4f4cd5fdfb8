//! Benchmark tables: per-sample [`Metrics`] summarised as mean ± standard
//! deviation per category and overall, and written as Markdown laid out like
//! the paper's tables (a row per category, then "Overall"; a column per
//! metric).

use crate::Metrics;
use serde::Serialize;

/// One column of the tables: the `Metrics` field, its header and decimals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The field name in `metrics.json`.
    pub key: &'static str,
    /// The header, with ↑ (higher is better) or ↓.
    pub header: &'static str,
    /// Decimals shown.
    pub decimals: usize,
}

/// The columns, in `metrics.json` order.
pub const COLUMNS: [Column; 10] = [
    Column { key: "psnr", header: "PSNR↑", decimals: 2 },
    Column { key: "lpips", header: "LPIPS↓", decimals: 3 },
    Column { key: "chamfer", header: "CD↓", decimals: 4 },
    Column { key: "fscore", header: "F-score↑", decimals: 3 },
    Column { key: "giou_dist", header: "gIoU dist↓", decimals: 3 },
    Column { key: "centroid_dist", header: "cDist↓", decimals: 3 },
    Column { key: "motion_type_acc", header: "Type acc↑", decimals: 3 },
    Column { key: "axis_err_deg", header: "Axis err (°)↓", decimals: 2 },
    Column { key: "pivot_err", header: "Pivot err↓", decimals: 3 },
    Column { key: "runtime_s", header: "Runtime (s)↓", decimals: 2 },
];

impl Metrics {
    /// The values in [`COLUMNS`] order.
    pub fn values(&self) -> [Option<f64>; 10] {
        [
            self.psnr,
            self.lpips,
            self.chamfer,
            self.fscore,
            self.giou_dist,
            self.centroid_dist,
            self.motion_type_acc,
            self.axis_err_deg,
            self.pivot_err,
            self.runtime_s,
        ]
    }
}

/// Mean and population standard deviation (`ddof = 0`, numpy's default) of
/// the samples where a metric is defined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
    /// Samples that had a value.
    pub count: usize,
}

impl MeanStd {
    /// `None` for no values.
    pub fn of(values: &[f64]) -> Option<MeanStd> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Some(MeanStd { mean, std: var.sqrt(), count: values.len() })
    }
}

/// One row: a category (or "Overall").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    pub category: String,
    /// Samples in the row.
    pub samples: usize,
    /// Per column of [`COLUMNS`]: mean ± std over the samples where the
    /// metric is defined, `None` where none is.
    pub stats: Vec<Option<MeanStd>>,
}

/// Per-category and overall statistics of a benchmark.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Categories in the order they first appear in the records.
    pub categories: Vec<SummaryRow>,
    /// Every record together (not the mean of the category means).
    pub overall: SummaryRow,
}

fn row(category: String, metrics: &[&Metrics]) -> SummaryRow {
    let stats = (0..COLUMNS.len())
        .map(|c| {
            let vals: Vec<f64> =
                metrics.iter().filter_map(|m| m.values()[c]).filter(|v| v.is_finite()).collect();
            MeanStd::of(&vals)
        })
        .collect();
    SummaryRow { category, samples: metrics.len(), stats }
}

/// Mean ± std of each metric per category and over all records, skipping
/// undefined (`None`) values (each statistic says how many it saw).
pub fn summarise(records: &[(String, Metrics)]) -> Summary {
    let mut order: Vec<&str> = Vec::new();
    for (c, _) in records {
        if !order.contains(&c.as_str()) {
            order.push(c);
        }
    }
    let categories = order
        .iter()
        .map(|&c| {
            let ms: Vec<&Metrics> = records.iter().filter(|r| r.0 == c).map(|r| &r.1).collect();
            row(c.to_string(), &ms)
        })
        .collect();
    let all: Vec<&Metrics> = records.iter().map(|r| &r.1).collect();
    Summary { categories, overall: row("Overall".into(), &all) }
}

impl Summary {
    /// A Markdown table: header `| Category | N | PSNR↑ | … |`, a row per
    /// category then **Overall**, cells `mean ± std` (`–` where undefined).
    pub fn to_markdown(&self) -> String {
        let mut out = String::from("| Category | N |");
        for c in &COLUMNS {
            out.push_str(&format!(" {} |", c.header));
        }
        out.push_str("\n|:--|--:|");
        for _ in &COLUMNS {
            out.push_str("--:|");
        }
        out.push('\n');
        let mut line = |r: &SummaryRow, bold: bool| {
            let name = if bold { format!("**{}**", r.category) } else { r.category.clone() };
            out.push_str(&format!("| {name} | {} |", r.samples));
            for (c, s) in COLUMNS.iter().zip(&r.stats) {
                match s {
                    Some(s) => {
                        out.push_str(&format!(" {:.d$} ± {:.d$} |", s.mean, s.std, d = c.decimals))
                    }
                    None => out.push_str(" – |"),
                }
            }
            out.push('\n');
        };
        for r in &self.categories {
            line(r, false);
        }
        line(&self.overall, true);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(psnr: f64, pivot: Option<f64>) -> Metrics {
        Metrics { psnr: Some(psnr), pivot_err: pivot, ..Default::default() }
    }

    #[test]
    fn per_category_and_overall_statistics_skip_undefined_values() {
        let records = vec![
            ("laptop".to_string(), m(20.0, Some(0.1))),
            ("storage".to_string(), m(30.0, None)),
            ("laptop".to_string(), m(24.0, None)),
        ];
        let s = summarise(&records);
        assert_eq!(s.categories.len(), 2);
        assert_eq!(s.categories[0].category, "laptop");
        let laptop_psnr = s.categories[0].stats[0].expect("psnr");
        assert_eq!((laptop_psnr.mean, laptop_psnr.std, laptop_psnr.count), (22.0, 2.0, 2));
        let pivot = s.categories[0].stats[8].expect("pivot");
        assert_eq!((pivot.mean, pivot.count), (0.1, 1));
        assert!(s.categories[1].stats[8].is_none());
        let all = s.overall.stats[0].expect("psnr");
        assert!((all.mean - 74.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.overall.samples, 3);
        let md = s.to_markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 5, "{md}");
        assert!(lines[0].starts_with("| Category | N | PSNR↑ | LPIPS↓ | CD↓ |"));
        assert!(lines[2].starts_with("| laptop | 2 | 22.00 ± 2.00 | – |"), "{}", lines[2]);
        assert!(lines[4].starts_with("| **Overall** | 3 | 24.67 ± "), "{}", lines[4]);
        assert_eq!(lines[2].matches('|').count(), 13);
    }
}
