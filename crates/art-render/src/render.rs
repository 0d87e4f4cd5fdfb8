//! Rendering a batch of world rays: every part on its own and the composite
//! of all parts (supp. "Rendering Articulated Object").

use crate::composite::{accumulate, composite_parts, Accumulated};
use crate::density::density;
use crate::field::{
    normalise_points, query_hexaplanes, query_hexaplanes_flat, query_hexaplanes_grid_sample,
    FieldDecoder,
};
use crate::importance::{
    importance_positions, uniform_positions, weights_from_tau, SegmentPositions,
};
use crate::kinematics::rays_in_parts;
use crate::sampling::{intersect_boxes, segment_samples};
use crate::RenderError;
use art_core::JointKind;
use art_model::ModelOutput;
use burn::module::Module;
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

pub use crate::sampling::Sampling;

/// A batch of world rays (one camera state): `origins`, unit `directions`
/// `[N, 3]`, object frame.
#[derive(Debug, Clone)]
pub struct Rays {
    pub origins: Tensor<2>,
    pub directions: Tensor<2>,
}

impl Rays {
    /// From `art_core` rays (directions are normalised here; values are
    /// converted to the device's float type).
    pub fn from_core(rays: &[art_core::Ray], device: &Device) -> Self {
        let n = rays.len();
        let mut o = Vec::with_capacity(3 * n);
        let mut d = Vec::with_capacity(3 * n);
        for ray in rays {
            let dir = ray.direction.normalize();
            o.extend(ray.origin.iter().copied());
            d.extend(dir.iter().copied());
        }
        Rays {
            origins: Tensor::from_data(TensorData::new(o, [n, 3]), device),
            directions: Tensor::from_data(TensorData::new(d, [n, 3]), device),
        }
    }

    /// Number of rays `N`.
    pub fn len(&self) -> usize {
        self.origins.dims()[0]
    }

    /// Whether there are no rays.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What the renderer needs of `P` parts at one articulation state, all in
/// the rest-state object frame (the model's `A_p` plus its planes).
#[derive(Debug, Clone)]
pub struct Parts {
    /// Hexa-planes `[P, 6, C, R, R]`, order `[xy+, xy−, yz+, yz−, xz+, xz−]`.
    pub planes: Tensor<5>,
    /// Rest-state box centres `[P, 3]`.
    pub center: Tensor<2>,
    /// Rest-state box sizes `[P, 3]`.
    pub size: Tensor<2>,
    /// Joint axes `[P, 3]` (normalised again by the renderer).
    pub axis: Tensor<2>,
    /// Points on the joint axes `[P, 3]`.
    pub pivot: Tensor<2>,
    /// Normalised motion `S ∈ [-1, 1]` `[P]` of the rendered state.
    pub dynamics: Tensor<1>,
    /// Motion type per part; `None` is static (the base). At training time
    /// the ground-truth kind or the argmax of the logits
    /// ([`kinds_from_logits`]).
    pub kinds: Vec<Option<JointKind>>,
}

impl Parts {
    /// The parts of a model output at articulation state `state`
    /// (column `state` of the dynamics).
    pub fn from_model_output(
        out: &ModelOutput,
        state: usize,
        kinds: Vec<Option<JointKind>>,
    ) -> Result<Self, RenderError> {
        let [p, states] = out.articulation.dynamics.dims();
        if state >= states {
            return Err(RenderError::Input(format!(
                "state {state} is outside the model's {states} states"
            )));
        }
        if kinds.len() != p {
            return Err(RenderError::Input(format!("{} kinds for {p} parts", kinds.len())));
        }
        Ok(Parts {
            planes: out.planes.clone(),
            center: out.articulation.center.clone(),
            size: out.articulation.size.clone(),
            axis: out.articulation.axis.clone(),
            pivot: out.articulation.pivot.clone(),
            dynamics: out.articulation.dynamics.clone().narrow(1, state, 1).reshape([p]),
            kinds,
        })
    }

