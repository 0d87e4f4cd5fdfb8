//! Reconstruction cost end to end with the bundled weights (`weights/tiny`)
//! on generated test-split storage captures (128², 4 views × 2 states, the
//! `art generate` defaults): a 2-part object (seed 5) and a 5-part one
//! (seed 0, the README's main job), at the default mesh resolution.
//! Prints the median seconds of each stage (read, preprocess, forward,
//! meshing, export) and in total over N runs (after one warm-up run, whose
//! times are printed too: the cost of a first run in a fresh process, as
//! `art reconstruct` is), and where the meshing went (SDF queries, marching
//! cubes, colours, baking).
//!
//! `cargo bench -p art-recon --bench reconstruct [-- --runs N] [-- --mesh-res R]`
//! (default 5 runs, mesh resolution 96). The total is what
//! `write_reconstruction` reports, from the start of `reconstruct` (the
//! weights are loaded once, before).

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_recon::{load_weights, reconstruct, write_reconstruction, ReconOptions, Timings};
use std::path::{Path, PathBuf};
use std::time::Instant;

mod common;
use common::{arg, median};

/// Generates the test-split storage sample with object seed `seed` under
/// `dir`; returns its folder.
fn sample(dir: &Path, seed: u64) -> PathBuf {
    let spec = DatasetSpec {
        categories: vec![Category::Storage],
        count: 1,
        seed,
        split: Split::Test,
        sequences: 1,
        sample: SampleSettings { novel: 0, ..Default::default() },
    };
    let out = generate(&spec, dir, &|_, _| {}).expect("generate");
    dir.join(out[0].0.name())
}

fn main() {
    let runs = arg("--runs").unwrap_or(5).max(1);
    let mesh_res = arg("--mesh-res").unwrap_or(ReconOptions::default().mesh_res);
    let device = art_model::default_device();
    let weights_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../weights/tiny");
    let weights = load_weights(&weights_dir, &device).expect("bundled weights");
    let tmp = tempfile::tempdir().expect("tmp");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "reconstruct, weights/tiny, mesh resolution {mesh_res}, median of {runs} runs (+1 warm-up), {cores} cores"
    );
    println!(
        "{:<8} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} {:>8} {:>9} {:>9}",
        "object",
        "read",
        "preproc",
        "forward",
        "meshing",
        "export",
        "total",
        "sdf",
        "mc",
        "colour",
        "bake",
        "queries",
        "triangles"
    );
    for (label, seed, want) in [("2-part", 5u64, 2usize), ("5-part", 0, 5)] {
        let capture = sample(&tmp.path().join("data"), seed);
        let opts = ReconOptions { mesh_res, ..Default::default() };
        let mut all: Vec<Timings> = vec![];
        let mut cold = Timings::default();
        let mut prof: Vec<[f64; 4]> = vec![];
        let (mut queries, mut triangles) = (0, 0);
        for run in 0..=runs {
            let started = Instant::now();
            let rec = reconstruct(&capture, &weights, &opts).expect("reconstruct");
            assert_eq!(rec.object.parts.len(), want, "{label}: part count of the sample");
            let out = tmp.path().join(format!("rec_{label}_{run}"));
            let t = write_reconstruction(&rec, &weights, &out, started).expect("write");
            if run == 0 {
                cold = t; // the warm-up: a first run in a fresh process, as `art reconstruct` is
                continue;
            }
            all.push(t);
            let p = &rec.mesh_profile;
            let sum = |f: fn(&art_recon::PartMeshProfile) -> f64| p.iter().map(f).sum::<f64>();
            prof.push([
                sum(|q| q.sdf_s),
                sum(|q| q.extract_s - q.sdf_s),
                sum(|q| q.color_s),
                sum(|q| q.bake_s),
            ]);
            if run == runs && std::env::args().any(|a| a == "--detail") {
                for (k, q) in p.iter().enumerate() {
                    println!("  {label} part {k}: {q:?}");
                }
            }
            queries = p.iter().map(|q| q.sdf_queries).sum::<usize>();
            triangles = p.iter().map(|q| q.triangles).sum::<usize>();
        }
        let m = |f: fn(&Timings) -> f64| median(all.iter().map(f).collect());
        let mp = |i: usize| median(prof.iter().map(|p| p[i]).collect());
        println!(
            "{:<8} {:>7.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} | {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>9} {:>9}",
            label,
            m(|t| t.read),
            m(|t| t.preprocess),
            m(|t| t.forward),
            m(|t| t.mesh),
            m(|t| t.export),
            m(|t| t.total),
            mp(0),
            mp(1),
            mp(2),
            mp(3),
            queries,
            triangles
        );
        println!(
            "{:<8} {:>7.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} | (first run)",
            "", cold.read, cold.preprocess, cold.forward, cold.mesh, cold.export, cold.total
        );
    }
    println!("(seconds; sdf = field queries inside marching cubes, mc = marching cubes and clean-up without them)");
}
