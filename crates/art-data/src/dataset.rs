//! A dataset: samples for every `(category, object, sequence)` of a split,
//! generated in parallel (rayon) and deterministically — each sample's
//! randomness comes only from `(category, object seed, sequence)`, so the
//! thread count changes nothing. Re-running over a partly written dataset
//! skips the samples already there and whole ([`sample_is_complete`]); a
//! damaged one is written again.
//!
//! Splits are disjoint seed ranges: an object's seed is `split base + seed +
//! index`, with the bases below, and a split may hold at most
//! [`SPLIT_SIZE`] objects per category.

use crate::categories::Category;
use crate::looks::LooksMode;
use crate::sample::{sequence_for, write_sample, DataError, SampleSettings, SampleStats};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Objects per category a split can hold.
pub const SPLIT_SIZE: u64 = 1_000_000;

/// The dataset splits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Object seeds `0 .. 1e6`.
    Train,
    /// Object seeds `1e6 .. 2e6`.
    Val,
    /// Object seeds `2e6 .. 3e6`.
    Test,
}

impl Split {
    pub fn base(self) -> u64 {
        match self {
            Split::Train => 0,
            Split::Val => SPLIT_SIZE,
            Split::Test => 2 * SPLIT_SIZE,
        }
    }

    pub fn from_name(name: &str) -> Option<Split> {
        match name {
            "train" => Some(Split::Train),
            "val" => Some(Split::Val),
            "test" => Some(Split::Test),
            _ => None,
        }
    }
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetSpec {
    pub categories: Vec<Category>,
    /// Objects per category.
    pub count: u64,
    pub seed: u64,
    pub split: Split,
    /// Sequences per object.
    pub sequences: u64,
    pub sample: SampleSettings,
}

/// One sample to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    pub category: Category,
    pub object_seed: u64,
    pub sequence: u64,
}

impl Job {
    /// The sample's folder name, e.g. `storage_0000012_s1`.
    pub fn name(&self) -> String {
        format!("{}_{:07}_s{}", self.category.name(), self.object_seed, self.sequence)
    }
}

impl Job {
    /// The job a sample folder was written by, from its name
    /// (`category_seed_sN`, as [`Job::name`] makes it).
    pub fn from_name(name: &str) -> Option<Job> {
        let (rest, sequence) = name.rsplit_once("_s")?;
        let (category, seed) = rest.rsplit_once('_')?;
        Some(Job {
            category: Category::from_name(category)?,
            object_seed: seed.parse().ok()?,
            sequence: sequence.parse().ok()?,
        })
    }
}

/// The settings a sample folder was written with, read back from it (its
/// captures, image sizes and ground truth): views and states from
/// `transforms.json`, the resolutions from its images, the novel and extra
/// supervision views from their captures. Camera ranges are the default
/// ones (`art generate` has no flags for them) and the looks plain; a
/// random-looks sample's `--res` is read from its novel views.
pub fn settings_of_sample(dir: &Path) -> Result<SampleSettings, DataError> {
    use art_core::formats::capture::Capture;
    let cap = Capture::read(dir)?;
    let states = cap.state_count.max(1);
    let per_state = |c: &Capture| c.frames.len() / c.state_count.max(1);
    let first = &cap.frames[0];
    let sup_res = match first.part_images.first() {
        Some(p) => {
            image::image_dimensions(p)
                .map_err(|e| DataError::Invalid(format!("{}: {e}", p.display())))?
                .0
        }
        None => 2 * first.camera.intrinsics.width,
    };
    // The novel views are at the settings' resolution whatever the looks
    // (random looks render the inputs at their own).
    let novel_dir = dir.join("novel");
    let (novel, res) = if novel_dir.join("transforms.json").is_file() {
        let c = Capture::read(&novel_dir)?;
        (per_state(&c), c.frames[0].camera.intrinsics.width)
    } else {
        (0, first.camera.intrinsics.width)
    };
    let sup = dir.join("supervise");
    let supervision =
        if sup.join("transforms.json").is_file() { per_state(&Capture::read(&sup)?) } else { 0 };
    let gt = art_core::formats::parts_json::read_parts_json(&dir.join("gt/parts.json"), false)?;
    Ok(SampleSettings {
        views: cap.frames.len() / states,
        states,
        novel,
        supervision,
        res,
        sup_res,
        background: cap.background,
        radius: gt.radius,
        ..SampleSettings::default()
    })
}

