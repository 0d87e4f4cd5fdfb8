//! Renders against closed forms and against each other, in `f32` on the
//! default `flex` device: the sphere prior against ray–sphere intersection,
//! the composite of separated parts against their own renders, moving parts
//! against rays moved by `art_core`'s `f64` kinematics, and gradients
//! reaching everything (also from a real `ArtModel` output).

mod common;

use art_core::kinematics::{physical_from_normalised, ray_in_part};
use art_core::{Joint, JointKind, Ray, UnitVec3, Vec3};
use art_render::{render, FieldConfig, Parts, PlaneSampler, Prior, RenderOptions, Sampling};
use burn::tensor::{Device, Tensor};
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The sphere prior, whose render these tests know analytically.
fn small_config() -> FieldConfig {
    FieldConfig { plane_channels: 4, hidden: 16, prior: Prior::Sphere, ..FieldConfig::default() }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// With the SDF MLP's last layer zeroed the SDF is the prior
/// `‖x − c‖ − 0.1r`: silhouette and depth of the render match the analytic
/// ray–sphere intersection for a small β, and FD normals are radial.
#[test]
fn sphere_prior_renders_the_analytic_sphere() {
    let dev = Device::flex();
    let mut host = HostDecoder::new(small_config(), 1);
    host.zero_sdf_output();
    let decoder = host.build(&dev);
    let c = Vec3::new(0.1, -0.05, 0.2);
    let radius = 0.1;
    let parts = HostParts {
        planes: HostTensor::random(&mut ChaCha8Rng::seed_from_u64(3), &[1, 6, 4, 8, 8], -1.0, 1.0),
        center: HostTensor::new(c.iter().copied().collect(), &[1, 3]),
        size: HostTensor::new(vec![0.5, 0.6, 0.45], &[1, 3]),
        axis: HostTensor::new(vec![0.0, 0.0, 1.0], &[1, 3]),
        pivot: HostTensor::new(vec![0.0; 3], &[1, 3]),
        dynamics: HostTensor::new(vec![0.0], &[1]),
        kinds: vec![None],
    }
    .build(&dev, false);
    // rays from one point through a 20 × 20 grid on the plane through c
    let eye = c + Vec3::new(0.3, -1.5, 0.4);
    let fwd = (c - eye).normalize();
    let right = fwd.cross(&Vec3::z()).normalize();
    let up = right.cross(&fwd);
    let k = 20;
    let core_rays: Vec<Ray> = (0..k * k)
        .map(|i| {
            let (a, b) =
                ((i % k) as f64 / (k - 1) as f64 - 0.5, (i / k) as f64 / (k - 1) as f64 - 0.5);
            let target = c + right * (0.3 * a) + up * (0.3 * b);
            Ray::new(eye, (target - eye).normalize())
        })
        .collect();
    let beta = 0.002;
    let options = RenderOptions { samples_per_part: 256, beta, ..RenderOptions::default() };
    let out = render(&decoder, &parts, &rays(&core_rays, &dev), &options).expect("render");
    let opacity = to_vec(out.composite.opacity.clone());
    let depth = to_vec(out.composite.depth.clone());
    let margin = 5.0 * beta;
    let (mut hits, mut misses, mut depth_err) = (0, 0, 0.0f64);
    for (i, ray) in core_rays.iter().enumerate() {
        let oc = ray.origin - c;
        let b = ray.direction.dot(&oc);
        let dist = (oc.norm_squared() - b * b).max(0.0).sqrt(); // ray–centre distance
        if (dist - radius).abs() < margin {
            continue; // silhouette band
        }
        if dist < radius {
            hits += 1;
            assert!(
                opacity[i] > 0.99,
                "ray {i} (distance {dist:.4}) should hit: opacity {}",
                opacity[i]
            );
            let t_hit = -b - (radius * radius - dist * dist).sqrt();
            let d = depth[i] / opacity[i];
            depth_err = depth_err.max((d - t_hit).abs());
            assert!((d - t_hit).abs() < 0.01, "ray {i}: depth {d:.5} vs analytic {t_hit:.5}");
        } else {
            misses += 1;
            assert!(
                opacity[i] < 0.5,
                "ray {i} (distance {dist:.4}) should miss: opacity {}",
                opacity[i]
            );
        }
    }
    assert!(hits > 50 && misses > 50, "hits {hits}, misses {misses}");
    // the per-part render of the only part equals the composite
    let part_opacity = to_vec(out.parts.opacity.clone());
    assert!(max_abs_diff(&part_opacity, &opacity) < 1e-5);
    println!("sphere: {hits} hit rays, {misses} missing rays, max depth error {depth_err:.5}");

    // FD normals of the prior are radial
    let pts: Vec<f64> = [[0.18, -0.02, 0.25], [0.0, -0.1, 0.2], [0.12, -0.05, 0.1]]
        .iter()
        .flatten()
        .copied()
        .collect();
    let points: Tensor<3> = HostTensor::new(pts.clone(), &[1, 3, 3]).tensor(&dev);
    let n = to_vec(decoder.normals(
        parts.planes.clone(),
        parts.center.clone(),
        parts.size.clone(),
        points,
        1e-3,
    ));
    for (q, nq) in pts.chunks(3).zip(n.chunks(3)) {
        let r = Vec3::new(q[0], q[1], q[2]) - c;
        let expect = r.normalize();
        for k in 0..3 {
            assert!((nq[k] - expect[k]).abs() < 1e-3, "normal {nq:?} vs {expect:?}");
        }
    }
}

/// Two parts whose boxes are apart: where a ray meets one box only, the
/// composite equals that part's own render; where it meets both, one after
/// the other, the composite is front over back.
#[test]
fn composite_of_separated_parts_equals_their_own_renders() {
    let dev = Device::flex();
    let mut host_decoder = HostDecoder::new(small_config(), 2);
    host_decoder.tensors[3].data[0] = -0.1; // SDF offset: shapes larger than the prior
    let decoder = host_decoder.build(&dev);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let host = HostParts {
        planes: HostTensor::random(&mut rng, &[2, 6, 4, 8, 8], -1.5, 1.5),
        center: HostTensor::new(vec![-0.35, 0.0, 0.0, 0.35, 0.0, 0.0], &[2, 3]),
        size: HostTensor::new(vec![0.5, 0.5, 0.5, 0.5, 0.5, 0.5], &[2, 3]),
        axis: HostTensor::new(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0], &[2, 3]),
        pivot: HostTensor::new(vec![0.0; 6], &[2, 3]),
        dynamics: HostTensor::new(vec![0.0, 0.0], &[2]),
        kinds: vec![None, None],
    };
    let parts = host.build(&dev, false);
    // 1. rays along +y at x in (-0.6, 0.6) \ {|x| < 0.1}: each meets one box
    let mut side = vec![];
    for i in 0..24 {
        let x = -0.58 + 0.05 * i as f64;
        if x.abs() < 0.12 {
            continue;
        }
        for z in [-0.2, 0.0, 0.17] {
            side.push(Ray::new(Vec3::new(x, -2.0, z), Vec3::new(0.05 * z, 1.0, 0.03).normalize()));
        }
    }
    let options = RenderOptions { samples_per_part: 24, beta: 0.02, ..RenderOptions::default() };
    let out = render(&decoder, &parts, &rays(&side, &dev), &options).expect("render");
    let rgb = to_vec(out.composite.rgb.clone());
    let op = to_vec(out.composite.opacity.clone());
    let depth = to_vec(out.composite.depth.clone());
    let p_rgb = to_vec(out.parts.rgb.clone());
    let p_op = to_vec(out.parts.opacity.clone());
    let p_depth = to_vec(out.parts.depth.clone());
    let hit = to_vec(out.samples.hit.clone());
    let n = side.len();
    let mut checked = [0, 0];
    for (i, ray) in side.iter().enumerate() {
        let p = if ray.origin.x < 0.0 { 0 } else { 1 };
        assert_eq!(hit[p * n + i], 1.0);
        assert_eq!(hit[(1 - p) * n + i], 0.0);
        checked[p] += 1;
        assert!((op[i] - p_op[p * n + i]).abs() < 1e-5);
        assert!((depth[i] - p_depth[p * n + i]).abs() < 1e-5);
        for k in 0..3 {
            assert!((rgb[3 * i + k] - p_rgb[3 * (p * n + i) + k]).abs() < 1e-5);
        }
    }
    assert!(checked[0] > 10 && checked[1] > 10);
    assert!(op.iter().any(|&o| o > 0.5), "the scene should not be empty");

    // 2. rays along +x meet part 0, then part 1: composite = front over back
    let through: Vec<Ray> = (0..12)
        .map(|i| {
            Ray::new(
                Vec3::new(-2.0, -0.2 + 0.035 * i as f64, 0.1 - 0.02 * i as f64),
                Vec3::new(1.0, 0.01, 0.02).normalize(),
            )
        })
        .collect();
    let out = render(&decoder, &parts, &rays(&through, &dev), &options).expect("render");
    let n = through.len();
    let bg = options.background;
    let (rgb, op, depth) =
        (to_vec(out.composite.rgb), to_vec(out.composite.opacity), to_vec(out.composite.depth));
    let (p_rgb, p_op, p_depth) =
        (to_vec(out.parts.rgb), to_vec(out.parts.opacity), to_vec(out.parts.depth));
    for i in 0..n {
        let (o0, o1) = (p_op[i], p_op[n + i]);
        assert!((op[i] - (o0 + (1.0 - o0) * o1)).abs() < 1e-5);
        assert!((depth[i] - (p_depth[i] + (1.0 - o0) * p_depth[n + i])).abs() < 1e-5);
        for k in 0..3 {
            let pre0 = p_rgb[3 * i + k] - (1.0 - o0) * bg[k] as f64;
            let pre1 = p_rgb[3 * (n + i) + k] - (1.0 - o1) * bg[k] as f64;
            let expect = pre0 + (1.0 - o0) * pre1 + (1.0 - op[i]) * bg[k] as f64;
            assert!(
                (rgb[3 * i + k] - expect).abs() < 1e-5,
                "ray {i}: {} vs {expect}",
                rgb[3 * i + k]
            );
        }
    }
}

