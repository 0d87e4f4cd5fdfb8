//! Tests of the refinement: a synthetic capture it must fit, and the
//! command-line settings.

use super::*;
use art_core::camera::{Camera, Intrinsics};
use art_core::Vec3;
use art_model::Articulation;
use art_render::FieldConfig;
use burn::tensor::Distribution;

const SIDE: usize = 16;

/// A small field decoder on the sphere prior: random planes on it make
/// shapes that noise on the planes changes (on the box prior, truth and
/// start are both nearly the box). Its weights are drawn now
/// ([`art_model::materialise`]: call it inside [`crate::seeded`]).
fn sphere_decoder(device: &Device) -> FieldDecoder {
    let decoder = FieldConfig {
        plane_channels: 4,
        hidden: 16,
        prior: art_render::Prior::Sphere,
        ..Default::default()
    }
    .init(device);
    art_model::materialise(&decoder);
    decoder
}

/// `v` as a tensor of rows of `cols` values.
fn rows(v: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let n = v.len() / cols;
    Tensor::<2>::from_data(TensorData::new(v, [n, cols]), device)
}

/// One static part (the base) in a box at the origin with `planes`.
fn output(planes: Tensor<5>, device: &Device) -> ModelOutput {
    let t2 = |v: Vec<f32>, cols: usize| rows(v, cols, device);
    ModelOutput {
        planes,
        articulation: Articulation {
            center: t2(vec![0.0; 3], 3),
            size: t2(vec![0.8; 3], 3),
            motion_logits: t2(vec![0.0, 1.0], 2),
            axis: t2(vec![0.0, 0.0, 1.0], 3),
            pivot: t2(vec![0.0; 3], 3),
            dynamics: t2(vec![0.0], 1),
            existence: Tensor::zeros([1], device),
            limit: None,
        },
    }
}

/// The composite render of `out` from four cameras around it, as
/// prepared views (image on white, opacity as the mask).
fn capture(decoder: &FieldDecoder, out: &ModelOutput, device: &Device) -> Vec<PreparedView> {
    let options = RenderOptions { samples_per_part: 32, beta: 0.02, ..Default::default() };
    let kinds = kinds_from_logits(out.articulation.motion_logits.clone());
    (0..4)
        .map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_2 + 0.3;
            let eye = Vec3::new(2.5 * a.cos(), 2.5 * a.sin(), 1.0);
            let camera = Camera::look_at(Intrinsics::from_fov(16, 16, 0.7), eye, Vec3::zeros());
            let view = PreparedView {
                rgb: vec![0.0; 3 * SIDE * SIDE],
                mask: vec![0.0; SIDE * SIDE],
                camera,
                crop: (0.0, 0.0, SIDE as f64),
            };
            let picks: Vec<(usize, usize)> = (0..SIDE * SIDE).map(|i| (0, i)).collect();
            let target = [RefineView { view: &view, state: 0 }];
            let parts = output_parts(out, &kinds, 0);
            let r = render(decoder, &parts, &rays_of(&target, &picks, device), &options)
                .expect("render");
            let rgb: Vec<f32> = r.composite.rgb.into_data().iter::<f32>().collect();
            let mask: Vec<f32> = r.composite.opacity.into_data().iter::<f32>().collect();
            let n = SIDE * SIDE;
            let rgb = (0..3).flat_map(|c| (0..n).map(move |i| (c, i))).map(|(c, i)| rgb[3 * i + c]);
            PreparedView { rgb: rgb.collect(), mask, ..view }
        })
        .collect()
}