    /// Number of parts `P`.
    pub fn count(&self) -> usize {
        self.planes.dims()[0]
    }

    /// The same parts cut from the autodiff graph (for a gradient-free pass).
    pub fn detached(&self) -> Self {
        Parts {
            planes: self.planes.clone().detach(),
            center: self.center.clone().detach(),
            size: self.size.clone().detach(),
            axis: self.axis.clone().detach(),
            pivot: self.pivot.clone().detach(),
            dynamics: self.dynamics.clone().detach(),
            kinds: self.kinds.clone(),
        }
    }

    fn validate(&self, decoder: &FieldDecoder) -> Result<(), RenderError> {
        let [p, six, c, rh, rw] = self.planes.dims();
        let bad = |what: &str| Err(RenderError::Input(what.to_string()));
        if p == 0 || six != 6 || rh < 2 || rw < 2 {
            return bad("planes must be [P, 6, C, R, R] with P ≥ 1 and R ≥ 2");
        }
        if c != decoder.config.plane_channels {
            return Err(RenderError::Input(format!(
                "planes have {c} channels, the field decoder expects {}",
                decoder.config.plane_channels
            )));
        }
        for (name, t) in [
            ("center", &self.center),
            ("size", &self.size),
            ("axis", &self.axis),
            ("pivot", &self.pivot),
        ] {
            if t.dims() != [p, 3] {
                return Err(RenderError::Input(format!(
                    "{name} must be [{p}, 3], got {:?}",
                    t.dims()
                )));
            }
        }
        if self.dynamics.dims() != [p] {
            return Err(RenderError::Input(format!("dynamics must be [{p}]")));
        }
        if self.kinds.len() != p {
            return Err(RenderError::Input(format!("{} kinds for {p} parts", self.kinds.len())));
        }
        Ok(())
    }
}

/// Motion kinds from the model's motion logits `[P, 2]` (prismatic,
/// revolute): the argmax per row; row 0, the base, is static.
pub fn kinds_from_logits(logits: Tensor<2>) -> Vec<Option<JointKind>> {
    let idx: Vec<i64> = logits.argmax(1).into_data().iter::<i64>().collect();
    idx.iter()
        .enumerate()
        .map(|(p, &k)| match (p, k) {
            (0, _) => None,
            (_, 0) => Some(JointKind::Prismatic),
            _ => Some(JointKind::Revolute),
        })
        .collect()
}

/// Per-call settings of [`render`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RenderOptions {
    /// Uniform samples (strata) per part per ray (default 32, the tiny
    /// training preset).
    pub samples_per_part: usize,
    /// Beyond the paper: importance samples per part per ray, added to the
    /// strata where a first, gradient-free pass over them found the surface
    /// ([`crate::importance`]); 0 renders the strata alone, as the paper
    /// describes.
    pub importance_samples: usize,
    /// VolSDF's `β` (object units). Training anneals `1/β` linearly; the
    /// caller passes the current value. Default 0.01.
    pub beta: f64,
    /// Rays start at `t ≥ near` (default 0: cameras may sit inside a box).
    pub near: f64,
    /// Stratum midpoints or seeded jitter. Default midpoints.
    pub sampling: Sampling,
    /// Background colour the per-part and composite RGB are composited on
    /// (default white, as the renders of FORMATS.md).
    pub background: [f32; 3],
    /// Evaluate the field only for ray–part pairs that meet the box (same
    /// renders, less work; default true). Off: every pair is evaluated.
    pub skip_missed: bool,
    /// How the hexa-planes are sampled (same results; default
    /// [`PlaneSampler::Gather`]).
    pub plane_sampler: PlaneSampler,
}

