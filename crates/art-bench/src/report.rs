//! `report.md` and the plots of a benchmark: the per-category tables of the
//! model and of the mean-prior baseline (laid out like the paper's Tables 1
//! and 2), an overall side-by-side comparison, per-metric histograms and
//! per-category bars.

use crate::run::{BenchError, Failure, Record};
use art_eval::summary::COLUMNS;
use art_eval::{summarise, Summary};
use art_plot::{bar_chart, histogram};
use std::path::{Path, PathBuf};

/// What the report says about the run.
#[derive(Debug, Clone)]
pub struct ReportInfo {
    /// The benchmarked dataset folder.
    pub data: String,
    /// The weights folder.
    pub weights: String,
    /// The training split the baseline was fitted on, if any.
    pub baseline_data: Option<String>,
    /// Wall-clock seconds of the whole benchmark.
    pub seconds: f64,
    /// The samples that could not be reconstructed or scored.
    pub failures: Vec<Failure>,
    /// With `art benchmark --looks`: the model on the same samples
    /// rendered again with random looks (the shift report).
    pub looks: Option<Vec<Record>>,
}

/// Metrics drawn as histograms and per-category bars, with their plot names.
const PLOTTED: [(&str, &str); 6] = [
    ("giou_dist", "gIoU distance"),
    ("centroid_dist", "centroid distance"),
    ("chamfer", "Chamfer distance"),
    ("fscore", "F-score"),
    ("psnr", "PSNR (dB)"),
    ("motion_type_acc", "motion-type accuracy"),
];

fn column(key: &str) -> usize {
    COLUMNS.iter().position(|c| c.key == key).unwrap_or(0)
}

/// The model's metrics of `records`, per category and overall.
pub fn model_summary(records: &[Record]) -> Summary {
    summarise(&records.iter().map(|r| (r.category.clone(), r.model)).collect::<Vec<_>>())
}

fn baseline_summary(records: &[Record]) -> Option<Summary> {
    let with: Vec<(String, art_eval::Metrics)> =
        records.iter().filter_map(|r| r.baseline.map(|b| (r.category.clone(), b))).collect();
    (!with.is_empty()).then(|| summarise(&with))
}

fn refined_summary(records: &[Record]) -> Option<Summary> {
    let with: Vec<(String, art_eval::Metrics)> =
        records.iter().filter_map(|r| r.refined.map(|m| (r.category.clone(), m))).collect();
    (!with.is_empty()).then(|| summarise(&with))
}

/// The overall table of two summaries, metric by metric, with the better
/// one named: `(header, name in the "Better" column, summary)` each.
fn comparison(left: (&str, &str, &Summary), right: (&str, &str, &Summary)) -> String {
    let mut md = format!("| Metric | {} | {} | Better |\n|:--|--:|--:|:--|\n", left.0, right.0);
    for (c, (m, p)) in COLUMNS.iter().zip(left.2.overall.stats.iter().zip(&right.2.overall.stats)) {
        if c.key == "runtime_s" {
            continue;
        }
        let cell = |s: &Option<art_eval::MeanStd>| {
            s.map_or("–".to_string(), |s| {
                format!("{:.d$} ± {:.d$}", s.mean, s.std, d = c.decimals)
            })
        };
        let better = match (m, p) {
            (Some(m), Some(p)) => {
                let higher_is_better = c.header.contains('↑');
                let left_wins = if higher_is_better { m.mean > p.mean } else { m.mean < p.mean };
                if (m.mean - p.mean).abs() < 1e-12 {
                    "tie"
                } else if left_wins {
                    left.1
                } else {
                    right.1
                }
            }
            _ => "–",
        };
        md.push_str(&format!("| {} | {} | {} | {better} |\n", c.header, cell(m), cell(p)));
    }
    md.push('\n');
    md
}

