//! `art demo`: the tool end to end on one new object — generate a
//! test-split object of a random category, reconstruct it with the default
//! weights, evaluate it, write a contact sheet, print a summary.

use super::common::weights_or_bundled;
use anyhow::{Context, Result};
use art_core::atomic::claim_output;
use art_core::{ArticulatedObject, Motion};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The demo's capture: the resolution and views the bundled weights were
/// trained with (docs/training.md), and novel views for PSNR/LPIPS.
const DEMO_RES: u32 = 64;
const DEMO_VIEWS: usize = 4;
const DEMO_NOVEL: usize = 4;

/// Arguments of `art demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Picks the category and the test-split object (default: from the
    /// clock; printed, so a run can be repeated).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Category instead of the seed's pick (an articulated one).
    #[arg(long, value_parser = crate::args::category_parser())]
    pub category: Option<crate::args::Category>,
    /// Weights folder. Default: the bundled weights.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Output folder, written atomically: data/, reconstruction/,
    /// metrics.json, contact_sheet.png, view.html.
    /// An existing one is replaced only if an art command wrote it (or
    /// with --force), never if it holds an input.
    #[arg(short, long, default_value = "demo")]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

fn joint_text(obj: &ArticulatedObject, k: usize) -> String {
    let Some(p) = obj.parts.get(k) else { return "–".into() };
    let values: Vec<String> = p.values.iter().map(|v| format!("{v:.2}")).collect();
    match (&p.joint, p.motion()) {
        (Some(j), m) => format!(
            "{:<9} axis ({:+.2}, {:+.2}, {:+.2}) values [{}] limits [{:.2}, {:.2}]",
            m.as_str(),
            j.axis.x,
            j.axis.y,
            j.axis.z,
            values.join(", "),
            j.limits[0],
            j.limits[1]
        ),
        (None, Motion::Static) | (None, _) => "static".into(),
    }
}

fn metric(v: Option<f64>, decimals: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.decimals$}"))
}

pub fn run(args: Args) -> Result<()> {
    let weights = weights_or_bundled(args.weights.clone())?;
    let _claim = claim_output(&args.out, &[&weights], args.force)?;
    crate::bundled::install_lpips()?;
    demo(args, &weights)
}

fn demo(a: Args, weights_dir: &Path) -> Result<()> {
    use art_data::dataset::{generate, DatasetSpec, Split, SPLIT_SIZE};
    use art_data::Category;
    let started = Instant::now();
    let seed = a.seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as u64)
            % 100_000
    });
    let category = match &a.category {
        Some(c) => match c.categories()[..] {
            [one] if one != Category::Static => one,
            ref many => {
                let names: Vec<&str> = many.iter().map(|c| c.name()).collect();
                anyhow::bail!(
                    "--category: the demo needs one articulated category, not `{}`",
                    names.join(",")
                )
            }
        },
        None => Category::ARTICULATED[(seed % Category::ARTICULATED.len() as u64) as usize],
    };
    let object_seed = (seed / Category::ARTICULATED.len() as u64) % SPLIT_SIZE;
    let dir = art_core::atomic::AtomicDir::create(&a.out)?;

    // 1. A test-split object (seeds training never touches).
    let spec = DatasetSpec {
        categories: vec![category],
        count: 1,
        seed: object_seed,
        split: Split::Test,
        sequences: 1,
        sample: art_data::sample::SampleSettings {
            views: DEMO_VIEWS,
            novel: DEMO_NOVEL,
            res: DEMO_RES,
            sup_res: DEMO_RES,
            ..Default::default()
        },
    };
    let data = dir.path().join("data");
    let jobs = generate(&spec, &data, &|_, _| {})?;
    let name = jobs.first().map(|(j, _)| j.name()).context("the generator wrote no sample")?;
    let sample = data.join(&name);
    let t_generate = started.elapsed().as_secs_f64();

    // 2. Reconstruct with the default weights.
    let device = art_model::default_device();
    let weights = art_recon::load_weights(weights_dir, &device)?;
    let t0 = Instant::now();
    let rec = art_recon::reconstruct(&sample, &weights, &Default::default())?;
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    let recon = dir.path().join("reconstruction");
    let timings = art_recon::write_reconstruction(&rec, &weights, &recon, t0)?;

    // 3. Evaluate (every metric, LPIPS included).
    let t1 = Instant::now();
    let lpips = art_lpips::Lpips::load_default(&device).context("loading the LPIPS weights")?;
    let opts = art_eval::EvalOptions {
        lpips: Some(art_eval::lpips_hook(lpips, device)),
        ..Default::default()
    };
    let m = art_eval::evaluate(&recon, &sample, &opts)?;
    art_eval::write_metrics_json(&m, &dir.path().join("metrics.json"))?;
    let t_eval = t1.elapsed().as_secs_f64();

    // 4. The contact sheet.
    let gt = art_core::formats::parts_json::read_parts_json(&sample.join("gt/parts.json"), true)?;
    let pred = art_eval::with_box_meshes(art_core::formats::parts_json::read_parts_json(
        &recon.join("parts.json"),
        true,
    )?);
    art_bench::sheet::write_comparison_sheet(
        &sample,
        &pred,
        &gt,
        128,
        &dir.path().join("contact_sheet.png"),
    )?;
    // 5. The page to look at it: prediction beside the truth, joints linked.
    let view_opts = art_view::ViewOptions {
        compare: Some(sample.join("gt")),
        capture: Some(sample.clone()),
        title: Some(format!("{name}: reconstruction and truth")),
    };
    art_view::write_view(&recon, &view_opts, &dir.path().join("view.html"))?;
    let out = dir.commit()?;

    // 6. The summary.
    println!("ART demo — seed {seed} (repeat with `art demo --seed {seed}`)");
    println!(
        "object:  {} (test split), {} parts, {} states, {} views per state at {DEMO_RES}²",
        name,
        gt.parts.len(),
        gt.state_count(),
        DEMO_VIEWS
    );
    println!("weights: {}", weights_dir.display());
    println!("joints (predicted | truth):");
    for k in 1..gt.parts.len().max(pred.parts.len()) {
        println!("  part {k}: {}", joint_text(&pred, k));
        println!("          {}", joint_text(&gt, k));
    }
    println!(
        "metrics: PSNR {} dB, LPIPS {}, Chamfer {}, F-score {}, gIoU dist {}, centroid dist {}, \
         motion-type acc {}, axis err {}°, pivot err {}",
        metric(m.psnr, 2),
        metric(m.lpips, 3),
        metric(m.chamfer, 4),
        metric(m.fscore, 3),
        metric(m.giou_dist, 3),
        metric(m.centroid_dist, 3),
        metric(m.motion_type_acc, 2),
        metric(m.axis_err_deg, 1),
        metric(m.pivot_err, 3),
    );
    println!(
        "seconds: generate {t_generate:.2}, reconstruct {:.2} (forward {:.2}, meshing {:.2}), \
         eval {t_eval:.2}, total {:.2}",
        timings.total,
        timings.forward,
        timings.mesh,
        started.elapsed().as_secs_f64()
    );
    println!(
        "wrote {}: data/{name}/, reconstruction/ (object.urdf, object.glb, meshes/), \
         metrics.json, contact_sheet.png, view.html (open it in a browser)",
        out.display()
    );
    Ok(())
}
