//! `art`: the command line of ART, the Articulated Reconstruction Transformer.
//! Thin by design: it parses arguments, calls the libraries, reports.

mod args;
mod benchmark;
mod bundled;
mod demo;

use anyhow::{bail, Context, Result};
use art_core::atomic::claim_output;
use art_core::formats::{obj, parts_json, write_object_folder};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "art",
    version,
    about = "Articulated objects from a few images: reconstruct, export, evaluate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Write a hand-built three-part object (base, revolute door, prismatic
    /// drawer) in every output format: parts.json, object.urdf, meshes/, object.glb.
    ExportExample {
        /// Output folder, written atomically. An existing one is replaced only
        /// if an art command wrote it (or with --force), never if it holds an input.
        #[arg(short, long)]
        out: PathBuf,
        /// Replace OUT even when it is not an art output (see `--out`).
        #[arg(long)]
        force: bool,
    },
    /// Generate a dataset of procedural articulated objects: one sample folder
    /// per object sequence (capture + per-part images + novel views + ground truth).
    Generate(GenerateArgs),
    /// Write a contact sheet of a dataset: a row per sample with its input
    /// views in every state and the part-index image.
    Preview {
        /// Dataset folder (holding sample folders).
        dataset: PathBuf,
        /// Output PNG.
        #[arg(short, long)]
        out: PathBuf,
        /// Pixels per tile.
        #[arg(long, default_value_t = 96, value_parser = args::within::<u32>(8, 1024))]
        tile: u32,
        /// At most this many samples (rows).
        #[arg(long, default_value_t = 32, value_parser = args::at_least_one::<usize>())]
        limit: usize,
    },
    /// Reconstruct an articulated object from a capture folder: parts.json,
    /// object.urdf, meshes/, object.glb, field.safetensors, timings.json.
    Reconstruct {
        /// Capture folder (transforms.json, images/, optional masks/).
        capture: PathBuf,
        /// Number of parts with the base, or `auto` (default: the capture's part_count, else auto).
        #[arg(long)]
        parts: Option<String>,
        /// Weights folder (model.safetensors + decoder.safetensors, as `art train`
        /// writes in RUN/checkpoint). Default: the bundled weights/tiny.
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Marching-cubes cells along each part box's longest side (4 to 512).
        #[arg(long, default_value_t = 96, value_parser = args::within::<usize>(4, args::MAX_MESH_RES))]
        mesh_res: usize,
        /// Print the seconds per stage.
        #[arg(long)]
        timings: bool,
        /// Also write OUT/view.html (`art view`), with the capture's cameras.
        #[arg(long)]
        view: bool,
        /// Output folder, written atomically. An existing one is replaced only
        /// if an art command wrote it (or with --force), never if it holds an input.
        #[arg(short, long)]
        out: PathBuf,
        /// Replace OUT even when it is not an art output (see `--out`).
        #[arg(long)]
        force: bool,
    },
    /// Write one self-contained HTML page (it needs no network or server)
    /// that shows an object folder — a reconstruction or a sample's gt/ — in
    /// a browser: orbit, a slider per joint, a button per state, joint
    /// arrows, part colours and a part list.
    View {
        /// Object folder (parts.json, meshes/).
        object: PathBuf,
        /// Output HTML file. An existing file is replaced only if `art view`
        /// wrote it (or with --force).
        #[arg(short, long, default_value = "view.html")]
        out: PathBuf,
        /// A second object folder shown beside or over the first, its joints
        /// linked to the first's sliders (e.g. SAMPLE/gt).
        #[arg(long)]
        compare: Option<PathBuf>,
        /// A capture (folder or transforms.json) whose cameras the page can
        /// look through. Default for SAMPLE/gt: SAMPLE.
        #[arg(long)]
        capture: Option<PathBuf>,
        /// Replace OUT even when `art view` did not write it.
        #[arg(long)]
        force: bool,
    },
    /// Render a reconstruction (or any object folder with parts.json and
    /// meshes) posed at a state's values or explicit values, from the cameras
    /// of a transforms.json, with the generator's rasteriser (or, with
    /// --field, the reconstruction's fields with the volume renderer).
    Render {
        /// Object folder (parts.json, meshes/; with --field, field.safetensors).
        object: PathBuf,
        /// Pose at the predicted values of this state.
        #[arg(long, conflicts_with = "values")]
        state: Option<usize>,
        /// Pose at these values, one per movable part in part order.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        values: Option<Vec<f64>>,
        /// Cameras: a transforms.json (its images need not exist).
        #[arg(long)]
        cameras: PathBuf,
        /// Volume-render the reconstruction's field.safetensors (the
        /// predicted SDF and colour fields, all parts composited) with the
        /// differentiable renderer instead of rasterising the meshes.
        #[arg(long)]
        field: bool,
        /// Also write animation.gif: the first camera, every joint from its
        /// first to its last state value and back (with --field too).
        #[arg(long)]
        gif: bool,
        /// Output folder, written atomically: view_K.png per camera. An
        /// existing one is replaced only if an art command wrote it (or with
        /// --force), never if it holds an input.
        #[arg(short, long)]
        out: PathBuf,
        /// Replace OUT even when it is not an art output (see `--out`).
        #[arg(long)]
        force: bool,
    },
    /// Train ART on a generated dataset (or continue a run with --resume).
    Train(TrainArgs),
    /// Refit the articulation head of trained weights on the frozen
    /// network's tokens of a training split (the bundled weights' last
    /// stage, docs/training.md): writes a weights folder.
    Refit(RefitArgs),
    /// Score a reconstruction against a dataset sample with the paper's
    /// metrics (FORMATS.md, "Metrics"); prints them and writes --json.
    Eval {
        /// Reconstruction folder (parts.json, meshes/, optional timings.json).
        pred: PathBuf,
        /// Dataset sample folder (gt/, novel/).
        sample: PathBuf,
        /// Write the metrics here (JSON, atomically).
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The tool end to end: generate a test object of a random category,
    /// reconstruct it with the bundled weights, evaluate it, write a contact
    /// sheet and print a summary.
    Demo(demo::DemoArgs),
    /// Reconstruct and score every sample of a dataset split, beside the
    /// mean-prior baseline: OUT/metrics.jsonl, OUT/report.md, OUT/*.png.
    Benchmark(benchmark::BenchmarkArgs),
    /// Print a model preset's parameter count and forward FLOPs per component.
    ModelInfo {
        /// paper, small or tiny.
        #[arg(long, default_value = "tiny")]
        preset: String,
        /// Input views per state (for the FLOP count).
        #[arg(long, default_value_t = 4, value_parser = args::at_least_one::<usize>())]
        views: usize,
        /// Parts (for the FLOP count).
        #[arg(long, default_value_t = 4, value_parser = args::at_least_one::<usize>())]
        parts: usize,
    },
    /// Pose an object folder (one holding parts.json) at joint values and
    /// write each part's posed mesh (object frame, vertex order kept) as
    /// OUT/part_K.obj, plus the whole object as OUT/posed.obj.
    Pose {
        /// Folder with parts.json and meshes/.
        object: PathBuf,
        /// One value per movable part, in part order (radians / object units).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "state")]
        values: Option<Vec<f64>>,
        /// Pose at the stored values of this state instead.
        #[arg(long)]
        state: Option<usize>,
        /// Output folder, written atomically. An existing one is replaced only
        /// if an art command wrote it (or with --force), never if it holds an input.
        #[arg(short, long)]
        out: PathBuf,
        /// Replace OUT even when it is not an art output (see `--out`).
        #[arg(long)]
        force: bool,
    },
}

