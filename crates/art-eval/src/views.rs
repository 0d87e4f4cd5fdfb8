//! Novel-view metrics (FORMATS.md, "PSNR / LPIPS"): the reconstruction's
//! textured meshes posed at each state's predicted values, rasterised with
//! `art-raster` exactly as the generator renders (same [`RenderSettings`]
//! defaults, composited on the capture's background), against the sample's
//! `novel/` images.

use crate::EvalError;
use art_core::formats::capture::Capture;
use art_core::ArticulatedObject;
use art_raster::{MeshInstance, RenderSettings, Renderer};
use rayon::prelude::*;

/// PSNR of a view identical to its reference is infinite; per-view values are
/// capped here before averaging, so that the mean stays finite (and JSON can
/// hold it).
pub const PSNR_MAX_DB: f64 = 100.0;

/// Peak signal-to-noise ratio of two images with values in `[0, 1]` (peak
/// 1): `10·log10(1 / MSE)`, the MSE over every channel of every pixel.
/// `f64::INFINITY` for identical images. A value that is not finite counts
/// as an error of the whole peak, so that no invalid pixel scores better
/// than any valid one would.
///
/// # Panics
/// If the two slices differ in length or are empty.
pub fn psnr(a: &[f32], b: &[f32]) -> f64 {
    assert!(
        a.len() == b.len() && !a.is_empty(),
        "psnr: images of {} and {} values",
        a.len(),
        b.len()
    );
    let sse: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = x as f64 - y as f64;
            if d.is_finite() {
                d * d
            } else {
                1.0
            }
        })
        .sum();
    let mse = sse / a.len() as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse.log10()
    }
}

/// One novel view: the reconstruction rendered, and the sample's image.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewPair {
    /// Index of the frame in `novel/transforms.json`.
    pub frame: usize,
    /// The articulation state it shows.
    pub state: usize,
    pub width: u32,
    pub height: u32,
    /// The rendered reconstruction: row-major RGB in `[0, 1]` (3 values per
    /// pixel, row 0 at the top), composited on the background, not quantised.
    pub rendered: Vec<f32>,
    /// The reference image, decoded from its 8-bit PNG, same layout.
    pub reference: Vec<f32>,
}

impl ViewPair {
    /// [`psnr`] of the pair, capped at [`PSNR_MAX_DB`].
    pub fn psnr(&self) -> f64 {
        psnr(&self.rendered, &self.reference).min(PSNR_MAX_DB)
    }
}

/// The render settings of the generator (`art-data`'s sample writer):
/// `RenderSettings::default()` with the capture's background.
pub fn render_settings(background: [f32; 3]) -> RenderSettings {
    RenderSettings { background, ..Default::default() }
}

/// Renders `pred` for every frame of a novel-view capture, each posed at
/// its frame's state (part `k` at `values[t]`, parts without a mesh left
/// out), and decodes the reference images; in parallel, one renderer per
/// thread. Errors name the image that could not be read, or the capture's
/// `transforms.json` where a frame shows a state the prediction has no
/// values for.
pub fn render_novel_views(
    pred: &ArticulatedObject,
    capture: &Capture,
) -> Result<Vec<ViewPair>, EvalError> {
    render_novel_views_reporting(pred, capture, &|_| {})
}

/// [`render_novel_views`], calling `on_view(done)` with the number of views
/// finished after each one (from the worker threads, in any order).
pub fn render_novel_views_reporting(
    pred: &ArticulatedObject,
    capture: &Capture,
    on_view: &(dyn Fn(usize) + Sync),
) -> Result<Vec<ViewPair>, EvalError> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    let states = pred.state_count();
    if let Some(f) = capture.frames.iter().find(|f| f.state >= states) {
        return Err(EvalError::Mismatch {
            path: capture.root.join("transforms.json"),
            message: format!(
                "a frame shows state {} but the prediction has values for {states} state(s) ({})",
                f.state,
                f.image.display()
            ),
        });
    }
    let settings = render_settings(capture.background);
    (0..capture.frames.len())
        .into_par_iter()
        .map_init(Renderer::new, |renderer, i| {
            let frame = &capture.frames[i];
            let t = frame.state;
            let instances = MeshInstance::object_at(pred, &pred.values_at_state(t));
            let r = renderer.render(&instances, &frame.camera, &settings);
            let img = capture.load_image(i)?;
            if (img.width, img.height) != (r.width, r.height) {
                return Err(EvalError::Mismatch {
                    path: frame.image.clone(),
                    message: format!(
                        "image is {}×{}, the camera renders {}×{}",
                        img.width, img.height, r.width, r.height
                    ),
                });
            }
            on_view(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            Ok(ViewPair {
                frame: i,
                state: t,
                width: r.width,
                height: r.height,
                rendered: r.rgb,
                reference: img.rgb,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psnr_of_a_constant_offset_is_analytic() {
        let a: Vec<f32> = (0..300).map(|i| (i % 50) as f32 / 100.0).collect();
        for d in [0.1f32, 0.01, 0.25] {
            let b: Vec<f32> = a.iter().map(|v| v + d).collect();
            // MSE = d² → PSNR = −20·log10(d).
            let want = -20.0 * (d as f64).log10();
            assert!((psnr(&a, &b) - want).abs() < 1e-4, "{} vs {want}", psnr(&a, &b));
        }
        assert_eq!(psnr(&a, &a), f64::INFINITY);
        // Black against white: MSE 1, 0 dB; half the values off by 1: 3.01 dB.
        assert_eq!(psnr(&[0.0; 12], &[1.0; 12]), 0.0);
        let half: Vec<f32> = (0..12).map(|i| (i % 2) as f32).collect();
        assert!((psnr(&[0.0; 12], &half) - 10.0 * 2f64.log10()).abs() < 1e-12);
    }
}
