//! `art benchmark`: reconstruct and evaluate every sample of a dataset split
//! beside the mean-prior baseline; writes OUT/metrics.jsonl, OUT/report.md,
//! OUT/*.png and OUT/recon/<sample>/ (the reconstructions on the sheet, or
//! with --keep-recon every one); with --looks the same samples rendered with
//! random looks beside them.

use super::common::{progress_bar, ReconFlags};
use anyhow::{Context, Result};
use art_core::atomic::claim_output;
use std::path::{Path, PathBuf};

/// Arguments of `art benchmark`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset split to benchmark (sample folders from `art generate`).
    #[arg(long)]
    pub data: PathBuf,
    /// Training split to fit the mean-prior baseline on (its gt/parts.json
    /// files). Without it the report has no baseline.
    #[arg(long)]
    pub baseline_data: Option<PathBuf>,
    /// At most this many samples (the first ones by name).
    #[arg(long, value_parser = crate::args::at_least_one::<usize>())]
    pub limit: Option<usize>,
    #[command(flatten)]
    pub recon: ReconFlags,
    /// Also render every sample again with random looks (`art generate
    /// --looks random`: the same objects, states and held-out views) into
    /// OUT/data-looks/, reconstruct those into OUT/recon-looks/, and report
    /// plain and random looks side by side (the shift report).
    #[arg(long)]
    pub looks: bool,
    /// Skip LPIPS (faster).
    #[arg(long)]
    pub no_lpips: bool,
    /// Keep every sample's reconstruction in OUT/recon/ (and
    /// OUT/recon-refined/, OUT/recon-looks/), 10–35 MB each. Without it
    /// only the reconstructions on OUT/reconstructions.png are kept, and
    /// the others removed once scored: the metrics are in metrics.jsonl.
    #[arg(long)]
    pub keep_recon: bool,
    /// Output folder, written atomically.
    /// An existing one is replaced only if an art command wrote it (or
    /// with --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let weights = args.recon.weights_dir()?;
    let refine = args.recon.refine_options()?;
    let mut inputs = vec![args.data.as_path(), weights.as_path()];
    inputs.extend(args.baseline_data.as_deref());
    let _claim = claim_output(&args.out, &inputs, args.force)?;
    crate::bundled::install_lpips()?;
    benchmark(args, &weights, refine)
}

fn benchmark(a: Args, weights_dir: &Path, refine: Option<art_recon::RefineOptions>) -> Result<()> {
    use art_bench::report::{write_report, ReportInfo};
    use art_bench::run::{run_benchmark, write_metrics_jsonl, BenchOptions, KeepRecon};
    let started = std::time::Instant::now();
    let mut samples = art_data::dataset::sample_dirs(&a.data)?;
    if let Some(n) = a.limit {
        samples.truncate(n);
    }
    let sheet = art_bench::sheet::sheet_samples(&samples, SHEET_OBJECTS);
    let device = art_model::default_device();
    let weights = art_recon::load_weights(weights_dir, &device)?;
    let prior = a
        .baseline_data
        .as_ref()
        .map(|d| art_bench::MeanPrior::fit_dataset(d))
        .transpose()
        .context("fitting the mean-prior baseline")?;
    let mut opts = BenchOptions::default();
    opts.recon.mesh_res = a.recon.mesh_res;
    opts.recon.refine = refine;
    opts.recon.axis_snap_deg = a.recon.axis_snap;
    if !a.keep_recon {
        let names = sheet.iter().filter_map(|s| s.file_name());
        opts.keep = KeepRecon::Only(names.map(|n| n.to_string_lossy().into_owned()).collect());
    }
    if !a.no_lpips {
        let lpips = art_lpips::Lpips::load_default(&device).context("loading the LPIPS weights")?;
        opts.eval.lpips = Some(art_eval::lpips_hook(lpips, device));
    }
    let dir = art_core::atomic::AtomicDir::create(&a.out)?;
    let bar = progress_bar(samples.len() as u64, "samples ({eta} left) {msg}");
    let results = run_benchmark(
        &samples,
        &weights,
        prior.as_ref(),
        &opts,
        &dir.path().join("recon"),
        &|sample| {
            bar.inc(1);
            bar.set_message(sample.to_string());
        },
    )?;
    bar.finish_and_clear();
    write_metrics_jsonl(&results, &dir.path().join("metrics.jsonl"))?;
    let looks = if a.looks {
        // No sheet of the random looks: none of their reconstructions is
        // needed once scored.
        let keep = if a.keep_recon { KeepRecon::All } else { KeepRecon::Only(Default::default()) };
        let opts = BenchOptions { keep, ..opts.clone() };
        Some(shift_records(&samples, &weights, &opts, dir.path())?)
    } else {
        None
    };
    let (mut records, mut failures) = (vec![], vec![]);
    for r in results {
        match r {
            Ok(record) => records.push(record),
            Err(failure) => {
                eprintln!("{}: failed: {}", failure.sample, failure.failed);
                failures.push(failure);
            }
        }
    }
    let info = ReportInfo {
        data: a.data.display().to_string(),
        weights: weights_dir.display().to_string(),
        baseline_data: a.baseline_data.as_ref().map(|d| d.display().to_string()),
        seconds: started.elapsed().as_secs_f64(),
        failures,
        looks,
    };
    write_report(&records, &info, dir.path())?;
    write_reconstructions_sheet(&sheet, &records, dir.path())?;
    let out = dir.commit()?;
    let md = std::fs::read_to_string(out.join("report.md"))?;
    println!("{md}");
    println!(
        "wrote {} ({} samples scored, {} failed)",
        out.display(),
        records.len(),
        info.failures.len()
    );
    Ok(())
}

