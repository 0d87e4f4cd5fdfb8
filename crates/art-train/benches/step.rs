//! Training-step benchmark: steps/s of the `tiny` preset on this machine
//! and the split of one step (data, transformer, renderer, losses, backward,
//! optimizer), with and without the LPIPS crop loss.
//!
//! `cargo bench -p art-train --bench step` (release profile). Prints the
//! median of 8 timed steps after 2 warm-up steps, per configuration.

use art_data::dataset::{generate, DatasetSpec, Split};
use art_data::sample::SampleSettings;
use art_data::Category;
use art_model::ModelConfig;
use art_train::train::{Stage, StepMetrics, TrainConfig, Trainer};
use burn::tensor::Device;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let root = tempfile::tempdir().expect("tmp");
    let data = root.path().join("data");
    let spec = DatasetSpec {
        categories: Category::ORIGINAL.to_vec(),
        count: 2,
        seed: 0,
        split: Split::Train,
        sequences: 1,
        sample: SampleSettings { views: 4, novel: 0, res: 64, sup_res: 64, ..Default::default() },
    };
    generate(&spec, &data, &|_, _| {}).expect("generate");
    println!("config                         | s/step | steps/s | data  | transf | render | losses | backward | optim");
    for (batch, rays, lpips) in [(1, 512, 0.0), (2, 256, 0.0), (4, 256, 0.0), (4, 256, 0.2)] {
        let mut cfg = TrainConfig::new(ModelConfig::tiny(), Stage::Articulated, 10);
        cfg.batch = batch;
        cfg.rays_per_state = rays;
        cfg.weights.lpips = lpips;
        cfg.checkpoint_every = 1000;
        let run = root.path().join(format!("run_{batch}_{rays}_{lpips}"));
        let mut t = Trainer::new(cfg, &data, &run, false, None, Device::flex().autodiff())
            .expect("trainer");
        let log: Vec<StepMetrics> = (0..10).map(|_| t.train_step().expect("step")).collect();
        let timed = &log[2..];
        let m = |f: &dyn Fn(&StepMetrics) -> f64| median(timed.iter().map(f).collect());
        let s = m(&|x| x.seconds);
        println!(
            "batch {batch}, {rays:>3} rays, lpips {lpips:.1} | {s:6.3} | {:7.2} | {:.3} | {:.3}  | {:.3}  | {:.4} | {:.3}    | {:.3}",
            1.0 / s,
            m(&|x| x.split.data),
            m(&|x| x.split.transformer),
            m(&|x| x.split.render),
            m(&|x| x.split.losses),
            m(&|x| x.split.backward),
            m(&|x| x.split.optimizer),
        );
    }
}
