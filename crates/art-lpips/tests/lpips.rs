//! LPIPS against the PyPI `lpips` package (fixture made by
//! scripts/make_lpips_fixture.py), plus identity, gradient and error tests.

use art_lpips::{Lpips, LpipsError, LAYER_CHANNELS};
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use safetensors::SafeTensors;
use std::path::{Path, PathBuf};

fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lpips_ref.safetensors")
}

/// (values, shape) of one float32 fixture tensor.
fn read(st: &SafeTensors, name: &str) -> (Vec<f32>, Vec<usize>) {
    let v = st.tensor(name).unwrap_or_else(|e| panic!("fixture tensor {name}: {e}"));
    let data =
        v.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    (data, v.shape().to_vec())
}

/// A fixture image batch in [-1, 1], as our [0, 1] input.
fn image(st: &SafeTensors, name: &str, dev: &Device) -> Tensor<4> {
    let (v, s) = read(st, name);
    let v01: Vec<f32> = v.iter().map(|x| (x + 1.0) / 2.0).collect();
    Tensor::from_data(TensorData::new(v01, [s[0], s[1], s[2], s[3]]), dev)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn matches_pypi_lpips() {
    let dev = Device::flex();
    let lpips = Lpips::load_default(&dev).expect("default weights");
    let bytes = std::fs::read(fixture_path()).expect("fixture");
    let st = SafeTensors::deserialize(&bytes).expect("fixture safetensors");
    let mut worst = 0.0f32;
    for tag in ["64", "32x48"] {
        let a = image(&st, &format!("in0_{tag}"), &dev);
        let b = image(&st, &format!("in1_{tag}"), &dev);
        let (want, _) = read(&st, &format!("out_{tag}"));
        let (want_layers, _) = read(&st, &format!("layers_{tag}"));
        let got = values(lpips.forward(a.clone(), b.clone()));
        let got_layers: Vec<f32> =
            lpips.forward_layers(a, b).into_iter().flat_map(values).collect();
        let d = max_abs_diff(&got, &want);
        let dl = max_abs_diff(&got_layers, &want_layers);
        println!("{tag}: ours {got:?} lpips {want:?} max|diff| {d:.2e} (per layer {dl:.2e})");
        assert!(d <= 1e-4, "{tag}: LPIPS differs from lpips by {d}");
        assert!(dl <= 1e-4, "{tag}: per-layer terms differ from lpips by {dl}");
        worst = worst.max(d).max(dl);
    }
    println!("max |ours - lpips| = {worst:.2e}");
}

#[test]
fn gradient_matches_pypi_lpips() {
    let dev = Device::flex().autodiff();
    let lpips = Lpips::load_default(&dev).expect("default weights");
    let bytes = std::fs::read(fixture_path()).expect("fixture");
    let st = SafeTensors::deserialize(&bytes).expect("fixture safetensors");
    let a = image(&st, "in0_32x48", &dev).require_grad();
    let b = image(&st, "in1_32x48", &dev);
    let grads = lpips.forward(a.clone(), b).sum().backward();
    let got = values(a.grad(&grads).expect("gradient reaches the input"));
    // The fixture's gradient is in lpips' [-1, 1] domain: x = 2 x01 - 1.
    let want: Vec<f32> = read(&st, "grad0_32x48").0.iter().map(|g| 2.0 * g).collect();
    let scale = want.iter().fold(0.0f32, |m, g| m.max(g.abs()));
    let d = max_abs_diff(&got, &want);
    println!("gradient: max|diff| {d:.2e}, max|grad| {scale:.2e}");
    assert!(d <= 1e-3 * scale, "gradient differs from lpips by {d} (max |grad| {scale})");
}

#[test]
fn identical_images_give_zero() {
    let dev = Device::flex();
    dev.seed(1);
    let lpips = Lpips::load_default(&dev).expect("default weights");
    let a = Tensor::<4>::random([2, 3, 40, 36], Distribution::Uniform(0.0, 1.0), &dev);
    let d = values(lpips.forward(a.clone(), a));
    assert_eq!(d.len(), 2);
    assert!(d.iter().all(|v| *v == 0.0), "LPIPS(a, a) = {d:?}");
}

#[test]
fn gradient_flows_and_agrees_with_finite_differences() {
    let dev = Device::flex().autodiff();
    dev.seed(2);
    let lpips = Lpips::load_default(&dev).expect("default weights");
    let shape = [1, 3, 36, 36];
    let u = Distribution::Uniform(0.1, 0.9);
    let a0 = values(Tensor::<4>::random(shape, u, &dev));
    let b = Tensor::<4>::random(shape, u, &dev);
    let tensor = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, shape), &dev);

    let a = tensor(a0.clone()).require_grad();
    let grads = lpips.forward(a.clone(), b.clone()).sum().backward();
    let g = values(a.grad(&grads).expect("gradient reaches the input"));
    assert!(g.iter().all(|v| v.is_finite()), "non-finite gradient");
    assert!(g.iter().any(|v| *v != 0.0), "zero gradient");

    // Central difference at the pixel with the largest gradient.
    let (i, gi) = g
        .iter()
        .enumerate()
        .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
        .map(|(i, v)| (i, *v))
        .expect("non-empty");
    let h = 2e-3f32;
    let f = |delta: f32| {
        let mut v = a0.clone();
        v[i] += delta;
        values(lpips.forward(tensor(v), b.clone()))[0] as f64
    };
    let fd = (f(h) - f(-h)) / (2.0 * h as f64);
    let rel = (fd - gi as f64).abs() / (gi as f64).abs();
    println!("pixel {i}: autodiff {gi:.4e}, finite difference {fd:.4e}, rel err {rel:.3}");
    assert!(rel < 0.1, "autodiff {gi} vs finite difference {fd}");
}