/// From a start whose planes are those of the truth plus noise, the
/// refinement brings the render closer to the capture (the data term on
/// the fixed rays falls by half); with no steps it keeps the start.
#[test]
fn refining_fits_the_capture_and_keeps_what_it_cannot_improve() {
    let device = Device::flex();
    let (decoder, truth, noise) = crate::seeded(&device, 3, || {
        let planes =
            || Tensor::<5>::random([1, 6, 4, 8, 8], Distribution::Normal(0.0, 0.5), &device);
        let (truth, noise) = (planes(), planes());
        (sphere_decoder(&device), truth, noise)
    });
    let start = output(truth.clone() + noise, &device);
    let prepared = capture(&decoder, &output(truth, &device), &device);
    let views: Vec<RefineView> =
        prepared.iter().map(|view| RefineView { view, state: 0 }).collect();
    let opts = RefineOptions {
        steps: 40,
        rays: 256,
        planes_lr: 0.05,
        articulation_lr: 0.0,
        values_lr: 0.0,
        decoder_lr: None,
        samples_per_part: 32,
        importance_samples: 0,
        eikonal_weight: 0.0,
        eval_stride: 1,
        ..Default::default()
    };
    let steps = std::cell::Cell::new(0);
    let (refined, tuned, report) =
        refine(&decoder, &start, &views, &opts, &|done, _| steps.set(done)).expect("refine");
    assert_eq!(steps.get(), 40);
    assert_eq!(report.losses.len(), 40);
    assert!(tuned.is_none());
    assert!(report.kept, "{report:?}");
    assert!(report.end_loss < 0.5 * report.start_loss, "{report:?}");
    assert!(report.end_psnr > report.start_psnr);
    let moved: f32 = (refined.planes - start.planes.clone()).abs().sum().into_scalar();
    assert!(moved > 0.0);

    let none = RefineOptions { steps: 0, ..opts };
    let (same, _, report) = refine(&decoder, &start, &views, &none, &|_, _| {}).expect("refine");
    assert!(!report.kept && report.end_loss == report.start_loss, "{report:?}");
    let moved: f32 = (same.planes - start.planes).abs().sum().into_scalar();
    assert_eq!(moved, 0.0);
}

/// The rays' map into the corrected frame is the inverse of the
/// correction's similarity: origins as points, directions turned.
#[test]
fn rays_in_the_corrected_frame_follow_the_correction_s_inverse() {
    let device = Device::flex();
    let c = FrameCorrection { yaw: 0.3, scale: 1.2 };
    let ray = art_core::Ray::new(Vec3::new(0.4, -2.0, 0.7), Vec3::new(-0.1, 0.9, -0.3));
    let rays = Rays::from_core(&[ray], &device);
    let moved = rays_in_fixed_frame(rays, &c, &device);
    let values = |t: Tensor<2>| t.into_data().iter::<f32>().map(f64::from).collect::<Vec<_>>();
    let inverse = c.similarity().inverse();
    let origin = inverse.apply_point(&ray.origin);
    let direction = inverse.apply_direction(&ray.direction.normalize());
    for (got, want) in values(moved.origins).iter().zip(origin.iter()) {
        assert!((got - want).abs() < 1e-5, "origin {got} vs {want}");
    }
    for (got, want) in values(moved.directions).iter().zip(direction.iter()) {
        assert!((got - want).abs() < 1e-5, "direction {got} vs {want}");
    }
}

/// A capture whose frame is turned by 4.6° about up and scaled by 1.05
/// against the prediction's (the prediction itself exact): fitting the
/// frame alone finds the turn and the scale.
#[test]
fn refining_the_frame_finds_how_the_capture_is_turned_and_scaled() {
    let device = Device::flex();
    let (decoder, truth) = crate::seeded(&device, 5, || {
        let planes = Tensor::<5>::random([1, 6, 4, 8, 8], Distribution::Normal(0.0, 0.5), &device);
        (sphere_decoder(&device), planes)
    });
    let start = output(truth, &device);
    let turned = FrameCorrection { yaw: 0.08, scale: 1.05 };
    let network_from_object = turned.similarity();
    let prepared: Vec<PreparedView> = capture(&decoder, &start, &device)
        .into_iter()
        .map(|v| {
            let world_from_camera = network_from_object.apply_isometry(&v.camera.world_from_camera);
            PreparedView { camera: Camera { world_from_camera, ..v.camera }, ..v }
        })
        .collect();
    let views: Vec<RefineView> =
        prepared.iter().map(|view| RefineView { view, state: 0 }).collect();
    let opts = RefineOptions {
        steps: 60,
        rays: 256,
        planes_lr: 0.0,
        articulation_lr: 0.0,
        values_lr: 0.0,
        decoder_lr: None,
        importance_samples: 0,
        eval_stride: 1,
        frame_lr: 0.01,
        ..Default::default()
    };
    let (_, _, report) = refine(&decoder, &start, &views, &opts, &|_, _| {}).expect("refine");
    assert!(report.kept, "{report:?}");
    let found = report.frame_correction.expect("a frame correction");
    assert!((found.yaw - turned.yaw).abs() < 0.02, "{found:?}");
    assert!((found.scale - turned.scale).abs() < 0.015, "{found:?}");
}

