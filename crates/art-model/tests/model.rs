//! Shapes per preset, the remaps' ranges, the two cross-attention
//! directions, and checkpoint round trips.

use art_core::camera::{Camera, Intrinsics};
use art_core::Vec3;
use art_model::checkpoint;
use art_model::heads::{
    remap_axis, remap_center, remap_dynamics, remap_pivot, remap_size, PlaneHead,
};
use art_model::{ArtModel, BlockKind, CrossDirection, ModelConfig, Readout, View};
use burn::tensor::{Device, Distribution, Tensor};

fn views(cfg: &ModelConfig, v: usize) -> Vec<View> {
    let s = cfg.image_size;
    (0..cfg.states)
        .flat_map(|t| {
            (0..v).map(move |i| {
                let a = 0.7 * i as f64 - 0.5;
                let cam = Camera::look_at(
                    Intrinsics::from_fov(s as u32, s as u32, 0.7),
                    Vec3::new(3.0 * a.sin(), -3.0 * a.cos(), 1.0),
                    Vec3::zeros(),
                );
                let rgb =
                    (0..3 * s * s).map(|k| ((k * 7 + i * 13 + t * 5) % 17) as f32 / 16.0).collect();
                View { rgb, camera: cam, state: t }
            })
        })
        .collect()
}

fn small_cfg() -> ModelConfig {
    ModelConfig {
        blocks: 4,
        dim: 32,
        heads: 2,
        plane_grid: 2,
        plane_upsample: 2,
        plane_channels: 4,
        image_size: 16,
        ..ModelConfig::tiny()
    }
}

fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    (a - b).abs().max().into_scalar::<f32>()
}

#[test]
fn output_shapes_of_tiny_and_small() {
    let dev = Device::flex();
    for cfg in [ModelConfig::tiny(), ModelConfig::small()] {
        let model = ArtModel::new(&cfg, &dev).expect("model");
        let out = model.forward(&views(&cfg, 2), 3).expect("forward");
        let r = cfg.plane_resolution();
        assert_eq!(out.planes.dims(), [3, 6, cfg.plane_channels, r, r], "{}", cfg.preset);
        assert_eq!(out.articulation.center.dims(), [3, 3]);
        assert_eq!(out.articulation.size.dims(), [3, 3]);
        assert_eq!(out.articulation.motion_logits.dims(), [3, 2]);
        assert_eq!(out.articulation.axis.dims(), [3, 3]);
        assert_eq!(out.articulation.pivot.dims(), [3, 3]);
        assert_eq!(out.articulation.dynamics.dims(), [3, cfg.states]);
        assert_eq!(out.articulation.existence.dims(), [3]);
    }
}

#[test]
fn paper_preset_sizes_and_head_shapes() {
    let cfg = ModelConfig::paper();
    assert_eq!(cfg.tokens_per_slot(), 1729);
    assert_eq!(cfg.plane_resolution(), 192);
    assert_eq!(cfg.patches_per_side(), 16);
    assert_eq!(cfg.articulation_outputs(), 14 + 2 + 1);
    assert_eq!((0..cfg.blocks).filter(|&i| cfg.block_kind(i) == BlockKind::Cross).count(), 24);
    let dev = Device::flex();
    let head = PlaneHead::new(&cfg, &dev);
    let tokens =
        Tensor::<3>::random([1, 3 * 24 * 24, cfg.dim], Distribution::Normal(0.0, 1.0), &dev);
    assert_eq!(head.forward(tokens, &cfg).dims(), [1, 6, 32, 192, 192]);
}

#[test]
fn plane_head_puts_each_token_in_its_cell() {
    // With a head whose output depends on the token alone, a token's values
    // must land in exactly its g×g cell of its pair's two planes.
    let cfg = small_cfg();
    let dev = Device::flex();
    let head = PlaneHead::new(&cfg, &dev);
    let g = cfg.plane_grid;
    let n = 3 * g * g;
    let zeros = Tensor::<3>::zeros([1, n, cfg.dim], &dev);
    let base = head.forward(zeros.clone(), &cfg);
    // Perturb token (pair 1 = yz, i = 1, j = 0).
    let k = g * g + g;
    let mut data = vec![0.0f32; n * cfg.dim];
    data[k * cfg.dim] = 5.0;
    let poked = head.forward(
        Tensor::<3>::from_data(burn::tensor::TensorData::new(data, [1, n, cfg.dim]), &dev),
        &cfg,
    );
    let diff = (poked - base).abs().sum_dim(2).into_data().try_to_vec::<f32>().expect("data");
    let u = cfg.plane_upsample;
    let r = cfg.plane_resolution();
    for plane in 0..6 {
        for y in 0..r {
            for x in 0..r {
                let changed = diff[(plane * r + y) * r + x] > 0.0;
                let inside = (plane == 2 || plane == 3) && y / u == 1 && x / u == 0;
                assert_eq!(changed, inside, "plane {plane} texel ({x}, {y})");
            }
        }
    }
}

