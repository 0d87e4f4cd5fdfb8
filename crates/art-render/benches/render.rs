//! The renderer on the `tiny` preset's training batch: P = 4 parts, planes
//! `[4, 6, 16, 32, 32]`, 1024 rays, 32 samples per part per ray, field MLPs
//! of width 64. Rays per second forward and forward+backward, and the split
//! into stages (ray geometry, plane sampling, MLPs + density, compositing),
//! each stage timed alone (forward, and forward+backward with its inputs as
//! leaves), and the render with 32 importance samples per part added
//! (training's default; the gradient-free pass included). Median of 5
//! after one warm-up run.
//!
//! `cargo bench -p art-render [--features fused]` (release profile, `flex`
//! CPU device; with `fused`, also the fused plane-sampling rows).

use art_core::camera::{Camera, Intrinsics};
use art_core::{JointKind, Vec3};
use art_render::composite::{accumulate, composite_parts};
use art_render::density::density;
use art_render::field::{normalise_points, query_hexaplanes, query_hexaplanes_grid_sample};
#[cfg(feature = "fused")]
use art_render::fused::query_hexaplanes_fused;
use art_render::render::sample_rays;
use art_render::{
    render, Activation, FieldConfig, FieldDecoder, Parts, Prior, Rays, RenderOptions, Sampling,
};
use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;

const P: usize = 4;
const C: usize = 16;
const R: usize = 32;
const SIDE: u32 = 32; // 32 × 32 = 1024 rays
const S: usize = 32;

fn median_of_5(mut f: impl FnMut(), dev: &Device) -> f64 {
    f();
    dev.sync().expect("sync");
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let start = Instant::now();
            f();
            dev.sync().expect("sync");
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[2]
}

fn parts(dev: &Device, grad: bool) -> Parts {
    let g2 = |t: Tensor<2>| if grad { t.require_grad() } else { t };
    let planes = Tensor::<5>::random([P, 6, C, R, R], Distribution::Normal(0.0, 0.5), dev);
    let dynamics = Tensor::<1>::from_floats([0.0, 0.1, -0.15, 0.2], dev);
    Parts {
        planes: if grad { planes.require_grad() } else { planes },
        center: g2(Tensor::from_floats(
            [[0.0, 0.0, -0.1], [0.2, -0.1, 0.15], [-0.2, 0.1, 0.1], [0.0, -0.2, 0.3]],
            dev,
        )),
        size: g2(Tensor::from_floats(
            [[0.9, 0.8, 0.6], [0.4, 0.5, 0.4], [0.5, 0.4, 0.5], [0.6, 0.3, 0.2]],
            dev,
        )),
        axis: g2(Tensor::from_floats(
            [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            dev,
        )),
        pivot: g2(Tensor::from_floats(
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.45, 0.05, 0.0], [0.0, -0.35, 0.2]],
            dev,
        )),
        dynamics: if grad { dynamics.require_grad() } else { dynamics },
        kinds: vec![
            None,
            Some(JointKind::Prismatic),
            Some(JointKind::Revolute),
            Some(JointKind::Revolute),
        ],
    }
}

fn rays(dev: &Device) -> Rays {
    let cam = Camera::look_at(
        Intrinsics::from_fov(SIDE, SIDE, 0.5),
        Vec3::new(0.8, -1.6, 0.9),
        Vec3::new(0.0, 0.0, 0.05),
    );
    let r: Vec<_> = (0..SIDE)
        .flat_map(|j| (0..SIDE).map(move |i| (i, j)))
        .map(|(i, j)| cam.ray_through(i as f64 + 0.5, j as f64 + 0.5))
        .collect();
    Rays::from_core(&r, dev)
}