#[test]
fn settings_are_read_from_the_command_line() {
    let o = RefineOptions::from_args("default", &[]).expect("default");
    assert_eq!(o, RefineOptions::default());
    let o = RefineOptions::from_args("7", &["planes_lr=0.5".into(), "decoder_lr=null".into()])
        .expect("set");
    assert_eq!((o.steps, o.planes_lr, o.decoder_lr), (7, 0.5, None));
    for (steps, set, says) in [
        ("x", vec![], "expected a number of steps"),
        ("5", vec!["nope=1".to_string()], "no such setting"),
        ("5", vec!["planes_lr".to_string()], "expected KEY=VALUE"),
        ("5", vec!["rays=many".to_string()], "--refine-set"),
    ] {
        let e = RefineOptions::from_args(steps, &set).expect_err(says).to_string();
        assert!(e.contains(says), "{e}");
    }
}

/// The schedule is the shared warm-up + cosine, with the values the
/// refinement was measured with (its former closed form), bit for bit.
#[test]
fn the_schedule_keeps_its_values() {
    for steps in [1usize, 7, 50, 75, 200] {
        let warmup = (steps / 10).max(1);
        for step in 0..steps + 3 {
            let old = if step < warmup {
                (step + 1) as f64 / warmup as f64
            } else {
                let p = (step - warmup) as f64 / (steps - warmup).max(1) as f64;
                0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * p.min(1.0)).cos())
            };
            assert_eq!(lr_factor(step, steps).to_bits(), old.to_bits(), "{step}/{steps}");
        }
    }
}

/// A base and a drawer beside it that slides along +x, the drawer out by
/// `value` (normalised dynamics: `value · 2r` object units).
fn drawer(planes: Tensor<5>, value: f32, device: &Device) -> ModelOutput {
    let t2 = |v: Vec<f32>, cols: usize| rows(v, cols, device);
    ModelOutput {
        planes,
        articulation: Articulation {
            center: t2(vec![-0.3, 0.0, 0.0, 0.3, 0.0, 0.0], 3),
            size: t2(vec![0.5; 6], 3),
            // part 1: prismatic (column 0)
            motion_logits: t2(vec![0.0, 1.0, 1.0, 0.0], 2),
            axis: t2(vec![0.0, 0.0, 1.0, 1.0, 0.0, 0.0], 3),
            pivot: t2(vec![0.0; 6], 3),
            dynamics: t2(vec![0.0, value], 1),
            existence: Tensor::zeros([2], device),
            limit: None,
        },
    }
}

