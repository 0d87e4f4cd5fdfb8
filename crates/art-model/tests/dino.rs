//! DINOv2 against Hugging Face: the fixture (`tests/fixtures/dino_tiny*`,
//! made by `scripts/make_dino_fixture.py` with transformers' `Dinov2Model`
//! and random weights) is loaded through the official checkpoint names and
//! our forward pass must match HF's `last_hidden_state` within 1e-4; plus
//! the position interpolation, the feature resampling and resizing, and the
//! loader's errors.

use art_model::dino::{
    imagenet_normalize, resample_patch_tokens, resize_to_patch_multiple, Dinov2, Dinov2Config,
};
use art_model::ModelError;
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const TOL: f32 = 1e-4;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

fn device() -> Device {
    Device::flex()
}

fn config() -> Dinov2Config {
    Dinov2Config::from_json_file(&fixture("dino_tiny_config.json")).expect("fixture config")
}

fn model() -> Dinov2 {
    Dinov2::load(&fixture("dino_tiny.safetensors"), &config(), &device()).expect("fixture weights")
}

/// The tensors of the io fixture: name → (shape, values).
fn io() -> HashMap<String, (Vec<usize>, Vec<f32>)> {
    let bytes = std::fs::read(fixture("dino_tiny_io.safetensors")).expect("io fixture");
    let st = SafeTensors::deserialize(&bytes).expect("safetensors");
    st.tensors()
        .into_iter()
        .map(|(name, v)| {
            assert_eq!(v.dtype(), Dtype::F32, "{name}");
            let vals = v
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            (name, (v.shape().to_vec(), vals))
        })
        .collect()
}

fn tensor4(io: &HashMap<String, (Vec<usize>, Vec<f32>)>, name: &str) -> Tensor<4> {
    let (shape, vals) = &io[name];
    Tensor::from_data(TensorData::new(vals.clone(), shape.clone()), &device())
}

/// Max abs difference of `ours` against the fixture tensor `name`.
fn max_diff<const D: usize>(
    ours: Tensor<D>,
    io: &HashMap<String, (Vec<usize>, Vec<f32>)>,
    name: &str,
) -> f32 {
    let (shape, want) = &io[name];
    assert_eq!(&ours.dims().to_vec(), shape, "{name}: shape");
    let got = ours.into_data().try_to_vec::<f32>().expect("f32");
    got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max)
}

#[test]
fn config_json_of_transformers_parses() {
    let cfg = config();
    assert_eq!(cfg.hidden_size, 32);
    assert_eq!(cfg.num_hidden_layers, 2);
    assert_eq!(cfg.num_attention_heads, 2);
    assert_eq!(cfg.mlp_hidden(), 128);
    assert_eq!(cfg.patch_size, 14);
    assert_eq!(cfg.position_grid(), 4);
    assert_eq!(cfg.layer_norm_eps, 1e-6);
}

#[test]
fn forward_matches_hugging_face() {
    let io = io();
    let m = model();
    let out = m.forward(tensor4(&io, "pixel_values")).expect("forward");
    assert_eq!(out.dims(), [2, 17, 32]);
    let diff = max_diff(out, &io, "last_hidden_state");
    println!("last_hidden_state max abs diff {diff:e}");
    assert!(diff <= TOL, "max abs diff {diff} > {TOL}");
}

#[test]
fn interpolated_position_embeddings_match_hugging_face() {
    let io = io();
    let m = model();
    // 70 × 42 pixels: a 5 × 3 patch grid, the 4 × 4 position grid resampled.
    let out = m.forward(tensor4(&io, "pixel_values_interp")).expect("forward");
    assert_eq!(out.dims(), [1, 16, 32]);
    let diff = max_diff(out, &io, "last_hidden_state_interp");
    println!("last_hidden_state (5x3 grid) max abs diff {diff:e}");
    assert!(diff <= TOL, "max abs diff {diff} > {TOL}");
}