/// The plane refinement (`plane_refine`) starts as an identity, and once
/// trained a token reaches only its own plane pair, within two texels of
/// its cell (two 3×3 convolutions), across the cell's border.
#[test]
fn plane_refine_starts_as_identity_and_stays_local() {
    let cfg = ModelConfig { plane_grid: 4, plane_upsample: 4, plane_refine: 8, ..small_cfg() };
    let dev = Device::flex();
    dev.seed(3);
    let mut head = PlaneHead::new(&cfg, &dev);
    let plain = PlaneHead { proj: head.proj.clone(), refine: None };
    let g = cfg.plane_grid;
    let n = 3 * g * g;
    let tokens = Tensor::<3>::random([2, n, cfg.dim], Distribution::Normal(0.0, 1.0), &dev);
    let a = head.forward(tokens.clone(), &cfg);
    assert_eq!(max_abs_diff(a, plain.forward(tokens, &cfg)), 0.0, "identity at init");

    let refine = head.refine.as_mut().expect("refine");
    refine.conv2 =
        burn::nn::conv::Conv2dConfig::new([cfg.plane_refine, cfg.plane_channels], [3, 3])
            .with_padding(burn::nn::PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init(&dev);
    let zeros = Tensor::<3>::zeros([1, n, cfg.dim], &dev);
    let base = head.forward(zeros, &cfg);
    let k = g * g + g + 1; // pair 1 (yz), cell (i, j) = (1, 1)
    let mut data = vec![0.0f32; n * cfg.dim];
    data[k * cfg.dim..(k + 1) * cfg.dim].iter_mut().for_each(|v| *v = 3.0);
    let poked = head.forward(
        Tensor::<3>::from_data(burn::tensor::TensorData::new(data, [1, n, cfg.dim]), &dev),
        &cfg,
    );
    let diff = (poked - base).abs().sum_dim(2).into_data().try_to_vec::<f32>().expect("data");
    let (u, r) = (cfg.plane_upsample, cfg.plane_resolution());
    let (lo, hi) = (u as i64 - 2, 2 * u as i64 + 1); // the cell [u, 2u) grown by 2
    let mut outside_cell = 0;
    for plane in 0..6 {
        for y in 0..r {
            for x in 0..r {
                if diff[(plane * r + y) * r + x] > 1e-6 {
                    let near = |c: usize| (lo..=hi).contains(&(c as i64));
                    assert!(plane == 2 || plane == 3, "plane {plane} changed");
                    assert!(near(x) && near(y), "texel ({x}, {y}) of plane {plane} changed");
                    outside_cell += usize::from(y / u != 1 || x / u != 1);
                }
            }
        }
    }
    assert!(outside_cell > 0, "the refinement reaches across the cell's border");
}

#[test]
fn remaps_stay_in_their_ranges() {
    let dev = Device::flex();
    let raw = Tensor::<2>::random([64, 3], Distribution::Normal(0.0, 50.0), &dev);
    let r = 1.5;
    let c = remap_center(raw.clone(), r).into_data().try_to_vec::<f32>().expect("v");
    assert!(c.iter().all(|v| (-1.5..=1.5).contains(v)));
    let s = remap_size(raw.clone(), r).into_data().try_to_vec::<f32>().expect("v");
    assert!(s.iter().all(|v| (0.0..=3.0).contains(v)));
    let p = remap_pivot(raw.clone(), r).into_data().try_to_vec::<f32>().expect("v");
    assert!(p.iter().all(|v| (-1.5..=1.5).contains(v)));
    let d = remap_dynamics(raw.clone()).into_data().try_to_vec::<f32>().expect("v");
    assert!(d.iter().all(|v| (-1.0..=1.0).contains(v)));
    let a = remap_axis(raw).into_data().try_to_vec::<f32>().expect("v");
    for row in a.chunks(3) {
        let n = (row[0] * row[0] + row[1] * row[1] + row[2] * row[2]).sqrt();
        assert!((n - 1.0).abs() < 1e-4);
    }
}

/// With only cross blocks, part queries must leave the image tokens as the
/// encoder made them and change the part tokens; image queries the reverse.
#[test]
fn cross_attention_directions_update_the_right_tokens() {
    let dev = Device::flex();
    for direction in [CrossDirection::PartQueries, CrossDirection::ImageQueries] {
        let cfg = ModelConfig {
            block_pattern: vec![BlockKind::Cross],
            cross_direction: direction,
            ..small_cfg()
        };
        let model = ArtModel::new(&cfg, &dev).expect("model");
        let vs = views(&cfg, 1);
        let encoded = model.encoder.forward(&vs, &cfg, &dev);
        let parts = 2;
        let slots = model.slots.val().narrow(0, 0, parts).reshape([
            1,
            parts * cfg.tokens_per_slot(),
            cfg.dim,
        ]);
        let (image, part_tokens) = model.tokens(&vs, parts).expect("tokens");
        let image_change = max_abs_diff(image, encoded);
        let part_change = max_abs_diff(part_tokens, slots);
        match direction {
            CrossDirection::PartQueries => {
                assert!(image_change == 0.0 && part_change > 1e-3, "{image_change} {part_change}")
            }
            CrossDirection::ImageQueries => {
                assert!(part_change == 0.0 && image_change > 1e-3, "{image_change} {part_change}")
            }
        }
    }
}

#[test]
fn save_load_gives_identical_outputs_and_bad_files_fail() {
    let dev = Device::flex();
    let cfg = small_cfg();
    let model = ArtModel::new(&cfg, &dev).expect("model");
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("w.safetensors");
    checkpoint::save(&model, &path).expect("save");
    let back = checkpoint::load(&path, Some(&cfg), &dev).expect("load");
    let vs = views(&cfg, 1);
    let (a, b) = (model.forward(&vs, 2).expect("f"), back.forward(&vs, 2).expect("f"));
    assert_eq!(max_abs_diff(a.planes, b.planes), 0.0);
    assert_eq!(max_abs_diff(a.articulation.dynamics, b.articulation.dynamics), 0.0);
    // Another preset expected: a clear error.
    let e = checkpoint::load(&path, Some(&ModelConfig::tiny()), &dev).expect_err("other preset");
    assert!(e.to_string().contains("preset"), "{e}");
    // A config that does not fit the tensors.
    let other = dir.path().join("o.safetensors");
    std::fs::copy(&path, &other).expect("copy");
    let wrong = ModelConfig { dim: 48, heads: 2, ..cfg.clone() };
    checkpoint::write_config(&wrong, &other).expect("config");
    let e = checkpoint::load(&other, None, &dev).expect_err("tensors of another shape");
    assert!(e.to_string().contains("do not fit") && e.to_string().lines().count() == 1, "{e}");
    // A corrupt file.
    std::fs::write(&other, b"not safetensors").expect("write");
    checkpoint::write_config(&cfg, &other).expect("config");
    assert!(checkpoint::load(&other, None, &dev).is_err());
    // Missing part count / too many parts.
    assert!(model.forward(&vs, cfg.slots + 1).is_err());
}

#[test]
fn damaged_nan_filled_or_mismatched_weights_fail_at_load_naming_the_file() {
    let dev = Device::flex();
    let cfg = ModelConfig { readout: Readout::PerState, ..small_cfg() };
    let model = ArtModel::new(&cfg, &dev).expect("model");
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("model.safetensors");
    checkpoint::save(&model, &path).expect("save");
    let json = std::fs::read_to_string(checkpoint::config_path(&path)).expect("json");
    assert!(json.contains(checkpoint::WEIGHTS_SHA256_KEY), "{json}");
    let good = std::fs::read(&path).expect("read");
    // The byte range of the first float tensor's values.
    let range = {
        let st = safetensors::SafeTensors::deserialize(&good).expect("safetensors");
        let (name, view) = st.tensors().into_iter().next().expect("a tensor");
        let start = view.data().as_ptr() as usize - good.as_ptr() as usize;
        (name, start..start + view.data().len())
    };

    // Flipped bytes: the checksum no longer matches.
    let mut damaged = good.clone();
    for b in &mut damaged[range.1.clone()].iter_mut().take(200) {
        *b ^= 0x5a;
    }
    std::fs::write(&path, &damaged).expect("write");
    let e = checkpoint::load(&path, None, &dev).expect_err("damaged").to_string();
    assert!(e.contains("model.safetensors") && e.contains("damaged"), "{e}");

    // NaN values with a checksum that fits them: named at load.
    let mut nan = good.clone();
    nan[range.1.start..range.1.start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &nan).expect("write");
    checkpoint::write_config(&cfg, &path).expect("config");
    let e = checkpoint::load(&path, None, &dev).expect_err("NaN").to_string();
    assert!(e.contains("model.safetensors") && e.contains(&range.0) && e.contains("finite"), "{e}");

    // A config edited to drop the readout: its tensors are not silently left out.
    std::fs::write(&path, &good).expect("write");
    let edited = ModelConfig { readout: Readout::None, ..cfg.clone() };
    checkpoint::write_config(&edited, &path).expect("config");
    let e = checkpoint::load(&path, None, &dev).expect_err("extra tensors").to_string();
    assert!(e.contains("not used by the config") && e.contains("readout"), "{e}");

    // No checksum at all: the error says what to add.
    std::fs::write(checkpoint::config_path(&path), serde_json::to_string(&cfg).expect("json"))
        .expect("write");
    let e = checkpoint::load(&path, None, &dev).expect_err("no checksum").to_string();
    assert!(e.contains(checkpoint::WEIGHTS_SHA256_KEY), "{e}");
    checkpoint::write_config(&cfg, &path).expect("config");
    checkpoint::load(&path, None, &dev).expect("the good weights load");
}

#[test]
fn state_outputs_take_each_state_dynamics_from_its_own_input() {
    use art_model::model::combine_state_outputs;
    let dev = Device::flex();
    // Two parts, T = 2, width 14 + 2 + 1: input t is filled with t + 1, and
    // column j of each adds j/100.
    let raw = |fill: f32| {
        let v: Vec<f32> = (0..2 * 17).map(|k| fill + (k % 17) as f32 / 100.0).collect();
        Tensor::<2>::from_data(burn::tensor::TensorData::new(v, [2, 17]), &dev)
    };
    let out = combine_state_outputs(vec![raw(1.0), raw(2.0)], 2);
    let got: Vec<f32> = out.into_data().iter::<f32>().collect();
    for row in got.chunks(17) {
        for (j, &x) in row.iter().enumerate() {
            let fill = match j {
                14 => 1.0, // state 0's dynamics: from input 0
                15 => 2.0, // state 1's dynamics: from input 1
                _ => 1.5,  // everything else: the mean
            };
            assert!((x - (fill + j as f32 / 100.0)).abs() < 1e-6, "column {j}: {x}");
        }
    }
}

#[test]
fn per_state_readout_reads_each_state_from_its_own_views() {
    use art_model::model::state_token_groups;
    use art_model::transformer::Block;
    let dev = Device::flex();
    let cfg = ModelConfig { readout: Readout::PerState, ..small_cfg() };
    let plain = ModelConfig { readout: Readout::None, ..cfg.clone() };
    dev.seed(3);
    let mut model = ArtModel::new(&cfg, &dev).expect("model");
    let vs = views(&cfg, 2);
    // Added as an identity (zeroed residuals): the same outputs as without it.
    let mut without = model.clone();
    without.readout = None;
    without.config = plain;
    let (a, b) =
        (model.forward(&vs, 3).expect("forward"), without.forward(&vs, 3).expect("forward"));
    assert!(max_abs_diff(a.articulation.dynamics, b.articulation.dynamics) < 1e-6);
    assert!(max_abs_diff(a.articulation.motion_logits, b.articulation.motion_logits) < 1e-6);
    // A trained (here random) readout: state t's input depends on state t's
    // image tokens only.
    model.readout = Some(Block::new(&cfg, BlockKind::Cross, &dev));
    let view_states: Vec<usize> = vs.iter().map(|v| v.state).collect();
    let groups = state_token_groups(&view_states, &cfg);
    let p2 = cfg.patches_per_side() * cfg.patches_per_side();
    let n = vs.len() * p2;
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0].len() + groups[1].len(), n, "every image token in one group");
    let states: Vec<usize> = (0..n).map(|i| view_states[i / p2]).collect();
    assert!(groups.iter().enumerate().all(|(t, g)| g.iter().all(|&i| states[i as usize] == t)));
    let art = Tensor::<2>::random([3, cfg.dim], Distribution::Normal(0.0, 1.0), &dev);
    let image = Tensor::<3>::random([1, n, cfg.dim], Distribution::Normal(0.0, 1.0), &dev);
    let mask: Vec<f32> = states.iter().map(|&t| if t == 1 { 1.0 } else { 0.0 }).collect();
    let mask =
        Tensor::<1>::from_data(burn::tensor::TensorData::new(mask, [n]), &dev).reshape([1, n, 1]);
    let noise = Tensor::<3>::random([1, n, cfg.dim], Distribution::Normal(0.0, 1.0), &dev);
    let changed = image.clone() + noise * mask; // state 1's tokens only
    let before = model.read_out(art.clone(), image, &groups);
    let after = model.read_out(art, changed, &groups);
    assert_eq!(before.len(), 2);
    assert!(max_abs_diff(before[0].clone(), after[0].clone()) < 1e-6, "state 0 moved");
    assert!(max_abs_diff(before[1].clone(), after[1].clone()) > 1e-3, "state 1 did not");
}