/// A moving part rendered through the tensor inverse ray transform equals
/// the same part rendered static with the rays moved by `art_core`'s `f64`
/// `ray_in_part`, for both joint kinds.
#[test]
fn moving_part_equals_static_part_under_f64_moved_rays() {
    let dev = Device::flex();
    let decoder = HostDecoder::new(small_config(), 4).build(&dev);
    let eye = Vec3::new(0.6, -2.0, 0.9);
    let world_rays = camera_rays(eye, Vec3::new(0.05, 0.0, 0.0), 12, 10);
    let axis = Vec3::new(0.3, -0.2, 0.9).normalize();
    let pivot = Vec3::new(0.25, 0.1, -0.1);
    let s = 0.15;
    for kind in [JointKind::Revolute, JointKind::Prismatic] {
        let mut host = three_parts(7, 4, 8);
        // one part only: part 2 of the scene, with our joint
        host.planes =
            HostTensor::new(host.planes.data[2 * 6 * 4 * 64..].to_vec(), &[1, 6, 4, 8, 8]);
        host.center = HostTensor::new(vec![0.1, 0.05, 0.0], &[1, 3]);
        host.size = HostTensor::new(vec![0.6, 0.5, 0.7], &[1, 3]);
        host.axis = HostTensor::new(axis.iter().copied().collect(), &[1, 3]);
        host.pivot = HostTensor::new(pivot.iter().copied().collect(), &[1, 3]);
        host.dynamics = HostTensor::new(vec![s], &[1]);
        host.kinds = vec![Some(kind)];
        let moving = host.build(&dev, false);
        let mut rest = host.clone();
        rest.kinds = vec![None];
        let rest = rest.build(&dev, false);
        let joint = Joint { kind, axis: UnitVec3::new_normalize(axis), pivot, limits: [0.0, 1.0] };
        let value = physical_from_normalised(kind, s, 1.0);
        let moved: Vec<Ray> = world_rays.iter().map(|r| ray_in_part(r, &joint, value)).collect();
        let options =
            RenderOptions { samples_per_part: 48, beta: 0.01, ..RenderOptions::default() };
        let a = render(&decoder, &moving, &rays(&world_rays, &dev), &options).expect("render");
        let b = render(&decoder, &rest, &rays(&moved, &dev), &options).expect("render");
        let op = to_vec(a.composite.opacity.clone());
        assert!(
            op.iter().any(|&o| o > 0.5) && op.iter().any(|&o| o < 0.5),
            "{kind:?}: a visible edge"
        );
        assert!(max_abs_diff(&op, &to_vec(b.composite.opacity)) < 1e-4, "{kind:?} opacity");
        assert!(
            max_abs_diff(&to_vec(a.composite.rgb), &to_vec(b.composite.rgb)) < 1e-4,
            "{kind:?} rgb"
        );
        assert!(
            max_abs_diff(&to_vec(a.composite.depth), &to_vec(b.composite.depth)) < 1e-4,
            "{kind:?} depth"
        );
        // and the part really moved: the static render of the world rays differs
        let c = render(&decoder, &rest, &rays(&world_rays, &dev), &options).expect("render");
        assert!(
            max_abs_diff(&op, &to_vec(c.composite.opacity)) > 0.1,
            "{kind:?} should move the part"
        );
    }
}

