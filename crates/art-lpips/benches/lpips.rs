//! LPIPS timings on this machine (flex CPU device, f32): forward, and
//! forward + backward to the first image, of one 64×64 pair and of a batch
//! of 8 64×64 pairs. `cargo bench -p art-lpips --bench lpips [-- RUNS]`
//! (default 7 runs after one warm-up; the median is printed).

use art_lpips::Lpips;
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn time(runs: usize, dev: &Device, mut f: impl FnMut()) -> f64 {
    let mut times = vec![];
    for run in 0..=runs {
        let start = Instant::now();
        f();
        dev.sync().expect("sync");
        if run > 0 {
            times.push(start.elapsed().as_secs_f64());
        }
    }
    median(times)
}

fn main() {
    let runs = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .find_map(|a| a.parse().ok())
        .unwrap_or(7);
    let base = Device::flex();
    let ad = base.clone().autodiff();
    base.seed(0);
    let lpips = Lpips::load_default(&base).expect("weights");
    let lpips_ad = Lpips::load_default(&ad).expect("weights");
    println!("LPIPS (AlexNet, v0.1), flex CPU, f32, median of {runs}");
    println!("batch  size    forward_ms  fwd+bwd_ms");
    for n in [1usize, 8] {
        let shape = [n, 3, 64, 64];
        let u = Distribution::Uniform(0.0, 1.0);
        let a = Tensor::<4>::random(shape, u, &base);
        let b = Tensor::<4>::random(shape, u, &base);
        let fwd = time(runs, &base, || {
            let d = lpips.forward(a.clone(), b.clone());
            let _ = d.sum().into_scalar::<f32>();
        });
        let a_ad = Tensor::<4>::from_data(a.to_data(), &ad);
        let b_ad = Tensor::<4>::from_data(b.to_data(), &ad);
        let bwd = time(runs, &ad, || {
            let x = a_ad.clone().require_grad();
            let loss = lpips_ad.forward(x.clone(), b_ad.clone()).sum();
            let grads = loss.backward();
            let g = x.grad(&grads).expect("gradient");
            let _ = g.sum().into_scalar::<f32>();
        });
        println!("{n:5}  64x64  {:10.2}  {:10.2}", fwd * 1e3, bwd * 1e3);
    }
}
