//! Forward time of the presets on this machine, with parameter counts,
//! analytic FLOPs and achieved GFLOP/s. `cargo bench -p art-model --bench
//! forward [-- PRESET...]` (default: tiny small paper). Input: V = 4 views
//! per state, T = 2, P = 4 parts.

use art_core::camera::{Camera, Intrinsics};
use art_core::Vec3;
use art_model::flops::forward_flops;
use art_model::{ArtModel, ModelConfig, View};
use burn::module::Module;
use burn::tensor::Device;
use std::time::Instant;

fn main() {
    let presets: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let presets = if presets.is_empty() {
        vec!["tiny".into(), "small".into(), "paper".into()]
    } else {
        presets
    };
    let dev = Device::flex();
    println!("preset  params     GFLOP   forward_s (median)  GFLOP/s");
    for name in presets {
        let Some(cfg) = ModelConfig::preset(&name) else {
            eprintln!("unknown preset {name}");
            continue;
        };
        dev.seed(0);
        let model = ArtModel::new(&cfg, &dev).expect("model");
        let s = cfg.image_size;
        let views: Vec<View> = (0..cfg.states)
            .flat_map(|t| {
                (0..4).map(move |i| {
                    let a = 0.6 * i as f64 - 0.9;
                    let cam = Camera::look_at(
                        Intrinsics::from_fov(s as u32, s as u32, 0.7),
                        Vec3::new(3.0 * a.sin(), -3.0 * a.cos(), 1.0),
                        Vec3::zeros(),
                    );
                    View { rgb: vec![0.5; 3 * s * s], camera: cam, state: t }
                })
            })
            .collect();
        let parts = 4;
        let runs = if name == "paper" { 1 } else { 5 };
        let mut times = vec![];
        for run in 0..=runs {
            let start = Instant::now();
            let out = model.forward(&views, parts).expect("forward");
            let _ = out.planes.sum().into_scalar::<f32>();
            dev.sync().expect("sync");
            if run > 0 || runs == 1 {
                times.push(start.elapsed().as_secs_f64());
            }
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let gflop = forward_flops(&cfg, views.len(), parts).total() / 1e9;
        println!(
            "{name:7} {:>9} {gflop:>8.2} {median:>12.3}          {:>7.1}",
            model.num_params(),
            gflop / median
        );
    }
}