/// Composite and per-part losses reach every input: planes, all MLP weights,
/// box centre and size, axis, pivot and dynamics of the moving parts.
#[test]
fn gradients_reach_every_input() {
    let dev = Device::flex().autodiff();
    let decoder = HostDecoder::new(small_config(), 3).build(&dev);
    let host = three_parts(11, 4, 8);
    let parts = host.build(&dev, true);
    let r = camera_rays(Vec3::new(0.8, -2.2, 1.0), Vec3::zeros(), 10, 10);
    let options = RenderOptions {
        samples_per_part: 16,
        beta: 0.05,
        sampling: Sampling::Stratified { seed: 9 },
        ..RenderOptions::default()
    };
    let out = render(&decoder, &parts, &rays(&r, &dev), &options).expect("render");
    let loss = out.composite.rgb.sum() + out.composite.depth.sum() + out.parts.opacity.sum() * 0.5;
    let grads = loss.backward();
    let nonzero = |name: &str, g: Option<Tensor<2>>, rows: &[usize]| {
        let g = g.unwrap_or_else(|| panic!("no gradient for {name}"));
        let [_, w] = g.dims();
        let v = to_vec(g);
        for &row in rows {
            let norm: f64 = v[row * w..(row + 1) * w].iter().map(|x| x * x).sum();
            assert!(norm > 0.0 && norm.is_finite(), "{name} row {row}: {norm}");
        }
    };
    nonzero("center", parts.center.grad(&grads), &[0, 1, 2]);
    nonzero("size", parts.size.grad(&grads), &[0, 1, 2]);
    nonzero("axis", parts.axis.grad(&grads), &[1, 2]);
    nonzero("pivot", parts.pivot.grad(&grads), &[2]);
    let planes = parts.planes.grad(&grads).expect("planes grad");
    let dynamics = to_vec(parts.dynamics.grad(&grads).expect("dynamics grad"));
    assert!(dynamics[1] != 0.0 && dynamics[2] != 0.0 && dynamics[0] == 0.0, "{dynamics:?}");
    assert!(to_vec(planes.abs().sum()).iter().all(|&v| v > 0.0));
    for (name, l) in [
        ("sdf_hidden", &decoder.sdf_hidden),
        ("sdf_out", &decoder.sdf_out),
        ("rgb_hidden", &decoder.rgb_hidden),
        ("rgb_out", &decoder.rgb_out),
    ] {
        let g = l.weight.val().grad(&grads).unwrap_or_else(|| panic!("{name}"));
        assert!(to_vec(g.abs().sum())[0] > 0.0, "{name}");
    }
}