/// Implementations of the hexa-plane query; all compute the same features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlaneSampler {
    /// Row gathers from a channel-last texel table in burn ops
    /// ([`crate::field::query_hexaplanes`]); any device. The default.
    #[default]
    Gather,
    /// burn's `grid_sample_2d` on both planes of each pair
    /// ([`crate::field::query_hexaplanes_grid_sample`]); the reference. It
    /// needs the dense layout, so it evaluates every ray–part pair
    /// (`skip_missed` is ignored).
    GridSample,
    /// The fused CPU operation with a hand-written backward
    /// (`crate::fused`); needs the crate feature `fused` and a `flex`
    /// device. Without the feature, [`render`] returns an error.
    Fused,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            samples_per_part: 32,
            importance_samples: 0,
            beta: 0.01,
            near: 0.0,
            sampling: Sampling::Midpoint,
            background: [1.0, 1.0, 1.0],
            skip_missed: true,
            plane_sampler: PlaneSampler::Gather,
        }
    }
}

/// Every part's samples along every ray, `[P, N, S]` unless noted.
#[derive(Debug, Clone)]
pub struct PartSamples {
    /// Ray parameter of each sample (same in world and rest frame).
    pub t: Tensor<3>,
    /// Stratum length each sample stands for (0 where the ray misses).
    pub delta: Tensor<3>,
    /// Sample positions in the part's rest frame, object units `[P, N, S, 3]`.
    pub points: Tensor<4>,
    /// Signed distance (object units); 0 where `hit` is 0 when
    /// `skip_missed` is on.
    pub sdf: Tensor<3>,
    /// Density `σ`.
    pub sigma: Tensor<3>,
    /// Colour `[P, N, S, 3]` (0 where `hit` is 0 when `skip_missed` is on).
    pub rgb: Tensor<4>,
    /// 1 where the ray meets the part's box `[P, N]` (constant).
    pub hit: Tensor<2>,
}

/// Per-part renders.
#[derive(Debug, Clone)]
pub struct PartRender {
    /// Colour on the background `[P, N, 3]`.
    pub rgb: Tensor<3>,
    /// Opacity (the part's mask) `[P, N]`.
    pub opacity: Tensor<2>,
    /// `Σ wᵢ tᵢ` `[P, N]`: the expected ray parameter premultiplied by the
    /// opacity (divide by the opacity for the surface depth).
    pub depth: Tensor<2>,
}

/// The composite of all parts.
#[derive(Debug, Clone)]
pub struct CompositeRender {
    /// Colour on the background `[N, 3]`.
    pub rgb: Tensor<2>,
    /// Opacity `[N]`.
    pub opacity: Tensor<1>,
    /// `Σ wᵢ tᵢ` `[N]`, premultiplied by the opacity.
    pub depth: Tensor<1>,
}

/// Everything [`render`] computes.
#[derive(Debug, Clone)]
pub struct Render {
    pub parts: PartRender,
    pub composite: CompositeRender,
    pub samples: PartSamples,
}

/// Stage 1: world rays → each part's samples in its rest frame: inverse
/// ray transform, slab test with the rest-state box, stratified `t`.
/// Returns (`t`, `δ` `[P, N, S]`, rest-frame points `[P, N, S, 3]`, `hit`
/// `[P, N]`).
pub fn sample_rays(
    parts: &Parts,
    rays: &Rays,
    radius: f64,
    options: &RenderOptions,
) -> (Tensor<3>, Tensor<3>, Tensor<4>, Tensor<2>) {
    let positions =
        uniform_positions(parts.count() * rays.len(), options.samples_per_part, options.sampling);
    sample_rays_at(parts, rays, radius, options, &positions)
}

