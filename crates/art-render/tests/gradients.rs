//! Finite-difference gradient checks of the whole renderer and the exactness
//! of the tensor inverse ray transform, in `f64`: this test binary
//! configures the `flex` device's default float type to `F64` before any
//! tensor exists (device settings are per process, so the other test
//! binaries stay in `f32`).

mod common;

use art_core::kinematics::{physical_from_normalised, ray_in_part};
use art_core::{Joint, JointKind, Ray, UnitVec3, Vec3};
use art_render::kinematics::rays_in_parts;
use art_render::{render, FieldConfig, PlaneSampler, Prior, RenderOptions, Sampling};
use burn::tensor::{Device, FloatDType, Tensor};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

fn device() -> Device {
    static INIT: OnceLock<()> = OnceLock::new();
    INIT.get_or_init(|| {
        let mut d = Device::flex();
        d.configure(FloatDType::F64).expect("flex supports f64");
    });
    Device::flex()
}

/// A scene and fixed random weights of a scalar loss over every output.
#[derive(Debug, Clone)]
struct Case {
    parts: HostParts,
    decoder: HostDecoder,
    rays: Vec<Ray>,
    options: RenderOptions,
    weights: Vec<HostTensor>,
    /// Fixed sample positions (importance-sampled once), or the strata.
    positions: Option<art_render::importance::SegmentPositions>,
}

impl Case {
    fn new(seed: u64) -> Self {
        // The sphere prior: smooth everywhere but the centre, so central
        // differences stay on one side of every kink.
        let config = FieldConfig {
            plane_channels: 4,
            hidden: 16,
            prior: Prior::Sphere,
            ..FieldConfig::default()
        };
        let parts = three_parts(seed, 4, 8);
        let rays = camera_rays(Vec3::new(0.9, -2.0, 1.1), Vec3::new(0.0, 0.0, 0.0), 6, 6);
        let n = rays.len();
        let p = parts.kinds.len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        let weights = [vec![n, 3], vec![n], vec![n], vec![p, n, 3], vec![p, n], vec![p, n]]
            .iter()
            .map(|s| HostTensor::random(&mut rng, s, -1.0, 1.0))
            .collect();
        Case {
            parts,
            decoder: HostDecoder::new(config, seed),
            rays,
            options: RenderOptions {
                samples_per_part: 16,
                beta: 0.05,
                sampling: Sampling::Stratified { seed: 17 },
                ..RenderOptions::default()
            },
            weights,
            positions: None,
        }
    }

    /// The same case rendered at importance-sampled positions, drawn once
    /// from the unperturbed scene and then held fixed.
    fn with_importance_samples(mut self, extra: usize) -> Self {
        let dev = device();
        let options = RenderOptions { importance_samples: extra, ..self.options.clone() };
        let positions = art_render::render::importance_pass(
            &self.decoder.build(&dev),
            &self.parts.build(&dev, false),
            &rays(&self.rays, &dev),
            &options,
        );
        assert_eq!(positions.count, self.options.samples_per_part + extra);
        self.positions = Some(positions);
        self
    }

    /// `L = Σ w ⊙ (composite rgb, opacity, depth, per-part rgb, opacity, depth)`.
    fn loss(
        &self,
        device: &Device,
        require_grad: bool,
    ) -> (Tensor<1>, art_render::Parts, art_render::FieldDecoder) {
        let parts = self.parts.build(device, require_grad);
        let decoder = self.decoder.build(device);
        let rays = rays(&self.rays, device);
        let out = match &self.positions {
            None => render(&decoder, &parts, &rays, &self.options),
            Some(p) => art_render::render_at(&decoder, &parts, &rays, &self.options, p),
        }
        .expect("render");
        let w = &self.weights;
        let loss = (out.composite.rgb * w[0].tensor::<2>(device)).sum()
            + (out.composite.opacity * w[1].tensor::<1>(device)).sum()
            + (out.composite.depth * w[2].tensor::<1>(device)).sum()
            + (out.parts.rgb * w[3].tensor::<3>(device)).sum()
            + (out.parts.opacity * w[4].tensor::<2>(device)).sum()
            + (out.parts.depth * w[5].tensor::<2>(device)).sum();
        (loss, parts, decoder)
    }