/// A real (small) `ArtModel` output renders through [`Parts::from_model_output`]
/// and the loss's gradient reaches the model's parameters.
#[test]
fn model_output_renders_and_backpropagates_into_the_model() {
    use art_core::camera::Intrinsics;
    use art_model::{ArtModel, ModelConfig, View};
    let dev = Device::flex().autodiff();
    let cfg = ModelConfig {
        blocks: 2,
        dim: 32,
        heads: 2,
        plane_grid: 2,
        plane_upsample: 4,
        plane_channels: 4,
        image_size: 16,
        ..ModelConfig::tiny()
    };
    dev.seed(0);
    let model = ArtModel::new(&cfg, &dev).expect("model");
    let views: Vec<View> = (0..cfg.states)
        .map(|t| View {
            rgb: vec![0.5; 3 * 16 * 16],
            camera: art_core::camera::Camera::look_at(
                Intrinsics::from_fov(16, 16, 0.7),
                Vec3::new(0.0, -3.0, 1.0),
                Vec3::zeros(),
            ),
            state: t,
        })
        .collect();
    let out = model.forward(&views, 3).expect("forward");
    let mut kinds = art_render::kinds_from_logits(out.articulation.motion_logits.clone());
    assert_eq!(kinds[0], None);
    kinds[1] = Some(JointKind::Prismatic);
    kinds[2] = Some(JointKind::Revolute);
    let parts = Parts::from_model_output(&out, 1, kinds).expect("parts");
    assert!(Parts::from_model_output(&out, 2, vec![None; 3]).is_err());
    let decoder = FieldConfig::from_model(&cfg).init(&dev);
    let r = camera_rays(Vec3::new(0.5, -2.5, 1.0), Vec3::zeros(), 6, 6);
    let options = RenderOptions { samples_per_part: 8, ..RenderOptions::default() };
    let render = render(&decoder, &parts, &rays(&r, &dev), &options).expect("render");
    let loss = render.composite.rgb.sum() + render.parts.opacity.sum();
    let grads = loss.backward();
    let g = model.slots.val().grad(&grads).expect("slot gradient");
    assert!(to_vec(g.abs().sum())[0] > 0.0);
    let g = model.articulation_head.fc2.weight.val().grad(&grads).expect("head gradient");
    assert!(to_vec(g.abs().sum())[0] > 0.0);
}