/// [`sample_rays`] at given positions on each ray–part segment
/// ([`crate::importance`]) instead of the uniform strata.
pub fn sample_rays_at(
    parts: &Parts,
    rays: &Rays,
    radius: f64,
    options: &RenderOptions,
    positions: &SegmentPositions,
) -> (Tensor<3>, Tensor<3>, Tensor<4>, Tensor<2>) {
    let p = parts.count();
    let n = rays.len();
    let s = positions.count;
    let (o_hat, v_hat) = rays_in_parts(
        rays.origins.clone(),
        rays.directions.clone(),
        parts.axis.clone(),
        parts.pivot.clone(),
        parts.dynamics.clone(),
        &parts.kinds,
        radius,
    );
    let (t_near, t_far, hit) = intersect_boxes(
        o_hat.clone(),
        v_hat.clone(),
        parts.center.clone(),
        parts.size.clone(),
        options.near,
    );
    let (t, delta) = segment_samples(t_near, t_far, hit.clone(), positions);
    let points =
        o_hat.reshape([p, n, 1, 3]) + t.clone().reshape([p, n, s, 1]) * v_hat.reshape([p, n, 1, 3]);
    (t, delta, points, hit)
}

/// Renders `rays` through all `parts`: per-part RGB / opacity / depth and
/// their composite, on `options.background` (supp. "Rendering Articulated
/// Object").
///
/// Per part: the world rays are moved inversely into the part's rest frame
/// ([`rays_in_parts`]), clipped by its rest-state box, sampled
/// (`samples_per_part` strata), the samples' hexa-plane features decoded
/// into SDF and colour, the SDF turned into VolSDF density, and the samples
/// accumulated (`wᵢ = Tᵢ·αᵢ`, `αᵢ = 1 − exp(−σᵢδᵢ)`). The composite merges
/// all parts' samples per ray, sorts them by `t` and accumulates them the
/// same way. Each sample stands for its stratum (`δ` = stratum length), so
/// samples of different parts are intervals on one ray and composite like
/// nerfacc's `(t_start, t_end)` intervals; where boxes overlap the parts'
/// intervals interleave and their densities both count.
///
/// Errors: shapes that do not fit, `P = 0`, `R < 2`, no rays, non-positive
/// `β` or sample count, or [`PlaneSampler::Fused`] without the feature.
pub fn render(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &Rays,
    options: &RenderOptions,
) -> Result<Render, RenderError> {
    check_inputs(decoder, parts, rays, options)?;
    let positions = if options.importance_samples > 0 {
        importance_pass(decoder, parts, rays, options)
    } else {
        uniform_positions(parts.count() * rays.len(), options.samples_per_part, options.sampling)
    };
    Ok(render_samples(sample_parts(decoder, parts, rays, options, &positions), options))
}

/// [`render`] with the samples at given positions on each ray–part segment
/// (e.g. those of an [`importance_pass`] made once), so that the render is
/// a smooth function of its inputs (finite-difference checks).
pub fn render_at(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &Rays,
    options: &RenderOptions,
    positions: &SegmentPositions,
) -> Result<Render, RenderError> {
    check_inputs(decoder, parts, rays, options)?;
    if positions.pairs != parts.count() * rays.len() || positions.count == 0 {
        return Err(RenderError::Input(format!(
            "positions for {} ray–part pairs, the render has {}",
            positions.pairs,
            parts.count() * rays.len()
        )));
    }
    Ok(render_samples(sample_parts(decoder, parts, rays, options, positions), options))
}

fn render_samples(samples: PartSamples, options: &RenderOptions) -> Render {
    let parts_render = accumulate_parts(&samples, options.background);
    let composite = composite(&samples, options.background);
    Render { parts: parts_render, composite, samples }
}

fn check_inputs(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &Rays,
    options: &RenderOptions,
) -> Result<(), RenderError> {
    parts.validate(decoder)?;
    if rays.directions.dims() != rays.origins.dims() || rays.origins.dims()[1] != 3 {
        return Err(RenderError::Input("rays must be [N, 3] origins and directions".into()));
    }
    if rays.is_empty() {
        return Err(RenderError::Input("no rays to render".into()));
    }
    if options.samples_per_part == 0 || !options.beta.is_finite() || options.beta <= 0.0 {
        return Err(RenderError::Input("samples_per_part and beta must be positive".into()));
    }
    if options.plane_sampler == PlaneSampler::Fused && !cfg!(feature = "fused") {
        return Err(RenderError::Input(
            "plane_sampler = fused needs art-render built with the `fused` feature".into(),
        ));
    }
    Ok(())
}