#[test]
fn patch_features_resampled_like_torch() {
    let io = io();
    let m = model();
    let x = tensor4(&io, "pixel_values");
    for (p, name) in [(3, "patch_features_p3"), (6, "patch_features_p6")] {
        let f = m.patch_features(x.clone(), p).expect("features");
        assert_eq!(f.dims(), [2, p * p, 32]);
        let diff = max_diff(f, &io, name);
        assert!(diff <= TOL, "{name}: max abs diff {diff} > {TOL}");
    }
    // At the model's own grid the patch tokens come back unchanged.
    let lhs = m.forward(x.clone()).expect("forward");
    let same = m.patch_features(x, 4).expect("features");
    let d = (same - lhs.narrow(1, 1, 16)).abs().max().into_scalar::<f32>();
    assert_eq!(d, 0.0);
}

#[test]
fn resize_to_multiple_of_14_like_torch() {
    let io = io();
    let img = tensor4(&io, "raw_image");
    let resized = resize_to_patch_multiple(img, 14).expect("resize");
    assert_eq!(resized.dims(), [1, 3, 56, 42]);
    let diff = max_diff(resized, &io, "raw_image_resized");
    assert!(diff <= 1e-5, "max abs diff {diff}");
}

#[test]
fn image_features_shape_and_normalisation() {
    let m = model();
    let rgb = Tensor::<4>::full([1, 3, 61, 47], 0.5, &device());
    let f = m.image_features(rgb.clone(), 8).expect("features");
    assert_eq!(f.dims(), [1, 64, 32]);
    let n = imagenet_normalize(rgb).expect("normalize");
    let v = n.into_data().try_to_vec::<f32>().expect("f32");
    let plane = 61 * 47;
    let want = [(0.5 - 0.485) / 0.229, (0.5 - 0.456) / 0.224, (0.5 - 0.406) / 0.225];
    for c in 0..3 {
        assert!((v[c * plane] - want[c]).abs() < 1e-6);
    }
}

#[test]
fn bad_inputs_are_errors() {
    let m = model();
    let gray = Tensor::<4>::zeros([1, 1, 56, 56], &device());
    assert!(matches!(m.forward(gray), Err(ModelError::Input(_))));
    let tiny = Tensor::<4>::zeros([1, 3, 10, 56], &device());
    assert!(matches!(m.forward(tiny), Err(ModelError::Input(_))));
    let tokens = Tensor::<3>::zeros([1, 17, 32], &device());
    assert!(resample_patch_tokens(tokens, [3, 3], 4).is_err());
}

/// Rewrites the fixture weights with `edit` applied to the name → tensor map.
fn edited_weights(
    dir: &Path,
    edit: impl FnOnce(&mut Vec<(String, Vec<usize>, Vec<u8>)>),
) -> PathBuf {
    let bytes = std::fs::read(fixture("dino_tiny.safetensors")).expect("weights");
    let st = SafeTensors::deserialize(&bytes).expect("safetensors");
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> =
        st.tensors().into_iter().map(|(n, v)| (n, v.shape().to_vec(), v.data().to_vec())).collect();
    edit(&mut tensors);
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(n, s, d)| (n.clone(), TensorView::new(Dtype::F32, s.clone(), d).expect("view")))
        .collect();
    let path = dir.join("edited.safetensors");
    safetensors::serialize_to_file(views, None, &path).expect("write");
    path
}

fn load_error(path: &Path) -> String {
    match Dinov2::load(path, &config(), &device()) {
        Ok(_) => panic!("loading {} should fail", path.display()),
        Err(e) => {
            assert!(matches!(e, ModelError::Checkpoint { .. }), "{e}");
            e.to_string()
        }
    }
}