    fn value(&self) -> f64 {
        to_vec(self.loss(&device(), false).0)[0]
    }
}

#[derive(Debug, Clone, Copy)]
enum Which {
    Planes,
    Center,
    Size,
    Axis,
    Pivot,
    Dynamics,
    /// Decoder tensor `k` (weight, bias of sdf_hidden, sdf_out, rgb_hidden, rgb_out).
    Decoder(usize),
}

fn host_mut(case: &mut Case, which: Which) -> &mut HostTensor {
    match which {
        Which::Planes => &mut case.parts.planes,
        Which::Center => &mut case.parts.center,
        Which::Size => &mut case.parts.size,
        Which::Axis => &mut case.parts.axis,
        Which::Pivot => &mut case.parts.pivot,
        Which::Dynamics => &mut case.parts.dynamics,
        Which::Decoder(k) => &mut case.decoder.tensors[k],
    }
}

/// Analytic gradient of every checked tensor from one backward pass.
fn analytic(case: &Case) -> Vec<(Which, Vec<f64>)> {
    let ad = device().autodiff();
    let (loss, parts, decoder) = case.loss(&ad, true);
    let grads = loss.backward();
    let g2 = |t: &Tensor<2>| to_vec(t.grad(&grads).expect("grad"));
    let layers = [&decoder.sdf_hidden, &decoder.sdf_out, &decoder.rgb_hidden, &decoder.rgb_out];
    let mut out = vec![
        (Which::Planes, to_vec(parts.planes.grad(&grads).expect("planes grad"))),
        (Which::Center, g2(&parts.center)),
        (Which::Size, g2(&parts.size)),
        (Which::Axis, g2(&parts.axis)),
        (Which::Pivot, g2(&parts.pivot)),
        (Which::Dynamics, to_vec(parts.dynamics.grad(&grads).expect("dynamics grad"))),
    ];
    for (k, l) in layers.iter().enumerate() {
        out.push((
            Which::Decoder(2 * k),
            to_vec(l.weight.val().grad(&grads).expect("weight grad")),
        ));
        let b = l.bias.as_ref().expect("bias").val();
        out.push((Which::Decoder(2 * k + 1), to_vec(b.grad(&grads).expect("bias grad"))));
    }
    out
}

/// Central difference of the loss w.r.t. entry `i` of `which`.
fn central_difference(case: &Case, which: Which, i: usize, h: f64) -> f64 {
    let mut plus = case.clone();
    host_mut(&mut plus, which).data[i] += h;
    let mut minus = case.clone();
    host_mut(&mut minus, which).data[i] -= h;
    (plus.value() - minus.value()) / (2.0 * h)
}

/// Every entry of the small tensors; the largest and some random non-zero
/// entries of the large ones.
fn indices(grad: &[f64], rng: &mut ChaCha8Rng) -> Vec<usize> {
    if grad.len() <= 16 {
        return (0..grad.len()).collect();
    }
    let mut order: Vec<usize> = (0..grad.len()).collect();
    order.sort_by(|&a, &b| grad[b].abs().total_cmp(&grad[a].abs()));
    let mut pick: Vec<usize> = order[..6].to_vec();
    let nonzero: Vec<usize> = order.iter().copied().filter(|&i| grad[i] != 0.0).collect();
    for _ in 0..6 {
        pick.push(nonzero[rng.random_range(0..nonzero.len())]);
    }
    pick
}

/// Central differences (step 1e-5, `f64`) against one backward pass, for
/// every input tensor, through the given plane sampler.
fn check_finite_differences(sampler: PlaneSampler) {
    check_case(Case::new(21), sampler);
}