/// Stages 1–3 (rays → samples → hexa-plane features → MLPs → density), at
/// `positions` on each ray–part segment (the strata, or those of an
/// [`importance_pass`]).
///
/// With `options.skip_missed` (the default) the field is evaluated only for
/// the ray–part pairs that meet the part's box: their samples are gathered
/// into a flat batch (each sample carries its part's index into the texel
/// table), decoded, and scattered back into the dense `[P, N, S]` layout
/// with zeros elsewhere. Missed pairs have `δ = 0`, so this changes no
/// render (tested), only the cost.
pub fn sample_parts(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &Rays,
    options: &RenderOptions,
    positions: &SegmentPositions,
) -> PartSamples {
    let p = parts.count();
    let n = rays.len();
    let s = positions.count;
    let (t, delta, points, hit) =
        sample_rays_at(parts, rays, decoder.config.radius, options, positions);
    let device = t.device();
    let pairs: Vec<usize> =
        if options.skip_missed && options.plane_sampler != PlaneSampler::GridSample {
            let flags: Vec<f32> = hit.to_data().iter::<f32>().collect();
            flags.iter().enumerate().filter(|(_, &h)| h > 0.5).map(|(i, _)| i).collect()
        } else {
            (0..p * n).collect()
        };
    let h = pairs.len();
    let (sdf, rgb) = if h == p * n {
        // every pair: the dense layout as it is
        let (offset, x_hat) = normalise_points(
            points.clone().reshape([p, n * s, 3]),
            parts.center.clone(),
            parts.size.clone(),
        );
        let features = match options.plane_sampler {
            PlaneSampler::Gather => query_hexaplanes(parts.planes.clone(), x_hat),
            PlaneSampler::GridSample => query_hexaplanes_grid_sample(parts.planes.clone(), x_hat),
            PlaneSampler::Fused => fused_dense(parts.planes.clone(), x_hat),
        };
        let half = parts.size.clone().reshape([p, 1, 3]) * 0.5;
        let field = decoder.decode(features, offset, half);
        (field.sdf.reshape([p, n, s]), field.rgb.reshape([p, n, s, 3]))
    } else if h == 0 {
        (Tensor::zeros([p, n, s], &device), Tensor::zeros([p, n, s, 3], &device))
    } else {
        let index = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v, [h]), &device);
        let pair_index = index(pairs.iter().map(|&i| i as i64).collect());
        let part_index = index(pairs.iter().map(|&i| (i / n) as i64).collect());
        let pts = points.clone().reshape([p * n, s, 3]).select(0, pair_index.clone());
        let center = parts.center.clone().select(0, part_index.clone()).reshape([h, 1, 3]);
        let half = parts.size.clone().select(0, part_index.clone()).reshape([h, 1, 3]) * 0.5;
        let offset = pts - center;
        let x_hat = (offset.clone() / half.clone()).reshape([h * s, 3]);
        let sample_part = part_index.reshape([h, 1]).expand([h, s]).reshape([h * s]);
        let features = match options.plane_sampler {
            PlaneSampler::Fused => fused_flat(parts.planes.clone(), x_hat, sample_part),
            _ => query_hexaplanes_flat(parts.planes.clone(), x_hat, sample_part),
        };
        let field = decoder.decode(
            features.reshape([1, h * s, 3 * decoder.config.plane_channels]),
            offset.reshape([1, h * s, 3]),
            half.expand([h, s, 3]).reshape([1, h * s, 3]),
        );
        let sdf = Tensor::<2>::zeros([p * n, s], &device).select_assign(
            0,
            pair_index.clone(),
            field.sdf.reshape([h, s]),
            IndexingUpdateOp::Add,
        );
        let rgb = Tensor::<3>::zeros([p * n, s, 3], &device).select_assign(
            0,
            pair_index,
            field.rgb.reshape([h, s, 3]),
            IndexingUpdateOp::Add,
        );
        (sdf.reshape([p, n, s]), rgb.reshape([p, n, s, 3]))
    };
    // density of missed pairs is irrelevant: their δ is 0
    PartSamples { t, delta, points, sigma: density(sdf.clone(), options.beta), sdf, rgb, hit }
}