#[test]
fn missing_tensor_is_an_error_naming_it_and_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let name = "encoder.layer.1.attention.attention.key.weight";
    let path = edited_weights(dir.path(), |t| t.retain(|(n, _, _)| n != name));
    let msg = load_error(&path);
    assert!(msg.contains(name), "{msg}");
    assert!(msg.contains("missing"), "{msg}");
    assert!(msg.contains("edited.safetensors"), "{msg}");
}

#[test]
fn wrong_shape_is_an_error_naming_the_tensor_and_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let name = "encoder.layer.0.mlp.fc1.weight";
    let path = edited_weights(dir.path(), |t| {
        let e = t.iter_mut().find(|(n, _, _)| n == name).expect("fc1");
        e.1 = vec![32, 128]; // transposed: [in, out] instead of torch's [out, in]
    });
    let msg = load_error(&path);
    assert!(msg.contains(name) && msg.contains("shape"), "{msg}");
    assert!(msg.contains("edited.safetensors"), "{msg}");
}

#[test]
fn missing_file_and_wrong_config_are_errors() {
    let msg = load_error(&fixture("no_such_file.safetensors"));
    assert!(msg.contains("no_such_file.safetensors"), "{msg}");
    let wider = Dinov2Config { hidden_size: 64, ..config() };
    let e = Dinov2::load(&fixture("dino_tiny.safetensors"), &wider, &device())
        .expect_err("a config of another width must not load");
    assert!(e.to_string().contains("embeddings.patch_embeddings.projection.weight"), "{e}");
}

#[test]
fn transformers_5_names_and_dinov2_prefix_load_too() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = edited_weights(dir.path(), |t| {
        for (n, _, _) in t.iter_mut() {
            *n = format!(
                "dinov2.{}",
                n.replace("attention.attention.query", "attention.q_proj")
                    .replace("attention.attention.key", "attention.k_proj")
                    .replace("attention.attention.value", "attention.v_proj")
                    .replace("attention.output.dense", "attention.o_proj")
            );
        }
    });
    let io = io();
    let m = Dinov2::load(&path, &config(), &device()).expect("renamed weights");
    let out = m.forward(tensor4(&io, "pixel_values")).expect("forward");
    assert!(max_diff(out, &io, "last_hidden_state") <= TOL);
}

/// DINOv2 wired into the network: the tiny fixture encoder's features are
/// concatenated to the patch tokens, change the outputs, and a model whose
/// config wants them fails clearly without them.
#[test]
fn dino_features_feed_the_network() {
    use art_model::{ArtModel, ModelConfig};
    let dev = burn::tensor::Device::flex();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let dcfg = art_model::dino::Dinov2Config::from_json_file(&dir.join("dino_tiny_config.json"))
        .expect("config");
    let dino = art_model::dino::Dinov2::load(&dir.join("dino_tiny.safetensors"), &dcfg, &dev)
        .expect("dino");
    let cfg = ModelConfig {
        blocks: 2,
        dim: 32,
        heads: 2,
        plane_grid: 2,
        plane_upsample: 2,
        plane_channels: 4,
        image_size: 32,
        dino_features: dcfg.hidden_size,
        ..ModelConfig::tiny()
    };
    let mut model = ArtModel::new(&cfg, &dev).expect("model");
    let s = cfg.image_size;
    let cam = art_core::camera::Camera::look_at(
        art_core::camera::Intrinsics::from_fov(s as u32, s as u32, 0.7),
        art_core::Vec3::new(0.0, -3.0, 1.0),
        art_core::Vec3::zeros(),
    );
    let views: Vec<art_model::View> = (0..2)
        .map(|t| art_model::View {
            rgb: (0..3 * s * s).map(|k| (k % 11) as f32 / 10.0).collect(),
            camera: cam,
            state: t,
        })
        .collect();
    assert!(model.forward(&views, 2).is_err(), "no DINOv2 attached");
    model.attach_dino(dino).expect("attach");
    let out = model.forward(&views, 2).expect("forward");
    assert_eq!(out.planes.dims()[0], 2);
}