#[derive(clap::Args, Debug)]
struct TrainArgs {
    /// Model preset: tiny, small or paper.
    #[arg(long, default_value = "tiny")]
    preset: String,
    /// Dataset folder (sample folders from `art generate`).
    #[arg(long)]
    data: PathBuf,
    /// Total optimisation steps (the learning-rate and β schedules span them).
    #[arg(long, default_value_t = 1000, value_parser = args::at_least_one::<usize>())]
    steps: usize,
    /// Stop (with a checkpoint) after this many steps, short of --steps: for
    /// a run split across sessions; continue it later with --resume.
    #[arg(long)]
    stop_at: Option<usize>,
    /// pretrain (static objects: rendering + box losses) or articulated (all losses).
    #[arg(long, default_value = "articulated")]
    stage: String,
    /// Start from these model weights (a pre-training checkpoint's model.safetensors; the decoder.safetensors beside it is loaded too).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Objects per step.
    #[arg(long, default_value_t = 2, value_parser = args::at_least_one::<usize>())]
    batch: usize,
    /// Random rays per state and object.
    #[arg(long, default_value_t = 512, value_parser = args::at_least_one::<usize>())]
    rays: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = 4e-4, value_parser = args::positive)]
    lr: f64,
    /// Checkpoint every this many steps.
    #[arg(long, default_value_t = 100, value_parser = args::at_least_one::<usize>())]
    checkpoint_every: usize,
    /// Write a validation grid (RUN/val/step_N.png) every this many steps (0: never).
    #[arg(long, default_value_t = 500)]
    val_every: usize,
    /// Sample folder for the validation grids (default: the first training sample).
    #[arg(long)]
    val: Option<PathBuf>,
    /// Loss weights to change, e.g. `motion=0.5,bbox=2` (names: rgb, mask,
    /// lpips, motion, bbox, giou, axis, pivot, dynamics, existence, limit).
    #[arg(long, value_delimiter = ',')]
    loss_weights: Vec<String>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// cpu (burn's flex backend) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Run folder: checkpoint/, metrics.jsonl, train.json.
    #[arg(short, long)]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct RefitArgs {
    /// Weights folder to start from (model.safetensors + decoder.safetensors,
    /// e.g. RUN/checkpoint).
    #[arg(long)]
    weights: PathBuf,
    /// Training split (sample folders from `art generate`); every 10th object
    /// is held out to pick the epoch.
    #[arg(long)]
    data: PathBuf,
    /// Passes over the cached tokens.
    #[arg(long, default_value_t = 60, value_parser = args::at_least_one::<usize>())]
    epochs: usize,
    /// Rows (parts) per step.
    #[arg(long, default_value_t = 256, value_parser = args::at_least_one::<usize>())]
    batch: usize,
    /// Peak learning rate (cosine to 5 %).
    #[arg(long, default_value_t = 1e-3, value_parser = args::positive)]
    lr: f64,
    /// Loss weights to change from the refit's (box MSE 4, box gIoU 1,
    /// motion 1, the training defaults otherwise), e.g. `bbox=8`.
    #[arg(long, value_delimiter = ',')]
    loss_weights: Vec<String>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also train a readout block (beyond the paper): the articulation
    /// tokens query the final image tokens once more before the head
    /// (`articulation_readout` in model.json). Its image tokens take
    /// ≈ 0.3 MB a sample in memory (and in `--tokens FILE.images`).
    #[arg(long)]
    readout: bool,
    /// With the readout: one readout per state, on that state's views
    /// alone, so that each state's joint value is read from its own images
    /// (`readout_per_state` in model.json; implies `--readout`).
    #[arg(long)]
    per_state: bool,
    /// Keep the cached tokens in this file (JSON), to refit the same weights
    /// on the same data again without running the network (recomputed when
    /// the file is of other weights or data).
    #[arg(long)]
    tokens: Option<PathBuf>,
    /// cpu (burn's flex backend) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Output weights folder, written atomically: the model with the
    /// refitted head, the decoder, refit.json, refit.jsonl, refit.png. An
    /// existing one is replaced only if an art command wrote it (or with
    /// --force), never if it holds an input.
    #[arg(short, long)]
    out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args, Debug)]