/// The positions of the importance-sampled render: the strata of
/// `options` evaluated without gradients (parts detached, decoder
/// parameters untracked), their weights, and `options.importance_samples`
/// more positions drawn from them ([`importance_positions`]).
pub fn importance_pass(
    decoder: &FieldDecoder,
    parts: &Parts,
    rays: &Rays,
    options: &RenderOptions,
) -> SegmentPositions {
    let s = options.samples_per_part;
    let coarse = uniform_positions(parts.count() * rays.len(), s, options.sampling);
    let frozen = decoder.clone().no_grad();
    let samples = sample_parts(&frozen, &parts.detached(), rays, options, &coarse);
    let tau: Vec<f32> = (samples.sigma * samples.delta).into_data().iter::<f32>().collect();
    let weights = weights_from_tau(&tau, s);
    importance_positions(&coarse, &weights, options.importance_samples, options.sampling)
}

#[cfg(feature = "fused")]
use crate::fused::{
    query_hexaplanes_flat_fused as fused_flat, query_hexaplanes_fused as fused_dense,
};

#[cfg(not(feature = "fused"))]
fn fused_dense(_: Tensor<5>, _: Tensor<3>) -> Tensor<3> {
    unreachable!("render rejects PlaneSampler::Fused without the `fused` feature")
}

#[cfg(not(feature = "fused"))]
fn fused_flat(_: Tensor<5>, _: Tensor<2>, _: Tensor<1, Int>) -> Tensor<2> {
    unreachable!("render rejects PlaneSampler::Fused without the `fused` feature")
}

fn on_background(acc: Accumulated, background: [f32; 3]) -> (Tensor<2>, Tensor<1>, Tensor<1>) {
    let [b, _] = acc.rgb.dims();
    let device = acc.rgb.device();
    let bg = Tensor::<1>::from_floats(background, &device).reshape([1, 3]);
    let rest = (-acc.opacity.clone() + 1.0).reshape([b, 1]);
    (acc.rgb + rest * bg, acc.opacity, acc.depth)
}

/// Stage 4a: every part rendered on its own (its samples only).
pub fn accumulate_parts(samples: &PartSamples, background: [f32; 3]) -> PartRender {
    let [p, n, s] = samples.t.dims();
    let tau = samples.sigma.clone() * samples.delta.clone();
    let acc = accumulate(
        samples.t.clone().reshape([p * n, s]),
        tau.reshape([p * n, s]),
        samples.rgb.clone().reshape([p * n, s, 3]),
    );
    let (rgb, opacity, depth) = on_background(acc, background);
    PartRender {
        rgb: rgb.reshape([p, n, 3]),
        opacity: opacity.reshape([p, n]),
        depth: depth.reshape([p, n]),
    }
}

/// Stage 4b: all parts' samples merged per ray, sorted by `t`, composited.
pub fn composite(samples: &PartSamples, background: [f32; 3]) -> CompositeRender {
    let tau = samples.sigma.clone() * samples.delta.clone();
    let acc = composite_parts(samples.t.clone(), tau, samples.rgb.clone());
    let (rgb, opacity, depth) = on_background(acc, background);
    CompositeRender { rgb, opacity, depth }
}