/// The Markdown of `report.md`.
pub fn report_markdown(records: &[Record], info: &ReportInfo) -> String {
    let model = model_summary(records);
    let baseline = baseline_summary(records);
    let refined = refined_summary(records);
    let mut md = String::from("# Benchmark\n\n");
    let total = records.len() + info.failures.len();
    md.push_str(&format!(
        "{total} samples of `{}`, weights `{}`, {:.1} s in all ({:.2} s per sample).\n\n",
        info.data,
        info.weights,
        info.seconds,
        info.seconds / total.max(1) as f64
    ));
    if !info.failures.is_empty() {
        md.push_str(&format!(
            "**{} of {total} samples failed** and are not in the tables below:\n\n",
            info.failures.len()
        ));
        for f in &info.failures {
            md.push_str(&format!("- `{}`: {}\n", f.sample, f.failed));
        }
        md.push('\n');
    }
    md.push_str(
        "Metrics as defined in FORMATS.md (\"Metrics\"): PSNR and LPIPS on the novel views \
         (textured meshes posed at each state's predicted values); Chamfer distance (squared, \
         both directions summed) and F-score (τ = 0.1) on posed surfaces; Hungarian-matched \
         gIoU distance and centroid distance over the joint range (both directions); \
         motion-type accuracy, axis angle error and pivot (axis line) distance on matched \
         movable parts. Each cell is mean ± std over the samples where the metric is defined.\n\n",
    );
    if let Some(b) = &baseline {
        md.push_str("## Overall: model vs mean-prior baseline\n\n");
        md.push_str(&comparison(("Model", "model", &model), ("Mean prior", "mean prior", b)));
    }
    if let Some(r) = &refined {
        md.push_str("## Overall: feed-forward vs refined (`--refine`)\n\n");
        md.push_str(&comparison(
            ("Feed-forward", "feed-forward", &model),
            ("Refined", "refined", r),
        ));
    }
    if let Some(looks) = info.looks.as_deref().filter(|l| !l.is_empty()) {
        let shifted = model_summary(looks);
        md.push_str("## Shift: plain vs random looks (`--looks`)\n\n");
        md.push_str(&format!(
            "The same {} samples rendered again with random looks (`art generate --looks \
             random`: light, materials, background, cameras, input resolution, blur and \
             noise; the same objects, states and held-out views), reconstructed by the same \
             weights. How much worse the right column is, is how much the model depends on \
             the look it was trained on.\n\n",
            looks.len()
        ));
        md.push_str(&comparison(
            ("Plain looks", "plain", &model),
            ("Random looks", "random looks", &shifted),
        ));
        md.push_str("### Model, random looks\n\n");
        md.push_str(&shifted.to_markdown());
        md.push('\n');
    }
    md.push_str("## Model\n\n");
    md.push_str(&model.to_markdown());
    md.push('\n');
    if let Some(r) = &refined {
        md.push_str("## Model, refined on each capture (`--refine`)\n\n");
        md.push_str(&r.to_markdown());
        md.push('\n');
    }
    match &baseline {
        Some(b) => {
            md.push_str("## Mean-prior baseline\n\n");
            md.push_str(&format!(
                "Fitted on `{}`. For the sample's category and part count, per slot: the \
                 training split's mean box centre and size, majority motion type, mean axis \
                 (renormalised), mean pivot, mean values and limits, with a box mesh per part. \
                 **It is given the category and the part count, which the model is not.**\n\n",
                info.baseline_data.as_deref().unwrap_or("the training split")
            ));
            md.push_str(&b.to_markdown());
            md.push('\n');
        }
        None => md.push_str("No baseline: no training split was given (`--baseline-data`).\n\n"),
    }
    md.push_str("## Plots\n\n");
    for (key, _) in PLOTTED {
        md.push_str(&format!("- `hist_{key}.png`, `bars_{key}.png`\n"));
    }
    md
}