/// Writes the sample at `sample` again into `out` with other `looks`: the
/// same object, states and camera directions (a sample's randomness comes
/// from its name alone), rendered as `looks` says. With
/// `LooksMode::Plain` a plain sample is written again byte for byte.
pub fn write_with_looks(sample: &Path, out: &Path, looks: LooksMode) -> Result<(), DataError> {
    let name = sample.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let job = Job::from_name(&name).ok_or_else(|| {
        DataError::Invalid(format!(
            "{}: not a generated sample's name (category_seed_sN), so it cannot be rendered again",
            sample.display()
        ))
    })?;
    let settings = SampleSettings { looks, ..settings_of_sample(sample)? };
    let seq = sequence_for(job.category, job.object_seed, job.sequence, &settings);
    write_sample(&seq, &settings, &name, out)?;
    Ok(())
}

/// Every job of a spec, in a fixed order.
pub fn jobs(spec: &DatasetSpec) -> Result<Vec<Job>, DataError> {
    if spec.seed.saturating_add(spec.count) > SPLIT_SIZE {
        return Err(DataError::Invalid(format!(
            "--seed {} + --count {} leaves the split's seed range (at most {SPLIT_SIZE} objects per category)",
            spec.seed, spec.count
        )));
    }
    let mut out = vec![];
    for &category in &spec.categories {
        for i in 0..spec.count {
            for sequence in 0..spec.sequences {
                out.push(Job {
                    category,
                    object_seed: spec.split.base() + spec.seed + i,
                    sequence,
                });
            }
        }
    }
    Ok(out)
}

/// The outcome of one job.
#[derive(Debug, Clone)]
pub enum Outcome {
    Written(SampleStats),
    Skipped,
}

/// Every sample folder (with `transforms.json` and `gt/parts.json`)
/// directly under `data`, sorted by name; an error naming `data` when there
/// is none (what training, refits and benchmarks read).
pub fn sample_dirs(data: &Path) -> Result<Vec<PathBuf>, art_core::Error> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(data)
        .map_err(|e| art_core::Error::io(data, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("transforms.json").is_file() && p.join("gt/parts.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(art_core::Error::NoSamples { path: data.to_path_buf() });
    }
    Ok(dirs)
}

/// Refuses a complete sample at `dir` that was written with other settings
/// than `want` (a dataset folder generated again with another `--res`,
/// `--views`, `--looks`, …): skipping it would leave a dataset of mixed
/// samples that says it is whole. What a sample cannot tell (its camera
/// ranges; under random looks its background and, without novel views, its
/// `--res`) is not compared.
pub fn check_written_like(dir: &Path, want: &SampleSettings) -> Result<(), DataError> {
    let got = settings_of_sample(dir)?;
    let random = dir.join("meta.json").is_file();
    let mut differ = vec![];
    let mut compare = |name: &str, a: String, b: String| {
        if a != b {
            differ.push(format!("{name} {a}, not {b}"));
        }
    };
    let mode = |r: bool| if r { "random" } else { "plain" }.to_string();
    compare("looks", mode(random), mode(want.looks == LooksMode::Random));
    compare("views", got.views.to_string(), want.views.to_string());
    compare("states", got.states.to_string(), want.states.to_string());
    compare("novel views", got.novel.to_string(), want.novel.to_string());
    compare("supervision views", got.supervision.to_string(), want.supervision.to_string());
    compare("sup-res", got.sup_res.to_string(), want.sup_res.to_string());
    if !random || got.novel > 0 {
        compare("res", got.res.to_string(), want.res.to_string());
    }
    if !random {
        compare("background", format!("{:?}", got.background), format!("{:?}", want.background));
    }
    if differ.is_empty() {
        return Ok(());
    }
    Err(DataError::Invalid(format!(
        "{}: a complete sample written with other settings ({}); generate into another folder, \
         or remove the old samples first",
        dir.display(),
        differ.join(", ")
    )))
}

/// Whether `dir` holds a whole sample: the marker its atomic write put in
/// last ([`art_core::atomic::OUTPUT_MARKER`]), and every file its captures
/// (inputs, `novel/`, `supervise/`) and its ground truth name. A sample that
/// is not whole (damaged, or cut short by an older art without the marker)
/// is written again.
pub fn sample_is_complete(dir: &Path) -> bool {
    use art_core::formats::capture::Capture;
    if !dir.join(art_core::atomic::OUTPUT_MARKER).is_file() || Capture::read(dir).is_err() {
        return false;
    }
    let optional_capture_ok = |sub: &str| {
        let json = dir.join(sub).join("transforms.json");
        !json.exists() || Capture::read(&json).is_ok()
    };
    optional_capture_ok("novel")
        && optional_capture_ok("supervise")
        && art_core::formats::parts_json::read_parts_json(&dir.join("gt/parts.json"), true).is_ok()
}

/// Generates every sample of `spec` under `out`, calling `progress` after
/// each one. Returns the outcomes in job order.
pub fn generate(
    spec: &DatasetSpec,
    out: &Path,
    progress: &(dyn Fn(&Job, &Outcome) + Sync),
) -> Result<Vec<(Job, Outcome)>, DataError> {
    std::fs::create_dir_all(out).map_err(|e| art_core::Error::io(out, e))?;
    let jobs = jobs(spec)?;
    jobs.into_par_iter()
        .map(|job| {
            let dir: PathBuf = out.join(job.name());
            let outcome = if sample_is_complete(&dir) {
                check_written_like(&dir, &spec.sample)?;
                Outcome::Skipped
            } else {
                let seq = sequence_for(job.category, job.object_seed, job.sequence, &spec.sample);
                Outcome::Written(write_sample(&seq, &spec.sample, &job.name(), &dir)?)
            };
            progress(&job, &outcome);
            Ok((job, outcome))
        })
        .collect()
}

/// What `art generate --assets DIR` found: the assets of the split it was
/// asked for, imported, and those it refused with their reasons (assets of
/// other splits are neither).
#[derive(Debug)]
pub struct AssetImport {
    pub imported: Vec<(crate::assets::Asset, crate::assets::Imported)>,
    pub refused: Vec<crate::assets::AssetError>,
}

/// Finds and imports the assets under `dir` that belong to `split`
/// ([`crate::assets::asset_split`]).
pub fn import_assets(
    dir: &Path,
    split: Split,
    frame: crate::assets::SourceFrame,
    radius: f64,
) -> Result<AssetImport, crate::assets::AssetError> {
    use crate::assets::{asset_split, find_assets, import_urdf};
    let found: Vec<_> =
        find_assets(dir)?.into_iter().filter(|a| asset_split(&a.name) == split).collect();
    let results: Vec<_> =
        found.into_par_iter().map(|a| (import_urdf(&a.urdf, frame, radius), a)).collect();
    let mut out = AssetImport { imported: vec![], refused: vec![] };
    for (result, asset) in results {
        match result {
            Ok(imported) => out.imported.push((asset, imported)),
            Err(e) => out.refused.push(e),
        }
    }
    Ok(out)
}

/// The sample folder name of sequence `sequence` of asset `name`:
/// `asset-NAME_sN`, with characters other than ASCII letters, digits, `-`
/// and `.` replaced by `-`.
pub fn asset_sample_name(name: &str, sequence: u64) -> String {
    let clean: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '-' })
        .collect();
    format!("asset-{clean}_s{sequence}")
}