struct GenerateArgs {
    /// A category (laptop, dishwasher, fridge, drawer-cabinet, bucket,
    /// microwave, storage, static) or `all` (every articulated category).
    #[arg(long, default_value = "all")]
    category: String,
    /// Objects per category.
    #[arg(long, default_value_t = 10, value_parser = args::at_least_one::<u64>())]
    count: u64,
    /// First object seed inside the split.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Split (disjoint seed ranges): train, val or test.
    #[arg(long, default_value = "train")]
    split: String,
    /// Sequences (trajectories) per object.
    #[arg(long, default_value_t = 1, value_parser = args::at_least_one::<u64>())]
    sequences: u64,
    /// Input views per state (1 to 64).
    #[arg(long, default_value_t = 4, value_parser = args::within::<usize>(1, args::MAX_VIEWS))]
    views: usize,
    /// Articulation states per sequence (1 to 16).
    #[arg(long, default_value_t = 2, value_parser = args::within::<usize>(1, art_core::formats::capture::MAX_STATES as u64))]
    states: usize,
    /// Held-out novel views per state (0 to 64).
    #[arg(long, default_value_t = 8, value_parser = args::within::<usize>(0, args::MAX_VIEWS))]
    novel: usize,
    /// Extra supervision views per state, written to `supervise/`: random
    /// cameras that are not network inputs, with per-part images, which
    /// `art train` also fits (default: 8 for the train split, 0 otherwise; at most 64).
    #[arg(long, value_parser = args::within::<usize>(0, args::MAX_VIEWS))]
    supervision_views: Option<usize>,
    /// Input resolution (square images, 8 to 2048 px).
    #[arg(long, default_value_t = 128, value_parser = args::within::<u32>(8, args::MAX_RES))]
    res: u32,
    /// Per-part supervision resolution (default: 2 × --res; 8 to 2048 px).
    #[arg(long, value_parser = args::within::<u32>(8, args::MAX_RES))]
    sup_res: Option<u32>,
    /// Background colour, R,G,B in [0, 1].
    #[arg(long, value_delimiter = ',', default_value = "1,1,1")]
    background: Vec<f32>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Output dataset folder.
    #[arg(short, long)]
    out: PathBuf,
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // As `fn main() -> Result` prints it, in the paths the user named.
            eprintln!("Error: {}", art_core::atomic::in_user_terms(&format!("{e:?}")));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::ExportExample { out, force } => {
            let _claim = claim_output(&out, &[], force)?;
            let obj = art_core::example::example_object();
            write_object_folder(&obj, &out, "example")
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} parts)", out.display(), obj.parts.len());
        }
        Command::Pose { object, values, state, out, force } => {
            let _claim = claim_output(&out, &[&object], force)?;
            pose(object, values, state, out)?
        }
        Command::Generate(args) => generate(args)?,
        Command::Train(args) => {
            bundled::install_lpips()?;
            train(args)?
        }
        Command::Refit(args) => {
            let _claim = claim_output(&args.out, &[&args.weights, &args.data], args.force)?;
            refit(args)?
        }
        Command::Render { object, state, values, cameras, field, gif, out, force } => {
            let _claim = claim_output(&out, &[&object, &cameras], force)?;
            render(object, state, values, cameras, field, gif, out)?
        }
        Command::View { object, out, compare, capture, force } => {
            let capture = capture.or_else(|| art_view::sample_capture_of(&object));
            let opts = art_view::ViewOptions { compare, capture, title: None };
            let bytes = write_view_page(&object, &opts, &out, force)?;
            println!("wrote {} ({:.1} MB)", out.display(), bytes as f64 / 1e6);
        }
        Command::Reconstruct { capture, parts, weights, mesh_res, timings, view, out, force } => {
            let weights_dir = weights_or_bundled(weights)?;
            let _claim = claim_output(&out, &[&capture, &weights_dir], force)?;
            reconstruct(capture.clone(), parts, weights_dir, mesh_res, timings, out.clone())?;
            if view {
                let opts = art_view::ViewOptions { capture: Some(capture), ..Default::default() };
                let page = out.join("view.html");
                art_view::write_view(&out, &opts, &page)?;
                println!("wrote {}", page.display());
            }
        }
        Command::Eval { pred, sample, json } => {
            bundled::install_lpips()?;
            let device = art_model::default_device();
            let lpips = art_lpips_model(&device)?;
            let opts = art_eval::EvalOptions {
                lpips: Some(art_eval::lpips_hook(lpips, device)),
                ..Default::default()
            };
            let m = art_eval::evaluate(&pred, &sample, &opts)?;
            println!("{}", serde_json::to_string_pretty(&m)?);
            if let Some(j) = json {
                art_eval::write_metrics_json(&m, &j)?;
            }
        }
        Command::Demo(args) => {
            let weights = weights_or_bundled(args.weights.clone())?;
            let _claim = claim_output(&args.out, &[&weights], args.force)?;
            bundled::install_lpips()?;
            demo::demo(args, &weights)?
        }
        Command::Benchmark(args) => {
            let weights = weights_or_bundled(args.weights.clone())?;
            let mut inputs = vec![args.data.as_path(), weights.as_path()];
            inputs.extend(args.baseline_data.as_deref());
            let _claim = claim_output(&args.out, &inputs, args.force)?;
            bundled::install_lpips()?;
            benchmark::benchmark(args, &weights)?
        }
        Command::ModelInfo { preset, views, parts } => model_info(&preset, views, parts)?,
        Command::Preview { dataset, out, tile, limit } => {
            let n = art_data::preview::write_contact_sheet(&dataset, &out, tile, limit)?;
            println!("wrote {} ({n} samples)", out.display());
        }
    }
    Ok(())
}

