//! Evaluation speed: seconds per sample for `art_eval::evaluate` on storage
//! samples at the generator's default settings (128², 4 views × 2 states,
//! 8 novel views per state), the ground truth copied as the prediction.
//! `cargo bench -p art-eval [-- COUNT]` (default 4 samples, 3 runs each).

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_eval::{evaluate, EvalOptions};
use std::path::Path;
use std::time::Instant;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read dir") {
        let e = e.expect("entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("type").is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).expect("copy");
        }
    }
}

fn main() {
    let count: u64 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(4);
    let dir = tempfile::tempdir().expect("tmp");
    let spec = DatasetSpec {
        categories: vec![Category::Storage],
        count,
        seed: 0,
        split: Split::Test,
        sequences: 1,
        sample: SampleSettings::default(),
    };
    let data = dir.path().join("data");
    let jobs = generate(&spec, &data, &|_, _| {}).expect("generate");
    let mut pairs = vec![];
    for (job, _) in &jobs {
        let sample = data.join(job.name());
        let pred = dir.path().join("pred").join(job.name());
        copy_dir(&sample.join("gt"), &pred);
        pairs.push((pred, sample));
    }
    let opts = EvalOptions::default();
    let threads = rayon::current_num_threads();
    let mut per_run = vec![];
    for run in 0..3 {
        let start = Instant::now();
        let mut psnr = 0.0;
        for (pred, sample) in &pairs {
            let m = evaluate(pred, sample, &opts).expect("evaluate");
            psnr += m.psnr.unwrap_or(f64::NAN);
        }
        let secs = start.elapsed().as_secs_f64() / pairs.len() as f64;
        println!(
            "run {run}: {} samples, {secs:.3} s per sample ({threads} threads); mean PSNR of the ground truth as prediction {:.2} dB",
            pairs.len(),
            psnr / pairs.len() as f64
        );
        per_run.push(secs);
    }
    per_run.sort_by(f64::total_cmp);
    println!("median: {:.3} s per sample (goal ≤ 1 s)", per_run[1]);
}