/// Mismatched inputs are errors, not panics.
#[test]
fn mismatched_inputs_are_rejected() {
    let dev = Device::flex();
    let decoder = HostDecoder::new(small_config(), 1).build(&dev);
    let mut parts = three_parts(1, 4, 8).build(&dev, false);
    let r = rays(&camera_rays(Vec3::new(0.0, -2.0, 0.5), Vec3::zeros(), 2, 2), &dev);
    assert!(render(&decoder, &parts, &r, &RenderOptions::default()).is_ok());
    parts.kinds.pop();
    assert!(render(&decoder, &parts, &r, &RenderOptions::default()).is_err());
    let parts = three_parts(1, 5, 8).build(&dev, false);
    assert!(render(&decoder, &parts, &r, &RenderOptions::default()).is_err());
}

/// Evaluating the field only where rays meet the boxes changes nothing:
/// same renders and same gradients as evaluating every ray–part pair.
#[test]
fn skipping_missed_rays_changes_nothing() {
    let dev = Device::flex().autodiff();
    let host_decoder = HostDecoder::new(small_config(), 6);
    let host = three_parts(12, 4, 8);
    let r = camera_rays(Vec3::new(0.5, -1.3, 0.6), Vec3::zeros(), 9, 7);
    let run = |skip: bool| {
        let decoder = host_decoder.build(&dev);
        let parts = host.build(&dev, true);
        let options = RenderOptions {
            samples_per_part: 12,
            beta: 0.03,
            sampling: Sampling::Stratified { seed: 2 },
            skip_missed: skip,
            ..RenderOptions::default()
        };
        let out = render(&decoder, &parts, &rays(&r, &dev), &options).expect("render");
        let hit = to_vec(out.samples.hit.clone());
        let values = [
            to_vec(out.composite.rgb.clone()),
            to_vec(out.composite.depth.clone()),
            to_vec(out.parts.opacity.clone()),
            to_vec(out.parts.rgb.clone()),
        ];
        let loss = out.composite.rgb.sum()
            + out.composite.depth.sum() * 0.3
            + out.parts.opacity.sum() * 0.5;
        let grads = loss.backward();
        let g = [
            to_vec(parts.planes.grad(&grads).expect("planes")),
            to_vec(parts.center.grad(&grads).expect("center")),
            to_vec(parts.size.grad(&grads).expect("size")),
            to_vec(parts.axis.grad(&grads).expect("axis")),
            to_vec(parts.dynamics.grad(&grads).expect("dynamics")),
            to_vec(decoder.sdf_hidden.weight.val().grad(&grads).expect("mlp")),
        ];
        (hit, values, g)
    };
    let (hit, a, ga) = run(true);
    let (_, b, gb) = run(false);
    let frac = hit.iter().sum::<f64>() / hit.len() as f64;
    assert!(frac > 0.1 && frac < 0.9, "a mix of hits and misses: {frac}");
    for (x, y) in a.iter().zip(&b).chain(ga.iter().zip(&gb)) {
        assert!(max_abs_diff(x, y) < 1e-5, "{}", max_abs_diff(x, y));
    }
}

