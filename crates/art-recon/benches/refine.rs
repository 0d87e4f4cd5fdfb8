//! Cost of `art reconstruct --refine` with the bundled weights
//! (`weights/tiny`: 64² network inputs) on a generated test-split storage
//! capture (the `art generate` defaults: 4 views × 2 states, 8 views; 5
//! parts, seed 0, the README's main job): the refinement's seconds, its
//! steps per second, and the split (the data term before and after, the
//! forward pass with the losses, backward, optimiser), median over N runs
//! after one warm-up run. Where a part is unsure of its motion type, the
//! refinement fits the other type too: twice the steps, counted in the
//! steps per second.
//!
//! `cargo bench -p art-recon --bench refine [-- --runs N] [-- --steps S]`
//! (default 3 runs of the default steps, `art_recon::DEFAULT_REFINE_STEPS`).

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_recon::{load_weights, reconstruct, ReconOptions, RefineOptions};
use std::path::PathBuf;

mod common;
use common::{arg, median};

fn main() {
    let runs = arg("--runs").unwrap_or(3).max(1);
    let steps = arg("--steps").unwrap_or(art_recon::DEFAULT_REFINE_STEPS);
    let device = art_model::default_device();
    let weights_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../weights/tiny");
    let weights = load_weights(&weights_dir, &device).expect("bundled weights");
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = DatasetSpec {
        categories: vec![Category::Storage],
        count: 1,
        seed: 0,
        split: Split::Test,
        sequences: 1,
        sample: SampleSettings { novel: 0, ..Default::default() },
    };
    let out = generate(&spec, tmp.path(), &|_, _| {}).expect("generate");
    let capture = tmp.path().join(out[0].0.name());
    let refine = RefineOptions { steps, ..Default::default() };
    let opts = ReconOptions { refine: Some(refine.clone()), ..Default::default() };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "refine, weights/tiny, 5-part storage capture, {steps} steps of {} rays, median of \
         {runs} runs (+1 warm-up), {cores} cores",
        refine.rays
    );
    println!(
        "{:>8} {:>9} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10}",
        "refine",
        "steps/s",
        "measure",
        "forward",
        "backward",
        "optimiser",
        "PSNR start",
        "PSNR end"
    );
    let mut rows = vec![];
    for run in 0..=runs {
        let rec = reconstruct(&capture, &weights, &opts).expect("reconstruct");
        let r = rec.refine.expect("refine report");
        let s = r.split;
        // a part unsure of its motion type is fitted a second time
        let fits = 1 + usize::from(r.other_kind.is_some());
        let all_steps = (fits * steps) as f64;
        let row = [r.seconds, all_steps / r.seconds, s.measure, s.forward, s.backward, s.optimizer];
        if run == 0 {
            println!("warm-up: {:.2} s ({:.2} steps/s)", row[0], row[1]);
            if let Some(o) = &r.other_kind {
                println!(
                    "part_{} unsure of its motion type: fitted as {} too ({} fits of {steps} steps)",
                    o.part, o.kind.as_str(), fits
                );
            }
            continue;
        }
        println!(
            "{:>8.2} {:>9.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>10.2} {:>10.2}",
            row[0], row[1], row[2], row[3], row[4], row[5], r.start_psnr, r.end_psnr
        );
        rows.push(row);
    }
    let m = |i: usize| median(rows.iter().map(|r| r[i]).collect());
    println!(
        "median: {:.2} s, {:.2} steps/s; measure {:.2} s, forward {:.2} s, backward {:.2} s, \
         optimiser {:.2} s",
        m(0),
        m(1),
        m(2),
        m(3),
        m(4),
        m(5)
    );
}
