//! `art-raster`: a CPU triangle rasteriser for any set of textured
//! [`TriMesh`](art_core::TriMesh)es. The dataset generator renders its images
//! with it, and evaluation and `art render` render reconstructed meshes with
//! it: colour composited on a background, coverage (alpha), ray depth and the
//! part index per pixel, plus PNG encoders for each.
//!
//! - Cameras are [`art_core::camera::Camera`]s (NeRF convention: looks down
//!   −Z, +Y up, pixel (0, 0) top-left, pixel centres at +0.5); each
//!   [`MeshInstance`] is posed in the camera's world by `world_from_mesh`.
//! - Colour and coverage use `s × s` supersamples per pixel (default 2×2),
//!   box-filtered and composited on the background; depth and part use a
//!   separate sample at the exact pixel centre, so they agree with a ray cast
//!   through it.
//! - Perspective-correct UVs, vertex colours and depth; z-buffer on 1/w;
//!   near-plane clipping (plus a guard band far outside the image); vertices
//!   snapped to 1/256 sample with exact integer edge functions and a
//!   tie-break rule, so shared edges have no cracks or double coverage.
//! - Shading: `base_color × texture(uv) × vertex colour` (each factor 1 where
//!   absent, as glTF multiplies them) times flat,
//!   two-sided Lambert `ambient + diffuse · max(0, n·l)` with the geometric
//!   face normal turned towards the camera (open drawers show their inside
//!   faces, lit as seen), clamped to [0, 1]. Each visible triangle is shaded
//!   once per pixel at the centroid of its samples there.
//! - [`render`] is single-threaded by design: callers parallelise over images
//!   or objects (e.g. with rayon), keeping one [`Renderer`] per thread and
//!   [`Renderer::render_into`] a reused [`Render`] to avoid reallocating.
//! - PNG: quantising ([`Render::rgb8`], …) and encoding ([`encode_png`], or
//!   [`Render::rgb_png`], …) are separate steps so each can be timed; the
//!   encoder uses the fast deflate setting ([`PNG_COMPRESSION`]).

mod clip;
mod encode;
mod raster;
mod render;
mod texture;

pub use encode::{
    encode_gif, encode_png, encode_png_u16, encode_png_with, EncodeError, PngFormat, DEPTH_SCALE,
    PNG_COMPRESSION, PNG_FILTER,
};
pub use render::{
    face_light, render, Lighting, MeshInstance, Render, RenderSettings, Renderer, BACKGROUND_PART,
};

/// Re-exported for [`encode_png_with`].
pub use image::codecs::png::{CompressionType, FilterType};