fn pose(
    object: PathBuf,
    values: Option<Vec<f64>>,
    state: Option<usize>,
    out: PathBuf,
) -> Result<()> {
    let obj = parts_json::read_parts_json(&object.join("parts.json"), true)?;
    let per_part = per_part_values(&obj, values, state)?;
    let dir = art_core::atomic::AtomicDir::create(&out)?;
    for (k, (part, v)) in obj.parts.iter().zip(&per_part).enumerate() {
        if let Some(m) = part.posed_mesh(*v) {
            obj::write_obj(&m, dir.path(), &format!("part_{k}"))?;
        }
    }
    obj::write_obj(&obj.posed_mesh(&per_part), dir.path(), "posed")?;
    dir.commit()?;
    println!("wrote {}", out.display());
    Ok(())
}

fn generate(a: GenerateArgs) -> Result<()> {
    use art_data::dataset::{generate, DatasetSpec, Outcome, Split};
    use art_data::Category;
    let categories = if a.category == "all" {
        Category::ARTICULATED.to_vec()
    } else {
        vec![Category::from_name(&a.category)
            .with_context(|| format!("--category: unknown category `{}`", a.category))?]
    };
    let split = Split::from_name(&a.split)
        .with_context(|| format!("--split: expected train, val or test, got `{}`", a.split))?;
    if a.background.len() != 3 || a.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
        bail!("--background: expected R,G,B in [0, 1], got {:?}", a.background);
    }
    if a.views == 0 || a.states == 0 || a.res < 8 {
        bail!("--views and --states must be at least 1 and --res at least 8");
    }
    let sample = art_data::sample::SampleSettings {
        views: a.views,
        states: a.states,
        novel: a.novel,
        supervision: a.supervision_views.unwrap_or(if split == Split::Train { 8 } else { 0 }),
        res: a.res,
        sup_res: a.sup_res.unwrap_or(2 * a.res),
        background: [a.background[0], a.background[1], a.background[2]],
        ..Default::default()
    };
    let spec = DatasetSpec {
        categories,
        count: a.count,
        seed: a.seed,
        split,
        sequences: a.sequences,
        sample,
    };
    let total = art_data::dataset::jobs(&spec)?.len();
    if let Some(t) = a.threads {
        rayon_threads(t)?;
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} samples ({per_sec}, eta {eta}) {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let start = std::time::Instant::now();
    let results = generate(&spec, &a.out, &|job, _| {
        bar.set_message(job.name());
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let (mut written, mut images, mut encode, mut render) = (0usize, 0usize, 0.0, 0.0);
    for (_, o) in &results {
        if let Outcome::Written(s) = o {
            written += 1;
            images += s.images;
            encode += s.encode_s;
            render += s.render_s;
        }
    }
    let skipped = results.len() - written;
    let worker_s = (secs * rayon::current_num_threads() as f64).max(1e-9);
    println!(
        "generated {written} samples ({skipped} already there), {images} images in {secs:.1} s: {:.2} samples/s; render {:.0}%, PNG encoding {:.0}% of worker time",
        written as f64 / secs.max(1e-9),
        100.0 * render / worker_s,
        100.0 * encode / worker_s,
    );
    Ok(())
}

fn rayon_threads(n: usize) -> Result<()> {
    rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")
}

fn model_info(preset: &str, views: usize, parts: usize) -> Result<()> {
    let cfg = art_model::ModelConfig::preset(preset)
        .with_context(|| format!("--preset: expected paper, small or tiny, got `{preset}`"))?;
    let model = art_model::ArtModel::new(&cfg, &art_model::default_device())?;
    println!("preset {preset}: {}² inputs, {}×{} patches, dim {}, {} heads, {} blocks, {} slots of {} tokens, planes {}×{}² ({} channels)",
        cfg.image_size, cfg.patch_size, cfg.patch_size, cfg.dim, cfg.heads, cfg.blocks, cfg.slots, cfg.tokens_per_slot(), 6, cfg.plane_resolution(), cfg.plane_channels);
    let report = model.parameter_report();
    let total: usize = report.iter().map(|r| r.1).sum();
    println!("parameters: {total}");
    for (name, n) in &report {
        println!("  {name:18} {n:>10}");
    }
    let f = art_model::flops::forward_flops(&cfg, views * cfg.states, parts);
    println!(
        "forward FLOPs ({views} views × {} states, {parts} parts): {:.3} GFLOP",
        cfg.states,
        f.total() / 1e9
    );
    for (name, v) in [
        ("image encoder", f.image_encoder),
        ("cross blocks", f.cross_blocks),
        ("self blocks", f.self_blocks),
        ("plane head", f.plane_head),
        ("articulation head", f.articulation_head),
    ] {
        println!("  {name:18} {:>10.3} GFLOP", v / 1e9);
    }
    Ok(())
}

/// Applies `--loss-weights name=value,…`.
fn set_loss_weights(w: &mut art_train::losses::LossWeights, pairs: &[String]) -> Result<()> {
    for kv in pairs {
        let (name, value) = kv
            .split_once('=')
            .with_context(|| format!("--loss-weights: expected name=value, got `{kv}`"))?;
        let value: f64 = value
            .parse()
            .with_context(|| format!("--loss-weights: `{value}` in `{kv}` is not a number"))?;
        w.set(name.trim(), value).map_err(|e| anyhow::anyhow!("--loss-weights: {e}"))?;
    }
    Ok(())
}

fn refit(a: RefitArgs) -> Result<()> {
    use art_train::refit::{refit_articulation_head, RefitConfig, RefitProgress};
    let mut cfg = RefitConfig {
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        readout: a.readout,
        per_state: a.per_state,
        ..RefitConfig::default()
    };
    set_loss_weights(&mut cfg.weights, &a.loss_weights)?;
    let device = art_model::device_by_name(&a.device)?;
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let epochs = cfg.epochs as u64;
    let report = refit_articulation_head(
        &a.weights,
        &a.data,
        &a.out,
        &cfg,
        a.tokens.as_deref(),
        &device,
        &mut |p| match p {
            RefitProgress::Extract { done, total } => {
                bar.set_length(*total as u64);
                bar.set_position(*done as u64);
                bar.set_message("samples: caching articulation tokens");
            }
            RefitProgress::Epoch(e) => {
                if e.epoch == 0 {
                    bar.set_length(epochs);
                }
                bar.set_position(e.epoch as u64);
                bar.set_message(format!(
                    "epochs: held-out loss {:.4} (box {:.4})",
                    e.holdout.total, e.holdout.bbox
                ));
            }
        },
    )?;
    bar.finish();
    println!(
        "refit: {} training samples ({} rows), {} held out ({} rows); tokens cached in {:.0} s",
        report.train_samples,
        report.train_rows,
        report.holdout_samples,
        report.holdout_rows,
        report.extract_seconds
    );
    println!(
        "held-out loss {:.4} → {:.4} (box {:.4} → {:.4}, motion {:.4} → {:.4}, axis {:.4} → {:.4}), epoch {} kept; weights in {}",
        report.start.total, report.best.total, report.start.bbox, report.best.bbox,
        report.start.motion, report.best.motion, report.start.axis, report.best.axis,
        report.best_epoch, a.out.display()
    );
    Ok(())
}

/// `art train`; a run that fails before its first checkpoint leaves no run
/// folder behind (when it made the folder).
fn train(a: TrainArgs) -> Result<()> {
    let (out, created) = (a.out.clone(), !a.out.exists());
    let result = run_training(a);
    if result.is_err() && created && !out.join("checkpoint").exists() {
        let _ = std::fs::remove_dir_all(&out);
    }
    result
}

fn run_training(a: TrainArgs) -> Result<()> {
    use art_train::train::{Stage, TrainConfig, Trainer};
    let model = art_model::ModelConfig::preset(&a.preset)
        .with_context(|| format!("--preset: expected paper, small or tiny, got `{}`", a.preset))?;
    let stage = match a.stage.as_str() {
        "pretrain" => Stage::Pretrain,
        "articulated" => Stage::Articulated,
        other => bail!("--stage: expected pretrain or articulated, got `{other}`"),
    };
    let mut cfg = TrainConfig::new(model, stage, a.steps);
    cfg.batch = a.batch;
    cfg.rays_per_state = a.rays;
    cfg.lr = a.lr;
    cfg.seed = a.seed;
    cfg.checkpoint_every = a.checkpoint_every;
    cfg.val_every = a.val_every;
    set_loss_weights(&mut cfg.weights, &a.loss_weights)?;
    let device = art_model::device_by_name(&a.device)?.autodiff();
    let mut trainer = Trainer::new(cfg, &a.data, &a.out, a.resume, a.init.as_deref(), device)?;
    if let Some(v) = a.val {
        trainer.set_validation_sample(v);
    }
    let bar = indicatif::ProgressBar::new(a.steps as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} steps {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(trainer.step as u64);
    trainer.run_until(a.stop_at.unwrap_or(a.steps), &mut |m| {
        bar.set_position(m.step as u64 + 1);
        bar.set_message(format!(
            "loss {:.4} psnr {:.1} dB art-err {:.3} {:.2} s/step",
            m.loss, m.psnr, m.articulation_error, m.seconds
        ));
    })?;
    bar.finish();
    println!(
        "trained {} steps; checkpoint in {}",
        trainer.step,
        a.out.join("checkpoint").display()
    );
    Ok(())
}

fn art_lpips_model(device: &burn::tensor::Device) -> Result<art_lpips::Lpips> {
    art_lpips::Lpips::load_default(device).context("loading the bundled LPIPS weights")
}

/// `--weights`, or else the bundled weights (trained here, see
/// docs/training.md; carried inside the binary, `bundled`).
fn weights_or_bundled(weights: Option<PathBuf>) -> Result<PathBuf> {
    match weights {
        Some(w) => Ok(w),
        None => bundled::weights_dir(),
    }
}

fn reconstruct(
    capture: PathBuf,
    parts: Option<String>,
    weights_dir: PathBuf,
    mesh_res: usize,
    show: bool,
    out: PathBuf,
) -> Result<()> {
    use art_recon::{load_weights, reconstruct, write_reconstruction, PartCount, ReconOptions};
    let started = std::time::Instant::now();
    let parts = match parts.as_deref() {
        None => PartCount::FromCapture,
        Some("auto") => PartCount::Auto,
        Some(n) => PartCount::Fixed(
            n.parse()
                .with_context(|| format!("--parts: expected a number or `auto`, got `{n}`"))?,
        ),
    };
    let w = load_weights(&weights_dir, &art_model::default_device())?;
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let progress = {
        let bar = bar.clone();
        art_recon::Progress::new(move |stage, done, all| {
            bar.set_length(all as u64);
            bar.set_position(done as u64);
            bar.set_message(stage.to_string());
        })
    };
    let opts = ReconOptions { parts, mesh_res, progress, ..Default::default() };
    let rec = reconstruct(&capture, &w, &opts);
    bar.finish_and_clear();
    let rec = rec?;
    for warning in &rec.warnings {
        eprintln!("warning: {warning}");
    }
    let t = write_reconstruction(&rec, &w, &out, started)?;
    println!("wrote {} ({} parts) in {:.2} s", out.display(), rec.object.parts.len(), t.total);
    if show {
        println!(
            "read {:.3} s, preprocess {:.3} s, forward {:.3} s, meshing {:.3} s, export {:.3} s",
            t.read, t.preprocess, t.forward, t.mesh, t.export
        );
    }
    Ok(())
}

/// `art view`'s page, written atomically; an existing file at `out` is
/// replaced only when it is a page `art view` wrote, or with `force`.
fn write_view_page(
    object: &Path,
    opts: &art_view::ViewOptions,
    out: &Path,
    force: bool,
) -> Result<usize> {
    if out.is_dir() {
        bail!("{}: is a folder; -o names the HTML file to write", out.display());
    }
    if out.exists() && !force && !art_view::is_view_page(out) {
        bail!(
            "{}: exists and is not a page `art view` wrote; choose another -o or pass --force",
            out.display()
        );
    }
    Ok(art_view::write_view(object, opts, out)?)
}

fn render(
    object: PathBuf,
    state: Option<usize>,
    values: Option<Vec<f64>>,
    cameras: PathBuf,
    field: bool,
    gif: bool,
    out: PathBuf,
) -> Result<()> {
    let obj = parts_json::read_parts_json(&object.join("parts.json"), !field)?;
    let per_part = per_part_values(&obj, values, state)?;
    let cams = art_core::formats::capture::read_cameras(&cameras)?;
    let background = {
        let text = std::fs::read_to_string(if cameras.is_dir() {
            cameras.join("transforms.json")
        } else {
            cameras.clone()
        })?;
        let v: serde_json::Value = serde_json::from_str(&text)?;
        v["background"].as_array().map_or([1.0f32; 3], |b| {
            std::array::from_fn(|k| b.get(k).and_then(|x| x.as_f64()).unwrap_or(1.0) as f32)
        })
    };
    let mut view =
        if field { field_views(&object, &obj, background)? } else { mesh_views(&obj, background) };
    let dir = art_core::atomic::AtomicDir::create(&out)?;
    for (i, (cam, _)) in cams.iter().enumerate() {
        let r = view(cam, &per_part)?;
        std::fs::write(dir.path().join(format!("view_{i}.png")), r.rgb_png()?)?;
    }
    if gif {
        write_gif(&dir.path().join("animation.gif"), &obj, &mut |vals| view(&cams[0].0, vals))?;
    }
    dir.commit()?;
    println!(
        "wrote {} ({} views{})",
        out.display(),
        cams.len(),
        if gif { " + animation.gif" } else { "" }
    );
    Ok(())
}

/// Renders a camera's view of an object posed at per-part values.
type ViewRenderer<'a> =
    Box<dyn FnMut(&art_core::camera::Camera, &[f64]) -> Result<art_raster::Render> + 'a>;

/// `art render`: the object's meshes posed and rasterised with the
/// generator's rasteriser.
fn mesh_views(obj: &art_core::ArticulatedObject, background: [f32; 3]) -> ViewRenderer<'_> {
    use art_raster::{MeshInstance, RenderSettings, Renderer};
    let settings = RenderSettings { background, ..Default::default() };
    let mut renderer = Renderer::new();
    Box::new(move |cam, vals| {
        Ok(renderer.render(&MeshInstance::object_at(obj, vals), cam, &settings))
    })
}

/// `art render --field`: the reconstruction's `field.safetensors` volume
/// rendered with the SDF renderer (CPU, rays in chunks), the parts posed
/// with parts.json's joints.
fn field_views<'a>(
    object: &'a std::path::Path,
    obj: &'a art_core::ArticulatedObject,
    background: [f32; 3],
) -> Result<ViewRenderer<'a>> {
    let field =
        art_recon::load_field(&object.join("field.safetensors"), &art_model::default_device())?;
    let opts = art_recon::FieldRenderOptions::default();
    Ok(Box::new(move |cam, vals| {
        let parts = art_recon::field_parts(&field, obj, vals)
            .with_context(|| format!("{}: field and parts.json disagree", object.display()))?;
        let img = art_recon::render_field(&field, &parts, cam, background, &opts)?;
        let n = img.opacity.len();
        Ok(art_raster::Render {
            width: img.width,
            height: img.height,
            rgb: img.rgb,
            alpha: img.opacity,
            depth: vec![0.0; n],
            part: vec![art_raster::BACKGROUND_PART; n],
            background,
        })
    }))
}

