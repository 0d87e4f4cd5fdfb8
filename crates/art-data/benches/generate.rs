//! Dataset generation speed: storage furniture at 128² with 4 views × 2
//! states, 8 novel views per state and per-part images at 256², on all
//! cores, with plain looks and then random ones. Prints samples/s and the
//! share of worker time spent rendering and encoding PNGs. `cargo bench -p
//! art-data --bench generate [-- COUNT]`.

use art_data::dataset::{generate, DatasetSpec, Outcome, Split};
use art_data::looks::LooksMode;
use art_data::sample::SampleSettings;
use art_data::Category;
use std::time::Instant;

fn main() {
    let count: u64 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(60);
    for looks in [LooksMode::Plain, LooksMode::Random] {
        println!("{looks:?} looks:");
        bench(count, looks);
    }
}

fn bench(count: u64, looks: LooksMode) {
    let spec = DatasetSpec {
        categories: vec![Category::Storage],
        count,
        seed: 0,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings { looks, ..SampleSettings::default() },
    };
    let threads = rayon::current_num_threads();
    let mut rates = vec![];
    let mut last = None;
    for run in 0..3 {
        let dir = tempfile::tempdir().expect("tmp");
        let start = Instant::now();
        let out = generate(&spec, dir.path(), &|_, _| {}).expect("generate");
        let secs = start.elapsed().as_secs_f64();
        let (mut render, mut encode, mut images) = (0.0, 0.0, 0);
        for (_, o) in &out {
            if let Outcome::Written(s) = o {
                render += s.render_s;
                encode += s.encode_s;
                images += s.images;
            }
        }
        let worker = secs * threads as f64;
        println!(
            "run {run}: {count} samples, {images} images in {secs:.2} s = {:.1} samples/s; render {:.0}%, PNG encoding {:.0}%, other (files, meshes, GLB) {:.0}% of worker time ({threads} threads)",
            count as f64 / secs,
            100.0 * render / worker,
            100.0 * encode / worker,
            100.0 * (worker - render - encode) / worker
        );
        rates.push(count as f64 / secs);
        last = Some(secs);
    }
    rates.sort_by(f64::total_cmp);
    let _ = last;
    println!("median: {:.1} samples/s", rates[1]);
}
