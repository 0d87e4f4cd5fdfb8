//! Rendering many rays without gradients and reading the result back: the
//! rays through every pixel of an image, rendered a chunk at a time so that
//! memory stays bounded, concatenated on the host. Used wherever a whole
//! image is volume-rendered (`art render --field`, validation grids, the
//! training-view PSNR, the refinement's measure).

use crate::field::FieldDecoder;
use crate::render::{render, Parts, Rays, RenderOptions};
use crate::RenderError;

/// The rays through the pixel centres of `camera`'s `width × height`
/// image, row-major.
pub fn pixel_rays(
    camera: &art_core::camera::Camera,
    width: usize,
    height: usize,
) -> Vec<art_core::Ray> {
    (0..width * height)
        .map(|i| camera.ray_through((i % width) as f64 + 0.5, (i / width) as f64 + 0.5))
        .collect()
}

/// A [`render`] read back to the host, one entry per ray.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostRender {
    /// Each part alone: colour on the background `[P][N]`.
    pub parts_rgb: Vec<Vec<[f32; 3]>>,
    /// The composite of all parts: colour on the background `[N]` and
    /// opacity.
    pub rgb: Vec<[f32; 3]>,
    pub opacity: Vec<f32>,
}

/// [`render`] of `rays` (object frame), `chunk` rays per call, on the
/// device of `parts`; the results on the host, in the order of `rays`.
pub fn render_on_host(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &[art_core::Ray],
    options: &RenderOptions,
    chunk: usize,
) -> Result<HostRender, RenderError> {
    let p = parts.count();
    let device = parts.planes.device();
    let n = rays.len();
    let mut out = HostRender {
        parts_rgb: vec![Vec::with_capacity(n); p],
        rgb: Vec::with_capacity(n),
        opacity: Vec::with_capacity(n),
    };
    let triples =
        |v: Vec<f32>| -> Vec<[f32; 3]> { v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect() };
    for rays in rays.chunks(chunk.max(1)) {
        let r = render(decoder, parts, &Rays::from_core(rays, &device), options)?;
        let m = rays.len();
        let parts_rgb = triples(r.parts.rgb.into_data().iter::<f32>().collect());
        for (k, rows) in out.parts_rgb.iter_mut().enumerate() {
            rows.extend_from_slice(&parts_rgb[k * m..(k + 1) * m]);
        }
        out.rgb.extend(triples(r.composite.rgb.into_data().iter::<f32>().collect()));
        out.opacity.extend(r.composite.opacity.into_data().iter::<f32>());
    }
    Ok(out)
}