/// Every plane sampler gives the same renders and gradients.
#[test]
fn plane_samplers_agree() {
    let dev = Device::flex().autodiff();
    let host_decoder = HostDecoder::new(small_config(), 8);
    let host = three_parts(13, 4, 8);
    let r = camera_rays(Vec3::new(0.5, -1.3, 0.6), Vec3::zeros(), 8, 6);
    let run = |sampler: PlaneSampler| {
        let decoder = host_decoder.build(&dev);
        let parts = host.build(&dev, true);
        let options = RenderOptions {
            samples_per_part: 12,
            beta: 0.03,
            plane_sampler: sampler,
            ..RenderOptions::default()
        };
        let out = render(&decoder, &parts, &rays(&r, &dev), &options).expect("render");
        let values = [to_vec(out.composite.rgb.clone()), to_vec(out.parts.opacity.clone())];
        let grads = (out.composite.rgb.sum() + out.parts.depth.sum()).backward();
        let g = [
            to_vec(parts.planes.grad(&grads).expect("planes")),
            to_vec(parts.size.grad(&grads).expect("size")),
        ];
        (values, g)
    };
    let (a, ga) = run(PlaneSampler::Gather);
    let mut others = vec![PlaneSampler::GridSample];
    if cfg!(feature = "fused") {
        others.push(PlaneSampler::Fused);
    } else {
        let decoder = host_decoder.build(&dev);
        let options =
            RenderOptions { plane_sampler: PlaneSampler::Fused, ..RenderOptions::default() };
        assert!(render(&decoder, &host.build(&dev, false), &rays(&r, &dev), &options).is_err());
    }
    for sampler in others {
        let (b, gb) = run(sampler);
        for (x, y) in a.iter().zip(&b).chain(ga.iter().zip(&gb)) {
            assert!(max_abs_diff(x, y) < 1e-4, "{sampler:?}: {}", max_abs_diff(x, y));
        }
    }
}
