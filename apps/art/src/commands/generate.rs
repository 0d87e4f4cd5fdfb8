//! `art generate`: a dataset of procedural articulated objects, one sample
//! folder per object sequence (capture + per-part images + novel views +
//! ground truth).

use super::common::progress_bar;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Arguments of `art generate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Categories, comma-separated, or `all` (every articulated category).
    #[arg(
        long,
        value_parser = crate::args::category_parser(),
        value_delimiter = ',',
        default_value = "all"
    )]
    pub category: Vec<crate::args::Category>,
    /// Objects per category.
    #[arg(long, default_value_t = 10, value_parser = crate::args::at_least_one::<u64>())]
    pub count: u64,
    /// First object seed inside the split.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Split (disjoint seed ranges).
    #[arg(long, value_enum, default_value_t = crate::args::Split::Train)]
    pub split: crate::args::Split,
    /// Sequences (trajectories) per object.
    #[arg(long, default_value_t = 1, value_parser = crate::args::at_least_one::<u64>())]
    pub sequences: u64,
    /// Input views per state (1 to 64).
    #[arg(long, default_value_t = 4, value_parser = crate::args::within::<usize>(1, crate::args::MAX_VIEWS))]
    pub views: usize,
    /// Articulation states per sequence (1 to 16).
    #[arg(long, default_value_t = 2, value_parser = crate::args::within::<usize>(1, art_core::formats::capture::MAX_STATES as u64))]
    pub states: usize,
    /// Held-out novel views per state (0 to 64).
    #[arg(long, default_value_t = 8, value_parser = crate::args::within::<usize>(0, crate::args::MAX_VIEWS))]
    pub novel: usize,
    /// Extra supervision views per state, written to `supervise/`: random
    /// cameras that are not network inputs, with per-part images, which
    /// `art train` also fits (default: 8 for the train split, 0 otherwise; at most 64).
    #[arg(long, value_parser = crate::args::within::<usize>(0, crate::args::MAX_VIEWS))]
    pub supervision_views: Option<usize>,
    /// Input resolution (square images, 8 to 2048 px).
    #[arg(long, default_value_t = 128, value_parser = crate::args::within::<u32>(8, crate::args::MAX_RES))]
    pub res: u32,
    /// Per-part supervision resolution (default: 2 × --res; 8 to 2048 px).
    #[arg(long, value_parser = crate::args::within::<u32>(8, crate::args::MAX_RES))]
    pub sup_res: Option<u32>,
    /// Background colour, R,G,B in [0, 1] (plain looks; random looks draw
    /// their own).
    #[arg(long, value_delimiter = ',', default_value = "1,1,1")]
    pub background: Vec<f32>,
    /// How samples look: `random` draws light, materials, background,
    /// cameras, input resolution (0.75–1.5 × --res), blur and noise per
    /// sequence and writes them to the sample's meta.json; `plain` is one
    /// light, procedural textures and clean images (default: random for the
    /// train split, plain otherwise).
    #[arg(long, value_enum)]
    pub looks: Option<crate::args::Looks>,
    /// Render articulated assets from this folder instead of the generator's
    /// categories: URDFs with OBJ meshes (PartNet-Mobility's
    /// `ID/mobility.urdf` + `textured_objs/`, any sub-folder with one
    /// `*.urdf`, or `*.urdf` files in it). Each asset belongs to one split
    /// by its name; `--sequences` samples are written per asset of
    /// `--split`, and the assets that cannot be imported are listed with
    /// the reason.
    #[arg(long, conflicts_with_all = ["category", "count", "seed"])]
    pub assets: Option<PathBuf>,
    /// The assets' up axis (`+z`, `-y`, …; default `+z`).
    #[arg(long, default_value = "+z", requires = "assets")]
    pub asset_up: String,
    /// The axis the assets' front faces (doors and drawers open towards
    /// it; default `-y`, FORMATS.md's object frame).
    #[arg(long, default_value = "-y", requires = "assets")]
    pub asset_front: String,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output dataset folder. Samples are added to it (one folder each);
    /// a complete sample already there is kept, an incomplete one is written
    /// again, and nothing else in it is touched. One art process writes it
    /// at a time.
    #[arg(short, long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    use art_data::dataset::{generate, DatasetSpec, Split};
    let mut categories: Vec<art_data::Category> = vec![];
    for c in args.category.iter().flat_map(|c| c.categories()) {
        if !categories.contains(&c) {
            categories.push(c);
        }
    }
    let split = Split::from(args.split);
    if args.background.len() != 3 || args.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
        bail!("--background: expected R,G,B in [0, 1], got {:?}", args.background);
    }
    if args.views == 0 || args.states == 0 || args.res < 8 {
        bail!("--views and --states must be at least 1 and --res at least 8");
    }
    let sample = art_data::sample::SampleSettings {
        views: args.views,
        states: args.states,
        novel: args.novel,
        supervision: args.supervision_views.unwrap_or(if split == Split::Train { 8 } else { 0 }),
        res: args.res,
        sup_res: args.sup_res.unwrap_or(2 * args.res),
        background: [args.background[0], args.background[1], args.background[2]],
        looks: args
            .looks
            .unwrap_or(if split == Split::Train {
                crate::args::Looks::Random
            } else {
                crate::args::Looks::Plain
            })
            .into(),
        ..Default::default()
    };
    if let Some(dir) = &args.assets {
        return run_assets(&args, dir, split, sample);
    }
    let spec = DatasetSpec {
        categories,
        count: args.count,
        seed: args.seed,
        split,
        sequences: args.sequences,
        sample,
    };
    let total = art_data::dataset::jobs(&spec)?.len();
    if let Some(t) = args.threads {
        rayon_threads(t)?;
    }
    let _claim = art_core::atomic::claim_growing_folder(&args.out, &[])?;
    let bar = progress_bar(total as u64, "samples ({per_sec}, eta {eta}) {msg}");
    let start = std::time::Instant::now();
    let results = generate(&spec, &args.out, &|job, _| {
        bar.set_message(job.name());
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    report(results.iter().map(|(_, o)| o), start.elapsed().as_secs_f64());
    Ok(())
}

/// `art generate --assets DIR`: the split's assets imported and rendered.
fn run_assets(
    args: &Args,
    dir: &std::path::Path,
    split: art_data::dataset::Split,
    sample: art_data::sample::SampleSettings,
) -> Result<()> {
    use art_data::assets::{SignedAxis, SourceFrame};
    let axis = |flag: &str, text: &str| {
        SignedAxis::parse(text)
            .with_context(|| format!("{flag}: expected an axis such as +z or -y, got `{text}`"))
    };
    let frame = SourceFrame {
        up: axis("--asset-up", &args.asset_up)?,
        front: axis("--asset-front", &args.asset_front)?,
    };
    if frame.object_from_source().is_none() {
        bail!(
            "--asset-up {} and --asset-front {} must be perpendicular",
            args.asset_up,
            args.asset_front
        );
    }
    if let Some(t) = args.threads {
        rayon_threads(t)?;
    }
    let import = art_data::dataset::import_assets(dir, split, frame, sample.radius)?;
    for e in &import.refused {
        eprintln!("refused: {e}");
    }
    if import.imported.is_empty() {
        bail!(
            "{}: no asset of the {} split could be imported ({} refused)",
            dir.display(),
            format!("{split:?}").to_lowercase(),
            import.refused.len()
        );
    }
    let _claim = art_core::atomic::claim_growing_folder(&args.out, &[dir])?;
    let total = import.imported.len() as u64 * args.sequences;
    let bar = progress_bar(total, "samples ({per_sec}, eta {eta}) {msg}");
    let start = std::time::Instant::now();
    let results = art_data::dataset::generate_assets(
        &import.imported,
        args.sequences,
        &sample,
        &args.out,
        &|name, _| {
            bar.set_message(name.to_string());
            bar.inc(1);
        },
    )?;
    bar.finish_and_clear();
    println!("{} assets imported, {} refused", import.imported.len(), import.refused.len());
    report(results.iter().map(|(_, o)| o), start.elapsed().as_secs_f64());
    Ok(())
}

/// The closing line: samples written and skipped, images, throughput.
fn report<'a>(outcomes: impl Iterator<Item = &'a art_data::dataset::Outcome>, secs: f64) {
    use art_data::dataset::Outcome;
    let outcomes: Vec<&Outcome> = outcomes.collect();
    let (mut written, mut images, mut encode, mut render) = (0usize, 0usize, 0.0, 0.0);
    for o in &outcomes {
        if let Outcome::Written(s) = o {
            written += 1;
            images += s.images;
            encode += s.encode_s;
            render += s.render_s;
        }
    }
    let skipped = outcomes.len() - written;
    let worker_s = (secs * rayon::current_num_threads() as f64).max(1e-9);
    println!(
        "generated {written} samples ({skipped} already there), {images} images in {secs:.1} s: {:.2} samples/s; render {:.0}%, PNG encoding {:.0}% of worker time",
        written as f64 / secs.max(1e-9),
        100.0 * render / worker_s,
        100.0 * encode / worker_s,
    );
}

fn rayon_threads(n: usize) -> Result<()> {
    rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")
}