/// Writes the default weights to a temporary file, less `drop` and with
/// `replace` substituted, returning the file.
fn doctored(drop: &str, replace: Option<(&str, Vec<usize>)>) -> (tempfile::TempDir, PathBuf) {
    let bytes = std::fs::read(Lpips::default_weights_path()).expect("default weights");
    let st = SafeTensors::deserialize(&bytes).expect("safetensors");
    let zeros: Vec<u8>;
    let mut kept = vec![];
    let mut replaced = None;
    for (name, view) in st.tensors() {
        if name == drop {
            continue;
        }
        match &replace {
            Some((r, _)) if *r == name => replaced = Some(name),
            _ => kept.push((name, view)),
        }
    }
    if let (Some(name), Some((_, shape))) = (replaced, &replace) {
        zeros = vec![0u8; 4 * shape.iter().product::<usize>()];
        let view =
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), &zeros)
                .expect("view");
        kept.push((name, view));
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("doctored.safetensors");
    safetensors::serialize_to_file(kept, None, &path).expect("write");
    (dir, path)
}

#[test]
fn missing_tensor_is_a_clear_error() {
    let dev = Device::flex();
    let (_dir, path) = doctored("lin3.weight", None);
    let err = Lpips::load(&path, &dev).expect_err("lin3 is missing");
    let msg = err.to_string();
    println!("{msg}");
    assert!(
        matches!(&err, LpipsError::MissingTensor { name, path: p } if name == "lin3.weight" && p == &path),
        "{err:?}"
    );
    assert!(msg.contains("lin3.weight") && msg.contains("doctored.safetensors"), "{msg}");
}

#[test]
fn wrong_shape_is_a_clear_error() {
    let dev = Device::flex();
    let (_dir, path) = doctored("", Some(("features.3.weight", vec![192, 64, 3, 3])));
    let err = Lpips::load(&path, &dev).expect_err("wrong shape");
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(&err, LpipsError::Shape { name, .. } if name == "features.3.weight"));
    assert!(msg.contains("[192, 64, 5, 5]") && msg.contains("[192, 64, 3, 3]"), "{msg}");
}

#[test]
fn unreadable_files_are_clear_errors() {
    let dev = Device::flex();
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nope.safetensors");
    let err = Lpips::load(&missing, &dev).expect_err("no file");
    assert!(matches!(err, LpipsError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("nope.safetensors"));

    let junk = dir.path().join("junk.safetensors");
    std::fs::write(&junk, b"not a safetensors file").expect("write");
    let err = Lpips::load(&junk, &dev).expect_err("junk");
    assert!(matches!(err, LpipsError::Format { .. }), "{err:?}");
    assert!(err.to_string().contains("junk.safetensors"));
}

#[test]
fn weights_file_is_the_committed_one() {
    let path = Lpips::default_weights_path();
    let len = std::fs::metadata(&path).expect("committed weights").len();
    assert!(len < 50 << 20, "{len} bytes");
    let bytes = std::fs::read(&path).expect("weights");
    let st = SafeTensors::deserialize(&bytes).expect("safetensors");
    // 5 convs (weight + bias) and 5 linear layers, nothing else.
    assert_eq!(st.len(), 15, "{:?}", st.names());
    for (k, c) in LAYER_CHANNELS.iter().enumerate() {
        assert_eq!(st.tensor(&format!("lin{k}.weight")).expect("lin").shape(), [1, *c, 1, 1]);
    }
}

#[test]
#[should_panic(expected = "at least 31x31")]
fn too_small_images_panic_clearly() {
    let dev = Device::flex();
    let lpips = Lpips::load_default(&dev).expect("default weights");
    let a = Tensor::<4>::zeros([1, 3, 30, 64], &dev);
    let _ = lpips.forward(a.clone(), a);
}

#[test]
fn flat_images_have_finite_gradients() {
    // Flat images drive many relu outputs to 0 at once, where lpips'
    // `sqrt(sum f^2)` has an infinite derivative.
    let dev = Device::flex().autodiff();
    let lpips = Lpips::load_default(&dev).expect("default weights");
    for (x, y) in [(0.0, 1.0), (0.5, 0.5), (1.0, 0.2)] {
        let a = Tensor::<4>::full([1, 3, 32, 32], x, &dev).require_grad();
        let b = Tensor::<4>::full([1, 3, 32, 32], y, &dev);
        let grads = lpips.forward(a.clone(), b).sum().backward();
        let g = values(a.grad(&grads).expect("gradient"));
        assert!(g.iter().all(|v| v.is_finite()), "non-finite gradient for {x} vs {y}");
    }
}