/// The per-state values take their own learning rate: with it alone, a
/// drawer predicted shut is slid out towards where the capture shows it;
/// without it the values stay as predicted.
#[test]
fn the_joint_values_are_fitted_at_their_own_rate() {
    let device = Device::flex();
    let (decoder, planes) = crate::seeded(&device, 5, || {
        let planes = Tensor::<5>::random([2, 6, 4, 8, 8], Distribution::Normal(0.0, 0.5), &device);
        (sphere_decoder(&device), planes)
    });
    let truth = 0.15f32;
    let prepared = capture(&decoder, &drawer(planes.clone(), truth, &device), &device);
    let views: Vec<RefineView> =
        prepared.iter().map(|view| RefineView { view, state: 0 }).collect();
    let start = drawer(planes, 0.0, &device);
    let opts = RefineOptions {
        steps: 40,
        rays: 256,
        planes_lr: 0.0,
        articulation_lr: 0.0,
        values_lr: 0.02,
        decoder_lr: None,
        importance_samples: 0,
        eval_stride: 1,
        ..Default::default()
    };
    let value = |out: &ModelOutput| -> f32 {
        out.articulation.dynamics.clone().into_data().iter::<f32>().nth(1).expect("part 1")
    };
    let (refined, _, report) = refine(&decoder, &start, &views, &opts, &|_, _| {}).expect("refine");
    assert!(report.kept, "{report:?}");
    let moved = value(&refined);
    assert!((moved - truth).abs() < 0.5 * truth, "slid to {moved}, the capture's {truth}");
    let frozen = RefineOptions { values_lr: 0.0, ..opts };
    let (same, _, _) = refine(&decoder, &start, &views, &frozen, &|_, _| {}).expect("refine");
    assert_eq!(value(&same), 0.0);
}

/// A drawer that the network calls a door, unsure (revolute at 0.55): with
/// the other type tried, the prismatic fit matches the capture and is
/// kept, and the output says prismatic; with the threshold below the
/// network's certainty the type stays revolute and nothing else is tried.
#[test]
fn a_doubtful_motion_type_is_swapped_when_the_other_fits_better() {
    let device = Device::flex();
    let (decoder, planes) = crate::seeded(&device, 7, || {
        let planes = Tensor::<5>::random([2, 6, 4, 8, 8], Distribution::Normal(0.0, 0.5), &device);
        (sphere_decoder(&device), planes)
    });
    // the drawer slides up (+z) by 0.3; turned about z through the origin
    // instead, by the same value read as a turn (54°), it swings sideways
    let lift = |mut out: ModelOutput| {
        out.articulation.axis = rows(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 3, &device);
        out
    };
    let prepared = capture(&decoder, &lift(drawer(planes.clone(), 0.15, &device)), &device);
    let views: Vec<RefineView> =
        prepared.iter().map(|view| RefineView { view, state: 0 }).collect();
    let mut start = lift(drawer(planes, 0.15, &device));
    // part 1: revolute (column 1) at probability 1 / (1 + e^-0.2) ≈ 0.55
    start.articulation.motion_logits = rows(vec![0.0, 1.0, 0.4, 0.6], 2, &device);
    assert!((kind_probabilities(&start)[1] - 0.55).abs() < 0.01);
    let opts = RefineOptions {
        steps: 4,
        rays: 128,
        planes_lr: 0.0,
        articulation_lr: 0.0,
        values_lr: 0.0,
        decoder_lr: None,
        importance_samples: 0,
        eval_stride: 2,
        other_kind_below: 0.6,
        // measured at the capture's β: the prismatic start is the truth
        beta_start: 0.02,
        beta_end: 0.02,
        ..Default::default()
    };
    let kind_of_part_1 =
        |out: &ModelOutput| kinds_from_logits(out.articulation.motion_logits.clone())[1];
    let (refined, _, report) = refine(&decoder, &start, &views, &opts, &|_, _| {}).expect("refine");
    let other = report.other_kind.clone().expect("the other type was tried");
    assert_eq!((other.part, other.kind.as_str(), other.kept), (1, "prismatic", true), "{report:?}");
    assert!(other.end_loss < 0.2 * other.predicted_end_loss, "{report:?}");
    assert_eq!(kind_of_part_1(&refined), Some(JointKind::Prismatic));
    assert!(report.kept && report.end_loss == other.end_loss, "{report:?}");

    let sure = RefineOptions { other_kind_below: 0.5, ..opts };
    let (same, _, report) = refine(&decoder, &start, &views, &sure, &|_, _| {}).expect("refine");
    assert!(report.other_kind.is_none(), "{report:?}");
    assert_eq!(kind_of_part_1(&same), Some(JointKind::Revolute));
}