fn main() {
    let base = Device::flex();
    let ad = base.clone().autodiff();
    base.seed(0);
    let config = FieldConfig { plane_channels: C, ..FieldConfig::default() };
    let decoder: FieldDecoder = config.init(&base);
    let decoder_ad: FieldDecoder = decoder.clone().fork(&ad);
    let options = RenderOptions {
        samples_per_part: S,
        beta: 0.01,
        sampling: Sampling::Stratified { seed: 1 },
        ..RenderOptions::default()
    };
    // stage inputs below are dense (every pair), as without skipping
    let stage_options = RenderOptions { skip_missed: false, ..options.clone() };
    let (parts_fwd, rays_fwd) = (parts(&base, false), rays(&base));
    let rays_ad = rays(&ad);
    let n = rays_fwd.len();

    let hits: f32 = render(&decoder, &parts_fwd, &rays_fwd, &options)
        .expect("render")
        .samples
        .hit
        .mean()
        .into_scalar();
    println!("art-render bench: P = {P}, planes [{P}, 6, {C}, {R}, {R}], {n} rays, {S} samples/part/ray, hidden {}, {:.0}% of ray-part pairs hit a box", config.hidden, 100.0 * hits);

    let whole = |options: &RenderOptions| {
        let fwd = median_of_5(
            || {
                let out = render(&decoder, &parts_fwd, &rays_fwd, options).expect("render");
                let _ = out.composite.rgb.sum().into_scalar::<f32>();
            },
            &base,
        );
        let fwd_bwd = median_of_5(
            || {
                let p = parts(&ad, true);
                let out = render(&decoder_ad, &p, &rays_ad, options).expect("render");
                let loss = out.composite.rgb.mean()
                    + out.parts.opacity.mean()
                    + out.composite.depth.mean();
                let grads = loss.backward();
                let _ = p.planes.grad(&grads).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        );
        (fwd, fwd_bwd)
    };
    let (fwd, fwd_bwd) = whole(&options);
    let dense_options = RenderOptions { skip_missed: false, ..options.clone() };
    let (dense_fwd, dense_fwd_bwd) = whole(&dense_options);
    // training's default: 32 more samples where a gradient-free pass found
    // the surface (the pass is inside both timings)
    let importance_options = RenderOptions { importance_samples: S, ..options.clone() };
    let (imp_fwd, imp_fwd_bwd) = whole(&importance_options);
    #[cfg(feature = "fused")]
    let extra_wholes = {
        let fused =
            RenderOptions { plane_sampler: art_render::PlaneSampler::Fused, ..options.clone() };
        let (f, fb) = whole(&fused);
        let fused_dense = RenderOptions { skip_missed: false, ..fused };
        let (fd, fdb) = whole(&fused_dense);
        vec![
            ("render, skip missed, fused plane sampling", f, fb),
            ("render, every pair, fused plane sampling", fd, fdb),
        ]
    };
    #[cfg(not(feature = "fused"))]
    let extra_wholes: Vec<(&str, f64, f64)> = vec![];
    let relu_decoder: FieldDecoder =
        FieldConfig { activation: Activation::Relu, ..config.clone() }.init(&base);

    // stage inputs, computed once
    let (t, delta, points, _hit) =
        sample_rays(&parts_fwd, &rays_fwd, config.radius, &stage_options);
    let (offset, x_hat) = normalise_points(
        points.reshape([P, n * S, 3]),
        parts_fwd.center.clone(),
        parts_fwd.size.clone(),
    );
    let features = query_hexaplanes(parts_fwd.planes.clone(), x_hat.clone());
    let half = parts_fwd.size.clone().reshape([P, 1, 3]) * 0.5;
    let half_ad = Tensor::<3>::from_data(half.to_data(), &ad);
    let field = decoder.decode(features.clone(), offset.clone(), half.clone());
    let sigma = density(field.sdf.clone().reshape([P, n, S]), options.beta);
    let rgb = field.rgb.clone().reshape([P, n, S, 3]);
    let tau = sigma * delta;
    let leaf = |x: &Tensor<3>| Tensor::<3>::from_data(x.to_data(), &ad).require_grad();
    let leaf4 = |x: &Tensor<4>| Tensor::<4>::from_data(x.to_data(), &ad).require_grad();

    let mut rows: Vec<(&str, f64, f64)> = vec![];
    rows.push((
        "ray geometry (inverse transform, slab, t)",
        median_of_5(
            || {
                let (t, ..) = sample_rays(&parts_fwd, &rays_fwd, config.radius, &options);
                let _ = t.sum().into_scalar::<f32>();
            },
            &base,
        ),
        median_of_5(
            || {
                let p = parts(&ad, true);
                let (t, _, pts, _) = sample_rays(&p, &rays_ad, config.radius, &options);
                let g = (t.sum() + pts.sum()).backward();
                let _ = p.center.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        ),
    ));
    rows.push((
        "plane sampling (gather, the default)",
        median_of_5(
            || {
                let _ = query_hexaplanes(parts_fwd.planes.clone(), x_hat.clone())
                    .sum()
                    .into_scalar::<f32>();
            },
            &base,
        ),
        median_of_5(
            || {
                let planes = Tensor::<5>::from_data(parts_fwd.planes.to_data(), &ad).require_grad();
                let x = leaf(&x_hat);
                let g = query_hexaplanes(planes.clone(), x).sum().backward();
                let _ = planes.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        ),
    ));
    rows.push((
        "plane sampling, grid_sample_2d reference",
        median_of_5(
            || {
                let _ = query_hexaplanes_grid_sample(parts_fwd.planes.clone(), x_hat.clone())
                    .sum()
                    .into_scalar::<f32>();
            },
            &base,
        ),
        median_of_5(
            || {
                let planes = Tensor::<5>::from_data(parts_fwd.planes.to_data(), &ad).require_grad();
                let x = leaf(&x_hat);
                let g = query_hexaplanes_grid_sample(planes.clone(), x).sum().backward();
                let _ = planes.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        ),
    ));
    #[cfg(feature = "fused")]
    rows.push((
        "plane sampling, fused CPU operation",
        median_of_5(
            || {
                let _ = query_hexaplanes_fused(parts_fwd.planes.clone(), x_hat.clone())
                    .sum()
                    .into_scalar::<f32>();
            },
            &base,
        ),
        median_of_5(
            || {
                let planes = Tensor::<5>::from_data(parts_fwd.planes.to_data(), &ad).require_grad();
                let x = leaf(&x_hat);
                let g = query_hexaplanes_fused(planes.clone(), x).sum().backward();
                let _ = planes.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        ),
    ));
    // The field MLPs, prior and density of one decoder: forward, and forward
    // + backward to the features.
    let decode_row = |dec: &FieldDecoder| {
        let dec_ad: FieldDecoder = dec.clone().fork(&ad);
        let forward = median_of_5(
            || {
                let f = dec.decode(features.clone(), offset.clone(), half.clone());
                let _ = (density(f.sdf, options.beta).sum() + f.rgb.sum()).into_scalar::<f32>();
            },
            &base,
        );
        let backward = median_of_5(
            || {
                let (f, o) = (leaf(&features), leaf(&offset));
                let out = dec_ad.decode(f.clone(), o, half_ad.clone());
                let g = (density(out.sdf, options.beta).sum() + out.rgb.sum()).backward();
                let _ = f.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        );
        (forward, backward)
    };
    let sphere_decoder: FieldDecoder =
        FieldConfig { prior: Prior::Sphere, ..config.clone() }.init(&base);
    for (name, dec) in [
        ("MLPs + SDF prior + density, SiLU, box prior (default)", &decoder),
        ("MLPs + SDF prior + density, ReLU", &relu_decoder),
        ("MLPs + SDF prior + density, SiLU, sphere prior (the paper's)", &sphere_decoder),
    ] {
        let (forward, backward) = decode_row(dec);
        rows.push((name, forward, backward));
    }
    let composite_both = |t: Tensor<3>, tau: Tensor<3>, rgb: Tensor<4>| {
        let per_part = accumulate(
            t.clone().reshape([P * n, S]),
            tau.clone().reshape([P * n, S]),
            rgb.clone().reshape([P * n, S, 3]),
        );
        let all = composite_parts(t, tau, rgb);
        per_part.rgb.sum() + per_part.opacity.sum() + all.rgb.sum() + all.depth.sum()
    };
    rows.push((
        "compositing (per part + sorted composite)",
        median_of_5(
            || {
                let _ = composite_both(t.clone(), tau.clone(), rgb.clone()).into_scalar::<f32>();
            },
            &base,
        ),
        median_of_5(
            || {
                let (tl, taul, rgbl) = (leaf(&t), leaf(&tau), leaf4(&rgb));
                let g = composite_both(tl, taul.clone(), rgbl).backward();
                let _ = taul.grad(&g).expect("grad").sum().into_scalar::<f32>();
            },
            &ad,
        ),
    ));

    println!();
    println!(
        "{:<46} {:>9} {:>11} {:>11} {:>13}",
        "", "fwd ms", "fwd+bwd ms", "fwd rays/s", "fwd+bwd rays/s"
    );
    let row = |name: &str, f: f64, fb: f64| {
        println!(
            "{name:<46} {:>9.1} {:>11.1} {:>11.0} {:>13.0}",
            1e3 * f,
            1e3 * fb,
            n as f64 / f,
            n as f64 / fb
        );
    };
    row("render, skip missed pairs (default)", fwd, fwd_bwd);
    row("render, every ray-part pair", dense_fwd, dense_fwd_bwd);
    row("render, + 32 importance samples (training)", imp_fwd, imp_fwd_bwd);
    for (name, f, fb) in &extra_wholes {
        row(name, *f, *fb);
    }
    println!("stages alone, on every ray-part pair ({} samples):", P * n * S);
    for (name, f, fb) in &rows {
        println!("{:<46} {:>9.1} {:>11.1}", format!("  {name}"), 1e3 * f, 1e3 * fb);
    }
}