/// `animation.gif`: 24 frames of `frame(values)`, every joint going from its
/// first to its last state value and back.
fn write_gif(
    path: &std::path::Path,
    obj: &art_core::ArticulatedObject,
    frame: &mut dyn FnMut(&[f64]) -> Result<art_raster::Render>,
) -> Result<()> {
    let t = obj.state_count().max(1);
    let frames = 24usize;
    let file = std::fs::File::create(path)?;
    let mut enc = image::codecs::gif::GifEncoder::new(file);
    enc.set_repeat(image::codecs::gif::Repeat::Infinite)?;
    for f in 0..frames {
        // closed → open → closed
        let a = if f < frames / 2 {
            f as f64 / (frames / 2 - 1) as f64
        } else {
            (frames - 1 - f) as f64 / (frames / 2 - 1) as f64
        };
        let vals: Vec<f64> =
            obj.parts.iter().map(|p| p.values[0] + (p.values[t - 1] - p.values[0]) * a).collect();
        let r = frame(&vals)?;
        let rgba: Vec<u8> =
            r.rgb8().chunks_exact(3).flat_map(|c| [c[0], c[1], c[2], 255]).collect();
        let img = image::RgbaImage::from_raw(r.width, r.height, rgba).context("frame buffer")?;
        enc.encode_frame(image::Frame::from_parts(
            img,
            0,
            0,
            image::Delay::from_numer_denom_ms(80, 1),
        ))?;
    }
    Ok(())
}

/// Every part's motion value from `--values` (one per movable part, in part
/// order) or `--state` (the object's stored values of that state).
fn per_part_values(
    obj: &art_core::ArticulatedObject,
    values: Option<Vec<f64>>,
    state: Option<usize>,
) -> Result<Vec<f64>> {
    let movable = obj.movable().count();
    match (values, state) {
        (Some(v), _) => {
            if v.len() != movable {
                bail!(
                    "--values has {} entries, but the object has {movable} movable parts",
                    v.len()
                );
            }
            if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                bail!("--values: {bad} is not a finite number");
            }
            let mut it = v.into_iter();
            Ok(obj
                .parts
                .iter()
                .map(|p| if p.joint.is_some() { it.next().unwrap_or(0.0) } else { 0.0 })
                .collect())
        }
        (None, Some(t)) if t < obj.state_count() => Ok(obj.values_at_state(t)),
        (None, Some(t)) => bail!(
            "--state {t}: the object has {} states (0..{})",
            obj.state_count(),
            obj.state_count()
        ),
        (None, None) => bail!("give --values or --state"),
    }
}