/// `--looks`: the samples rendered again with random looks into
/// `out/data-looks/`, benchmarked into `out/recon-looks/` and
/// `out/looks-metrics.jsonl` (the model only; refined as well with
/// `--refine`); returns the records that scored.
fn shift_records(
    samples: &[PathBuf],
    weights: &art_recon::Weights,
    opts: &art_bench::run::BenchOptions,
    out: &Path,
) -> Result<Vec<art_bench::run::Record>> {
    use art_bench::run::{run_benchmark, write_metrics_jsonl};
    let data = out.join("data-looks");
    let bar = progress_bar(samples.len() as u64, "rendering with random looks {msg}");
    let mut shifted = Vec::with_capacity(samples.len());
    for s in samples {
        let name = s.file_name().map(|n| n.to_os_string()).unwrap_or_default();
        let target = data.join(&name);
        // A sample that cannot be rendered again (a broken one, or not
        // generated) is left out of the shift report, as it is of the tables.
        match art_data::dataset::write_with_looks(s, &target, art_data::looks::LooksMode::Random) {
            Ok(()) => shifted.push(target),
            Err(e) => eprintln!("{}: not rendered with random looks: {e}", s.display()),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let bar = progress_bar(samples.len() as u64, "samples, random looks ({eta} left) {msg}");
    let results = run_benchmark(&shifted, weights, None, opts, &out.join("recon-looks"), &|s| {
        bar.inc(1);
        bar.set_message(s.to_string());
    })?;
    bar.finish_and_clear();
    write_metrics_jsonl(&results, &out.join("looks-metrics.jsonl"))?;
    Ok(results.into_iter().filter_map(|r| r.ok()).collect())
}

/// Objects on `reconstructions.png`.
const SHEET_OBJECTS: usize = 8;

/// `OUT/reconstructions.png`: the samples of [`art_bench::sheet::sheet_samples`]
/// that scored, each with its inputs, the reconstruction (from
/// `OUT/recon/`) and the truth.
fn write_reconstructions_sheet(
    sheet: &[PathBuf],
    records: &[art_bench::run::Record],
    out: &Path,
) -> Result<()> {
    use art_core::formats::parts_json::read_parts_json;
    let mut rows = vec![];
    for sample in sheet {
        let name = sample.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !records.iter().any(|r| r.sample == name) {
            continue;
        }
        let recon = out.join("recon").join(&name);
        rows.push(art_bench::sheet::SheetRow {
            pred: art_eval::with_box_meshes(read_parts_json(&recon.join("parts.json"), true)?),
            gt: read_parts_json(&sample.join("gt/parts.json"), true)?,
            sample: sample.clone(),
        });
    }
    if !rows.is_empty() {
        art_bench::sheet::write_reconstructions_sheet(&rows, 96, &out.join("reconstructions.png"))?;
    }
    Ok(())
}
