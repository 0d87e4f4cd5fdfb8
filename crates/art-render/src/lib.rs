//! `art-render`: the differentiable SDF volume renderer of articulated parts
//! (supp. "Rendering Articulated Object" and "Dynamic parts rendering"),
//! written with burn 0.22 tensor operations so that every gradient — to the
//! hexa-plane features, the two field MLPs and the articulation (box centre
//! and size, joint axis, pivot and dynamics) — comes from burn's autodiff.
//!
//! The pipeline, one module per step:
//!
//! - [`kinematics`]: world rays moved inversely into each part's rest frame
//!   (prismatic / revolute, Rodrigues rotation in tensors);
//! - [`sampling`]: ray–box slab intersection with the rest-state box and
//!   stratified samples on the valid segment;
//! - [`importance`]: where the samples go on each segment: uniform strata,
//!   and (beyond the paper) importance samples from a gradient-free pass;
//! - [`field`]: the hexa-plane query and the [`FieldDecoder`] (SDF and RGB
//!   MLPs shared by all parts, SDF = MLP + prior: the part's box, or the
//!   paper's sphere), finite-difference normals;
//! - [`density`]: VolSDF's SDF → density;
//! - [`composite`]: transmittance accumulation per part and the merged,
//!   depth-sorted composite of all parts;
//! - [`mod@render`]: the whole thing for a batch of rays, [`render()`];
//! - [`host`]: whole images rendered in chunks and read back
//!   ([`render_on_host`]);
//! - `fused` (crate feature `fused`): the hexa-plane query as one CPU
//!   operation with a hand-written backward, via burn's backend extensions.
//!
//! Conventions (plane order, `(u, v)` axes, split signs, SDF prior, density)
//! are those of `DESIGN.md`, "Conventions inside the model".

pub mod composite;
pub mod density;
pub mod field;
#[cfg(feature = "fused")]
pub mod fused;
pub mod host;
pub mod importance;
pub mod kinematics;
pub mod render;
pub mod sampling;

pub use art_core::JointKind;
pub use field::{Activation, FieldConfig, FieldDecoder, Prior};
pub use host::{pixel_rays, render_on_host, HostRender};
pub use render::{
    kinds_from_logits, render, render_at, CompositeRender, PartRender, PartSamples, Parts,
    PlaneSampler, Rays, Render, RenderOptions, Sampling,
};

/// Errors of the renderer: inputs whose shapes do not fit together.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("render input: {0}")]
    Input(String),
}