fn check_case(mut case: Case, sampler: PlaneSampler) {
    let _ = device();
    case.options.plane_sampler = sampler;
    let h = 1e-5;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut worst = 0.0f64;
    for (which, grad) in analytic(&case) {
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(scale > 0.0, "{which:?}: all-zero gradient");
        let mut worst_here = 0.0f64;
        for i in indices(&grad, &mut rng) {
            let fd = central_difference(&case, which, i, h);
            // relative error, with a floor of 1e-4 of the tensor's largest gradient:
            // below it the central difference's round-off (~ε·L/h) dominates
            let err = (grad[i] - fd).abs() / grad[i].abs().max(fd.abs()).max(1e-4 * scale);
            if err > worst_here {
                worst_here = err;
                if std::env::var("FD_VERBOSE").is_ok() {
                    println!("  {which:?}[{i}]: autodiff {:e}, fd {fd:e}", grad[i]);
                }
            }
            assert!(
                err < 1e-3,
                "{which:?}[{i}]: autodiff {} vs central difference {fd} (rel {err:.2e})",
                grad[i]
            );
        }
        println!("{which:?}: max relative error {worst_here:.2e} (|grad| up to {scale:.3})");
        worst = worst.max(worst_here);
    }
    println!("{sampler:?}: worst relative error {worst:.2e}");
}

#[test]
fn finite_differences_match_autodiff_for_every_input() {
    check_finite_differences(PlaneSampler::Gather);
}

/// The render at importance-sampled positions (held fixed: they are
/// constants of the backward) is differentiated exactly as the strata are.
#[test]
fn finite_differences_match_autodiff_at_importance_samples() {
    check_case(Case::new(21).with_importance_samples(12), PlaneSampler::Gather);
}

#[test]
fn finite_differences_match_autodiff_grid_sample_reference() {
    check_finite_differences(PlaneSampler::GridSample);
}

#[cfg(feature = "fused")]
#[test]
fn finite_differences_match_autodiff_fused() {
    check_finite_differences(PlaneSampler::Fused);
}

/// The base (static) part's joint does not matter; moving parts' do.
#[test]
fn static_parts_have_no_joint_gradient() {
    let _ = device();
    let case = Case::new(3);
    let grads = analytic(&case);
    let get =
        |w: &str| grads.iter().find(|(k, _)| format!("{k:?}") == w).expect("tensor").1.clone();
    let (axis, pivot, dynamics) = (get("Axis"), get("Pivot"), get("Dynamics"));
    assert!(axis[..3].iter().chain(&pivot[..3]).all(|&g| g == 0.0));
    assert_eq!(dynamics[0], 0.0);
    // prismatic part: no pivot gradient; revolute: all of them
    assert!(pivot[3..6].iter().all(|&g| g == 0.0));
    assert!(pivot[6..9].iter().any(|&g| g != 0.0) && axis[3..9].iter().any(|&g| g != 0.0));
    assert!(dynamics[1] != 0.0 && dynamics[2] != 0.0);
}