/// Writes `report.md` and the plots into `out`; returns the files written.
pub fn write_report(
    records: &[Record],
    info: &ReportInfo,
    out: &Path,
) -> Result<Vec<PathBuf>, BenchError> {
    let mut written = Vec::new();
    let md_path = out.join("report.md");
    art_core::atomic::write_file(&md_path, report_markdown(records, info).as_bytes())?;
    written.push(md_path);
    let plot_err = |path: &Path, e: art_plot::PlotError| BenchError::Input {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let model = model_summary(records);
    let baseline = baseline_summary(records);
    let refined = refined_summary(records);
    for (key, name) in PLOTTED {
        let c = column(key);
        let values: Vec<f64> =
            records.iter().filter_map(|r| r.model.values()[c]).filter(|v| v.is_finite()).collect();
        let path = out.join(format!("hist_{key}.png"));
        histogram(&path, &format!("Model: {name} per sample"), name, &values, 20)
            .map_err(|e| plot_err(&path, e))?;
        written.push(path);
        let mut groups = Vec::new();
        for row in &model.categories {
            let mut bars = Vec::new();
            if let Some(s) = row.stats[c] {
                bars.push(("model".to_string(), s.mean));
            }
            if let Some(s) = refined
                .as_ref()
                .and_then(|r| r.categories.iter().find(|r| r.category == row.category))
                .and_then(|r| r.stats[c])
            {
                bars.push(("refined".to_string(), s.mean));
            }
            if let Some(s) = baseline
                .as_ref()
                .and_then(|b| b.categories.iter().find(|r| r.category == row.category))
                .and_then(|r| r.stats[c])
            {
                bars.push(("mean prior".to_string(), s.mean));
            }
            groups.push((row.category.clone(), bars));
        }
        let path = out.join(format!("bars_{key}.png"));
        bar_chart(&path, &format!("{name} per category (mean)"), name, &groups)
            .map_err(|e| plot_err(&path, e))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_eval::Metrics;

    fn record(cat: &str, giou: f64, base: f64) -> Record {
        Record {
            sample: format!("{cat}_0_s0"),
            category: cat.into(),
            parts: 2,
            model: Metrics { giou_dist: Some(giou), psnr: Some(20.0), ..Default::default() },
            baseline: Some(Metrics {
                giou_dist: Some(base),
                psnr: Some(15.0),
                ..Default::default()
            }),
            refined: None,
        }
    }

    #[test]
    fn comparison_names_the_better_method_per_metric() {
        let records = [record("laptop", 0.2, 0.5), record("fridge", 0.4, 0.3)];
        let info = ReportInfo {
            data: "test".into(),
            weights: "w".into(),
            baseline_data: Some("train".into()),
            seconds: 2.0,
            failures: vec![Failure { sample: "bucket_0_s0".into(), failed: "broken".into() }],
            looks: Some(vec![record("laptop", 0.6, 0.5)]),
        };
        let md = report_markdown(&records, &info);
        let giou = md.lines().find(|l| l.starts_with("| gIoU dist↓ |")).expect("giou row");
        assert!(giou.ends_with("| model |"), "{giou}"); // 0.3 < 0.4
        let psnr = md.lines().find(|l| l.starts_with("| PSNR↑ |")).expect("psnr row");
        assert!(psnr.ends_with("| model |"), "{psnr}");
        assert!(md.contains("given the category and the part count"));
        assert!(md.contains("| laptop | 1 |"));
        assert!(md.contains("3 samples") && md.contains("1 of 3 samples failed"), "{md}");
        assert!(md.contains("- `bucket_0_s0`: broken"), "{md}");
        let shift = md.split("## Shift: plain vs random looks").nth(1).expect("shift section");
        let giou = shift.lines().find(|l| l.starts_with("| gIoU dist↓ |")).expect("giou row");
        assert!(giou.ends_with("| plain |"), "{giou}"); // 0.3 < 0.6
    }

    #[test]
    fn writes_report_and_plots() {
        let dir = tempfile::tempdir().expect("tempdir");
        let records = [record("laptop", 0.2, 0.5), record("fridge", 0.4, 0.3)];
        let info = ReportInfo {
            data: "d".into(),
            weights: "w".into(),
            baseline_data: None,
            seconds: 1.0,
            failures: vec![],
            looks: None,
        };
        let files = write_report(&records, &info, dir.path()).expect("report");
        assert_eq!(files.len(), 1 + 2 * PLOTTED.len());
        assert!(files.iter().all(|f| f.is_file()));
    }
}