/// Writes `sequences` samples of every imported asset under `out`, as
/// [`generate`] does for the generator's objects (complete samples kept,
/// in parallel, deterministic). Returns each sample's name and outcome.
pub fn generate_assets(
    imported: &[(crate::assets::Asset, crate::assets::Imported)],
    sequences: u64,
    settings: &SampleSettings,
    out: &Path,
    progress: &(dyn Fn(&str, &Outcome) + Sync),
) -> Result<Vec<(String, Outcome)>, DataError> {
    std::fs::create_dir_all(out).map_err(|e| art_core::Error::io(out, e))?;
    let jobs: Vec<(usize, u64, String)> = imported
        .iter()
        .enumerate()
        .flat_map(|(i, (a, _))| (0..sequences).map(move |s| (i, s, asset_sample_name(&a.name, s))))
        .collect();
    let mut names: Vec<&String> = jobs.iter().map(|j| &j.2).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(DataError::Invalid(format!(
            "two assets would write the sample `{}` (their names differ only in characters a folder name cannot keep)",
            w[0]
        )));
    }
    jobs.into_par_iter()
        .map(|(i, sequence, name)| {
            let dir = out.join(&name);
            let outcome = if sample_is_complete(&dir) {
                check_written_like(&dir, settings)?;
                Outcome::Skipped
            } else {
                let (asset, object) = &imported[i];
                let seq =
                    crate::sample::sequence_for_asset(object, &asset.name, sequence, settings);
                Outcome::Written(write_sample(&seq, settings, &name, &dir)?)
            };
            progress(&name, &outcome);
            Ok((name, outcome))
        })
        .collect()
}