/// The tensor inverse ray transform equals `art_core::kinematics::ray_in_part`.
#[test]
fn tensor_ray_transform_equals_core_kinematics() {
    let dev = device();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let kinds = [
        None,
        Some(JointKind::Prismatic),
        Some(JointKind::Revolute),
        Some(JointKind::Revolute),
        Some(JointKind::Prismatic),
    ];
    let p = kinds.len();
    let n = 40;
    let radius = 0.8;
    let mut v3 = |lo: f64, hi: f64| {
        Vec3::new(rng.random_range(lo..hi), rng.random_range(lo..hi), rng.random_range(lo..hi))
    };
    let joints: Vec<(Vec3, Vec3, f64)> =
        (0..p).map(|_| (v3(-1.0, 1.0).normalize(), v3(-0.5, 0.5), 0.0)).collect();
    let s: Vec<f64> = (0..p).map(|k| -0.9 + 0.4 * k as f64).collect();
    let world: Vec<Ray> =
        (0..n).map(|_| Ray::new(v3(-3.0, 3.0), v3(-1.0, 1.0).normalize())).collect();
    let flat = |v: &[Vec3]| v.iter().flat_map(|x| x.iter().copied()).collect::<Vec<f64>>();
    let origins: Tensor<2> =
        HostTensor::new(flat(&world.iter().map(|r| r.origin).collect::<Vec<_>>()), &[n, 3])
            .tensor(&dev);
    let dirs: Tensor<2> =
        HostTensor::new(flat(&world.iter().map(|r| r.direction).collect::<Vec<_>>()), &[n, 3])
            .tensor(&dev);
    let axis: Tensor<2> =
        HostTensor::new(flat(&joints.iter().map(|j| j.0).collect::<Vec<_>>()), &[p, 3])
            .tensor(&dev);
    let pivot: Tensor<2> =
        HostTensor::new(flat(&joints.iter().map(|j| j.1).collect::<Vec<_>>()), &[p, 3])
            .tensor(&dev);
    let dynamics: Tensor<1> = HostTensor::new(s.clone(), &[p]).tensor(&dev);
    let (o_hat, v_hat) = rays_in_parts(origins, dirs, axis, pivot, dynamics, &kinds, radius);
    let (o_hat, v_hat) = (to_vec(o_hat), to_vec(v_hat));
    let mut worst = 0.0f64;
    for (k, kind) in kinds.iter().enumerate() {
        for (i, ray) in world.iter().enumerate() {
            let expect = match kind {
                None => *ray,
                Some(kind) => {
                    let joint = Joint {
                        kind: *kind,
                        axis: UnitVec3::new_normalize(joints[k].0),
                        pivot: joints[k].1,
                        limits: [0.0, 1.0],
                    };
                    ray_in_part(ray, &joint, physical_from_normalised(*kind, s[k], radius))
                }
            };
            for c in 0..3 {
                let at = 3 * (k * n + i) + c;
                worst = worst
                    .max((o_hat[at] - expect.origin[c]).abs())
                    .max((v_hat[at] - expect.direction[c]).abs());
            }
        }
    }
    assert!(worst < 1e-12, "max difference {worst:e}");
}

/// The gradient-free pass of importance sampling leaves the graph alone:
/// `render` with importance samples gives the decoder and the parts the
/// same gradients as `render_at` at the same positions, drawn with another
/// copy of the decoder that the differentiated render never sees.
#[test]
fn importance_pass_leaves_the_gradients_alone() {
    let _ = device();
    let case = Case::new(21);
    let options = RenderOptions { importance_samples: 12, ..case.options.clone() };
    let ad = device().autodiff();
    let grads = |separate_pass: bool| {
        let parts = case.parts.build(&ad, true);
        let decoder = case.decoder.build(&ad);
        let rays = rays(&case.rays, &ad);
        let out = if separate_pass {
            let positions = art_render::render::importance_pass(
                &case.decoder.build(&ad),
                &case.parts.build(&ad, false),
                &rays,
                &options,
            );
            art_render::render_at(&decoder, &parts, &rays, &options, &positions)
        } else {
            render(&decoder, &parts, &rays, &options)
        }
        .expect("render");
        let g = (out.composite.rgb.sum() + out.parts.opacity.sum()).backward();
        let weight = decoder.sdf_hidden.weight.val().grad(&g).expect("decoder gradient");
        (to_vec(weight), to_vec(parts.planes.grad(&g).expect("plane gradient")))
    };
    let (a, b) = (grads(false), grads(true));
    assert!(a.0.iter().any(|&x| x != 0.0), "the decoder gets no gradient");
    assert_eq!(a, b);
}
