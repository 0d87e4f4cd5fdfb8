//! The part field: hexa-plane features (supp. Eq. for `f_{p,xy}`) decoded by
//! two small MLPs shared by all parts into an SDF (plus the sphere prior) and
//! an RGB colour (supp. "Rendering Articulated Object", after MeshLRM/LIRM).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, sigmoid, silu};
use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
use burn::tensor::{Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Hidden activation of the two field MLPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// `x·sigmoid(x)`: smooth, so the SDF has continuous normals (they are
    /// taken by finite differences) and gradient checks see no kinks. The
    /// default.
    #[default]
    Silu,
    /// `max(0, x)`, as in NeRF-style decoders; a little cheaper.
    Relu,
}

/// The shape every part's SDF starts from (the MLP adds to it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Prior {
    /// The paper's sphere `‖x − centre‖ − prior_fraction·r` (supp. Eq. for
    /// `s_p`): every part starts as a ball of radius 0.1 r, whatever its
    /// box. The prior of configurations written before [`Prior::Box`].
    Sphere,
    /// The part's box, inset by `prior_fraction` of its half-size on every
    /// axis (beyond the paper; docs/experiments.md, "A box prior"). Every
    /// part starts as its predicted box, so the field learns only how the
    /// part differs from it, and the rendering losses reach the box's
    /// centre and size through the prior. The default.
    Box,
}

/// The prior of a configuration that names none: written before the box
/// prior existed, so trained with the sphere.
fn legacy_prior() -> Prior {
    Prior::Sphere
}

/// Sizes of the [`FieldDecoder`]. The paper does not give them (it cites
/// MeshLRM/LIRM for "two small MLPs"); the defaults are ours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FieldConfig {
    /// Feature channels `C` per plane; must equal the model's
    /// `plane_channels` (default 16, the `tiny` and `small` presets).
    pub plane_channels: usize,
    /// Hidden width of both MLPs, one hidden layer each: `3C → hidden → 1`
    /// (SDF) and `3C → hidden → 3` (RGB). Default 64.
    pub hidden: usize,
    /// Hidden activation. Default [`Activation::Silu`].
    pub activation: Activation,
    /// Radius `r` of the object's bounding sphere in object units (the
    /// model's `radius`, FORMATS.md: 1). Used by the SDF prior
    /// `‖x − centre‖ − prior_fraction·r` and by the prismatic conversion
    /// `d = 2r·S`. Default 1.
    pub radius: f64,
    /// Radius of the prior sphere as a fraction of `r` (paper: 0.1); with
    /// [`Prior::Box`], the inset as a fraction of the half-size.
    pub prior_fraction: f64,
    /// The prior's shape. Default [`Prior::Box`]; a file without it reads
    /// [`Prior::Sphere`], the prior it was trained with.
    #[serde(default = "legacy_prior")]
    pub prior: Prior,
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig {
            plane_channels: 16,
            hidden: 64,
            activation: Activation::Silu,
            radius: 1.0,
            prior_fraction: 0.1,
            prior: Prior::Box,
        }
    }
}

impl FieldConfig {
    /// Channels and radius taken from the model's configuration.
    pub fn from_model(model: &art_model::ModelConfig) -> Self {
        FieldConfig {
            plane_channels: model.plane_channels,
            radius: model.radius,
            ..FieldConfig::default()
        }
    }

    /// Width of the concatenated feature vector `f_p`: `3C`.
    pub fn feature_width(&self) -> usize {
        3 * self.plane_channels
    }

    /// A freshly initialised decoder (burn's default Kaiming-uniform init).
    pub fn init(&self, device: &Device) -> FieldDecoder {
        let f = self.feature_width();
        FieldDecoder {
            sdf_hidden: LinearConfig::new(f, self.hidden).init(device),
            sdf_out: LinearConfig::new(self.hidden, 1).init(device),
            rgb_hidden: LinearConfig::new(f, self.hidden).init(device),
            rgb_out: LinearConfig::new(self.hidden, 3).init(device),
            config: self.clone(),
        }
    }
}

/// The two MLPs shared by all parts.
#[derive(Module, Debug)]
pub struct FieldDecoder {
    pub sdf_hidden: Linear,
    pub sdf_out: Linear,
    pub rgb_hidden: Linear,
    pub rgb_out: Linear,
    #[module(skip)]
    pub config: FieldConfig,
}

/// SDF and colour at a set of points of each part.
#[derive(Debug, Clone)]
pub struct FieldSample {
    /// `[P, M]`, object units.
    pub sdf: Tensor<2>,
    /// `[P, M, 3]`, in `[0, 1]`.
    pub rgb: Tensor<3>,
}

impl FieldDecoder {
    fn act<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        match self.config.activation {
            Activation::Silu => silu(x),
            Activation::Relu => relu(x),
        }
    }

    /// The SDF MLP alone: features `[.., 3C]` → `[.., 1]` (without the prior).
    pub fn sdf_mlp<const D: usize>(&self, features: Tensor<D>) -> Tensor<D> {
        self.sdf_out.forward(self.act(self.sdf_hidden.forward(features)))
    }

    /// The RGB MLP: features `[.., 3C]` → `[.., 3]`, sigmoid.
    pub fn rgb_mlp<const D: usize>(&self, features: Tensor<D>) -> Tensor<D> {
        sigmoid(self.rgb_out.forward(self.act(self.rgb_hidden.forward(features))))
    }

    /// The SDF prior `s_bias(x) = ‖x − centre‖ − 0.1r` (supp. Eq. for `s_p`;
    /// or, with [`Prior::Box`], the SDF of the inset box [`box_sdf`]),
    /// from the offsets `x − centre` `[P, M, 3]` in object units → `[P, M]`.
    /// The paper writes `‖x_p‖` "defined in the part's local space"; we
    /// measure from the box centre in object units (not in the normalised
    /// `x̂`, which would make the prior an ellipsoid scaled by the box), as
    /// `DESIGN.md` fixes it. A `1e-12` under the root keeps the gradient
    /// finite at the centre.
    ///
    /// `half`: the parts' half-sizes, `[P, 1, 3]` or one per point `[P, M,
    /// 3]` (used by [`Prior::Box`] only).
    pub fn sdf_prior(&self, offset: Tensor<3>, half: Tensor<3>) -> Tensor<2> {
        let [p, m, _] = offset.dims();
        match self.config.prior {
            Prior::Sphere => {
                let r = self.config.prior_fraction * self.config.radius;
                (offset.square().sum_dim(2) + 1e-12).sqrt().reshape([p, m]) - r
            }
            Prior::Box => box_sdf(offset, half * (1.0 - self.config.prior_fraction)),
        }
    }

    /// SDF and colour of every part at points given in each part's rest
    /// frame, object units: `points [P, M, 3]`, `planes [P, 6, C, R, R]`,
    /// `center`, `size` `[P, 3]`.
    pub fn query(
        &self,
        planes: Tensor<5>,
        center: Tensor<2>,
        size: Tensor<2>,
        points: Tensor<3>,
    ) -> FieldSample {
        let p = size.dims()[0];
        let (offset, x_hat) = normalise_points(points, center, size.clone());
        let features = query_hexaplanes(planes, x_hat);
        self.decode(features, offset, size.reshape([p, 1, 3]) * 0.5)
    }

    /// The MLP part of [`query`](Self::query): features `[P, M, 3C]` and
    /// offsets `x − centre` `[P, M, 3]` → SDF and colour.
    /// `half`: the parts' half-sizes (see [`sdf_prior`](Self::sdf_prior)).
    pub fn decode(&self, features: Tensor<3>, offset: Tensor<3>, half: Tensor<3>) -> FieldSample {
        let [p, m, _] = features.dims();
        let sdf = self.sdf_mlp(features.clone()).reshape([p, m]) + self.sdf_prior(offset, half);
        FieldSample { sdf, rgb: self.rgb_mlp(features) }
    }

    /// The SDF alone at rest-frame points (see [`query`](Self::query)).
    pub fn sdf(
        &self,
        planes: Tensor<5>,
        center: Tensor<2>,
        size: Tensor<2>,
        points: Tensor<3>,
    ) -> Tensor<2> {
        let [p, m, _] = points.dims();
        let (offset, x_hat) = normalise_points(points, center, size.clone());
        let features = query_hexaplanes(planes, x_hat);
        self.sdf_mlp(features).reshape([p, m])
            + self.sdf_prior(offset, size.reshape([p, 1, 3]) * 0.5)
    }

    /// The SDF's gradient `∇s` `[P, M, 3]` at rest-frame points `[P, M, 3]`
    /// by central differences with step `h` (object units), as the paper does
    /// after Neuralangelo ("numerically differentiating the SDF").
    /// Differentiable (six extra SDF evaluations).
    pub fn sdf_gradient(
        &self,
        planes: Tensor<5>,
        center: Tensor<2>,
        size: Tensor<2>,
        points: Tensor<3>,
        h: f64,
    ) -> Tensor<3> {
        let [p, m, _] = points.dims();
        let device = points.device();
        // all six offsets in one query: [P, 6M, 3], order +x, −x, +y, −y, +z, −z
        let mut shifted = Vec::with_capacity(6);
        for k in 0..3 {
            let mut e = [0.0f32; 3];
            e[k] = 1.0;
            let e = Tensor::<1>::from_floats(e, &device).reshape([1, 1, 3]);
            shifted.push(points.clone() + e.clone() * h);
            shifted.push(points.clone() - e * h);
        }
        let s = self.sdf(planes, center, size, Tensor::cat(shifted, 1)).reshape([p, 6, m]);
        let grad = (0..3)
            .map(|k| {
                let plus = s.clone().narrow(1, 2 * k, 1);
                let minus = s.clone().narrow(1, 2 * k + 1, 1);
                (plus - minus).reshape([p, m, 1])
            })
            .collect::<Vec<_>>();
        Tensor::cat(grad, 2) / (2.0 * h)
    }

    /// Unit normals `∇s / ‖∇s‖` `[P, M, 3]` at rest-frame points `[P, M, 3]`
    /// ([`sdf_gradient`](Self::sdf_gradient) normalised). Differentiable.
    pub fn normals(
        &self,
        planes: Tensor<5>,
        center: Tensor<2>,
        size: Tensor<2>,
        points: Tensor<3>,
        h: f64,
    ) -> Tensor<3> {
        let grad = self.sdf_gradient(planes, center, size, points, h);
        let norm = (grad.clone().square().sum_dim(2) + 1e-20).sqrt();
        grad / norm
    }
}

/// The SDF of the box of half-sizes `half` `[P, 1, 3]` centred at the
/// origin, at `offset` `[P, M, 3]` → `[P, M]`: `‖max(q, 0)‖ + min(maxᵢ qᵢ,
/// 0)` with `q = |offset| − half` (exact outside and inside). A `1e-12`
/// under the root keeps the gradient finite on the box.
pub fn box_sdf(offset: Tensor<3>, half: Tensor<3>) -> Tensor<2> {
    let [p, m, _] = offset.dims();
    let q = offset.abs() - half;
    let outside = (q.clone().clamp_min(0.0).square().sum_dim(2) + 1e-12).sqrt();
    let inside = q.max_dim(2).clamp_max(0.0);
    (outside + inside).reshape([p, m])
}

/// Rest-frame points `[P, M, 3]` → (offset `x − centre` in object units,
/// normalised box coordinates `x̂ = (x − centre)/(size/2) ∈ [-1, 1]³`)
/// (supp.: "mapped to the part's normalized local coordinates").
pub fn normalise_points(
    points: Tensor<3>,
    center: Tensor<2>,
    size: Tensor<2>,
) -> (Tensor<3>, Tensor<3>) {
    let [p, _, _] = points.dims();
    let offset = points - center.reshape([p, 1, 3]);
    let x_hat = offset.clone() / (size.reshape([p, 1, 3]) * 0.5);
    (offset, x_hat)
}

/// Bilinear sampling with corners aligned to ±1 and border padding
/// (`DESIGN.md`).
pub fn plane_sample_options() -> GridSampleOptions {
    GridSampleOptions::new(InterpolateMode::Bilinear)
        .with_padding_mode(GridSamplePaddingMode::Border)
        .with_align_corners(true)
}

/// The hexa-plane query (supp. Eq. for `f_{p,xy}`): normalised points
/// `x̂ [P, M, 3]` of each part and planes `[P, 6, C, R, R]` (order
/// `[xy+, xy−, yz+, yz−, xz+, xz−]`) → `f_p = [f_xy, f_yz, f_xz]`
/// `[P, M, 3C]`.
///
/// Pair `(u, v)` axes: xy → (x, y), yz → (y, z), xz → (x, z); `u` runs along
/// the plane columns (width), `v` along its rows (height), matching the
/// plane head (token `(i, j)` fills rows `i` (v) and columns `j` (u)). The
/// `+` plane of a pair is used where its split coordinate (z for xy, x for
/// yz, y for xz) is `≥ 0`, the `−` plane elsewhere.
///
/// Bilinear with corners aligned to ±1 and border padding, i.e. exactly
/// `grid_sample_2d(Bilinear, Border, align_corners = true)` (see
/// [`query_hexaplanes_grid_sample`], tested equal), but written as a row
/// gather from a channel-last texel table: the selected plane's four
/// corner texels are `select`ed (backward: a row scatter-add) and blended
/// with weights computed from the coordinates, so gradients reach the used
/// texels and the coordinates. Only the selected plane of each pair is
/// read: half the work of sampling both and blending.
pub fn query_hexaplanes(planes: Tensor<5>, x_hat: Tensor<3>) -> Tensor<3> {
    let [p, _, c, _, _] = planes.dims();
    let [_, m, _] = x_hat.dims();
    let device = x_hat.device();
    let part = Tensor::<1, Int>::arange(0..p as i64, &device)
        .reshape([p, 1])
        .expand([p, m])
        .reshape([p * m]);
    query_hexaplanes_flat(planes, x_hat.reshape([p * m, 3]), part).reshape([p, m, 3 * c])
}

/// The planes `[P, 6, C, R, R]` as a channel-last texel table
/// `[P·6·R·R, C]` (row `((p·6 + plane)·R + row)·R + column`), with the
/// planes' dimensions; shared by the gather and the fused samplers.
pub(crate) fn texel_table(planes: Tensor<5>) -> (Tensor<2>, [usize; 5]) {
    let dims = planes.dims();
    let [p, six, c, rh, rw] = dims;
    assert_eq!(six, 6, "planes must be [P, 6, C, R, R]");
    assert!(rh >= 2 && rw >= 2, "planes must be at least 2 × 2");
    (planes.permute([0, 1, 3, 4, 2]).reshape([p * 6 * rh * rw, c]), dims)
}

/// [`query_hexaplanes`] for a flat list of `K` points `x̂ [K, 3]`, each with
/// the index of its part `part [K]` (so different parts may have different
/// numbers of points, e.g. only the rays that meet their box) → `[K, 3C]`.
pub fn query_hexaplanes_flat(
    planes: Tensor<5>,
    x_hat: Tensor<2>,
    part: Tensor<1, Int>,
) -> Tensor<2> {
    let (table, [_, _, c, rh, rw]) = texel_table(planes);
    let [k, _] = x_hat.dims();
    let coord = |i: usize| x_hat.clone().narrow(1, i, 1); // [K, 1]
    let (x, y, z) = (coord(0), coord(1), coord(2));
    // per pair (columns xy, yz, xz): u, v and the split coordinate, [K, 3]
    let u = Tensor::cat(vec![x.clone(), y.clone(), x.clone()], 1);
    let v = Tensor::cat(vec![y.clone(), z.clone(), z.clone()], 1);
    let split = Tensor::cat(vec![z, x, y], 1);
    // plane index 2·pair + (0 for +, 1 for −), constant
    let pair = Tensor::<1, Int>::arange(0..3, &split.device()).reshape([1, 3]) * 2;
    let minus = split.lower_elem(0.0).int();
    let plane = minus + pair; // [K, 3]
                              // pixel coordinates, align_corners: −1 ↦ 0, 1 ↦ R − 1, border-clamped
    let px = ((u + 1.0) * ((rw - 1) as f64 / 2.0)).clamp(0.0, (rw - 1) as f64);
    let py = ((v + 1.0) * ((rh - 1) as f64 / 2.0)).clamp(0.0, (rh - 1) as f64);
    // lower corner, kept in [0, R − 2] so the upper one exists (at px = R − 1
    // the upper weight is 1); the floor is a constant of the backward
    let x0 = px.clone().detach().floor().clamp(0.0, (rw - 2) as f64);
    let y0 = py.clone().detach().floor().clamp(0.0, (rh - 2) as f64);
    let fx = (px - x0.clone()).reshape([k, 3, 1]);
    let fy = (py - y0.clone()).reshape([k, 3, 1]);
    let base =
        (part.reshape([k, 1]) * 6 + plane) * (rh * rw) as i64 + y0.int() * rw as i64 + x0.int();
    let gather = |offset: i64| {
        table.clone().select(0, (base.clone() + offset).reshape([k * 3])).reshape([k, 3, c])
    };
    let top = gather(0) * (-fx.clone() + 1.0) + gather(1) * fx.clone();
    let bottom = gather(rw as i64) * (-fx.clone() + 1.0) + gather(rw as i64 + 1) * fx;
    (top * (-fy.clone() + 1.0) + bottom * fy).reshape([k, 3 * c])
}

/// The reference hexa-plane query with burn's `grid_sample_2d` (bilinear,
/// border padding, corners aligned), sampling both planes of each pair and
/// blending by the sign of the split coordinate with a constant 0/1 mask.
/// Same contract and result as [`query_hexaplanes`]; kept for tests and the
/// benchmark (under autodiff burn decomposes `grid_sample_2d` into gathers
/// along the texel axis, which is several times slower backward).
pub fn query_hexaplanes_grid_sample(planes: Tensor<5>, x_hat: Tensor<3>) -> Tensor<3> {
    let [p, six, c, rh, rw] = planes.dims();
    assert_eq!(six, 6, "planes must be [P, 6, C, R, R]");
    let [_, m, _] = x_hat.dims();
    let x = x_hat.clone().narrow(2, 0, 1);
    let y = x_hat.clone().narrow(2, 1, 1);
    let z = x_hat.narrow(2, 2, 1);
    let uv = |a: &Tensor<3>, b: &Tensor<3>| Tensor::cat(vec![a.clone(), b.clone()], 2);
    // [P, 3, M, 2] → [3P, 1, M, 2]; a pair's ± planes are adjacent in the
    // head's order, so [P, 6, C, R, R] is [3P, 2C, R, R] for free
    let grid =
        Tensor::stack::<4>(vec![uv(&x, &y), uv(&y, &z), uv(&x, &z)], 1).reshape([3 * p, 1, m, 2]);
    let sampled = planes
        .reshape([3 * p, 2 * c, rh, rw])
        .grid_sample_2d(grid, plane_sample_options())
        .reshape([p, 3, 2, c, m]);
    let plus = sampled.clone().narrow(2, 0, 1).reshape([p, 3, c, m]);
    let minus = sampled.narrow(2, 1, 1).reshape([p, 3, c, m]);
    // split coordinates per pair: z, x, y → [P, 3, 1, M]
    let split = Tensor::cat(vec![z, x, y], 2).swap_dims(1, 2).reshape([p, 3, 1, m]);
    let mask = split.greater_equal_elem(0.0).float();
    let f = minus.clone() + (plus - minus) * mask; // [P, 3, C, M]
    f.permute([0, 3, 1, 2]).reshape([p, m, 3 * c])
}

/// Points per part of the eikonal term, drawn uniformly in its box, in
/// training and in `--refine`.
pub const EIKONAL_POINTS: usize = 256;

/// Central-difference step of the eikonal term's gradient (object units):
/// about a third of a texel of a 32² plane over a unit box.
pub const EIKONAL_STEP: f64 = 0.01;

/// The eikonal loss (beyond the paper; IDR, NeuS): `mean (‖∇s(x)‖ − 1)²`
/// over `points_per_part` points drawn uniformly in each part's box
/// (`center`, `size` `[P, 3]`, taken as constants: the term shapes the
/// field, not the box), with `∇s` by central differences of step `h`
/// ([`FieldDecoder::sdf_gradient`]). Without it the "SDF" need not be a
/// distance, and the sharpness of the density, `β` divided by the SDF's
/// slope, differs from point to point.
pub fn eikonal_loss(
    decoder: &FieldDecoder,
    planes: Tensor<5>,
    center: Tensor<2>,
    size: Tensor<2>,
    points_per_part: usize,
    h: f64,
    rng: &mut impl rand::Rng,
) -> Tensor<1> {
    let [p, _] = center.dims();
    let device = center.device();
    let m = points_per_part.max(1);
    let unit: Vec<f32> = (0..p * m * 3).map(|_| rng.random_range(-1.0f32..1.0)).collect();
    let unit = Tensor::<3>::from_data(TensorData::new(unit, [p, m, 3]), &device);
    let (center, size) = (center.detach(), size.detach());
    let points = center.clone().reshape([p, 1, 3]) + unit * (size.clone().reshape([p, 1, 3]) * 0.5);
    let grad = decoder.sdf_gradient(planes, center, size, points, h);
    let norm = (grad.square().sum_dim(2) + 1e-12).sqrt();
    (norm - 1.0).square().mean().reshape([1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, TensorData};

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    /// Plane `k`'s texel at (row i, column j) holds `a_k·u_j + b_k·v_i + c_k`
    /// with `u_j = −1 + 2j/(R−1)`, `v_i = −1 + 2i/(R−1)`: bilinear
    /// interpolation is exact for it, so the query must return the linear
    /// function of the right plane at the right `(u, v)`.
    #[test]
    fn query_follows_the_plane_conventions() {
        let dev = Device::flex();
        let r = 5;
        let coef = |k: usize| (0.3 + k as f32, -0.7 + 0.5 * k as f32, 10.0 * k as f32);
        let mut texels = vec![];
        for k in 0..6 {
            let (a, b, c) = coef(k);
            for i in 0..r {
                for j in 0..r {
                    let (u, v) = (
                        -1.0 + 2.0 * j as f32 / (r - 1) as f32,
                        -1.0 + 2.0 * i as f32 / (r - 1) as f32,
                    );
                    texels.push(a * u + b * v + c);
                }
            }
        }
        let planes = Tensor::<5>::from_data(TensorData::new(texels, [1, 6, 1, r, r]), &dev);
        let pts: [[f32; 3]; 5] = [
            [0.3, -0.6, 0.2],
            [-0.45, 0.1, -0.8],
            [0.9, 0.95, -0.05],
            [-0.2, -0.3, 0.7],
            [0.0, 0.0, 0.0],
        ];
        let x_hat = Tensor::<3>::from_data(TensorData::new(pts.concat(), [1, 5, 3]), &dev);
        for f in [
            values(query_hexaplanes(planes.clone(), x_hat.clone())),
            values(query_hexaplanes_grid_sample(planes.clone(), x_hat.clone())),
        ] {
            for (q, got) in pts.iter().zip(f.chunks(3)) {
                let [x, y, z] = *q;
                let eval = |k: usize, u: f32, v: f32| {
                    let (a, b, c) = coef(k);
                    a * u + b * v + c
                };
                let expect = [
                    eval(if z >= 0.0 { 0 } else { 1 }, x, y),
                    eval(if x >= 0.0 { 2 } else { 3 }, y, z),
                    eval(if y >= 0.0 { 4 } else { 5 }, x, z),
                ];
                for k in 0..3 {
                    assert!((got[k] - expect[k]).abs() < 1e-4, "{q:?}: {got:?} vs {expect:?}");
                }
            }
        }
    }

    /// The gather implementation equals burn's `grid_sample_2d` reference,
    /// values and gradients (planes and coordinates), also outside [-1, 1]
    /// (border padding).
    #[test]
    fn gather_query_equals_grid_sample_reference() {
        let dev = Device::flex().autodiff();
        dev.seed(4);
        let planes = Tensor::<5>::random([2, 6, 3, 7, 6], Distribution::Normal(0.0, 1.0), &dev);
        let x_hat = Tensor::<3>::random([2, 50, 3], Distribution::Uniform(-1.2, 1.2), &dev);
        let w = Tensor::<3>::random([2, 50, 9], Distribution::Normal(0.0, 1.0), &dev);
        let run = |f: fn(Tensor<5>, Tensor<3>) -> Tensor<3>| {
            let (pl, x) =
                (planes.clone().detach().require_grad(), x_hat.clone().detach().require_grad());
            let out = f(pl.clone(), x.clone());
            let grads = (out.clone() * w.clone()).sum().backward();
            (
                values(out),
                values(pl.grad(&grads).expect("planes")),
                values(x.grad(&grads).expect("x")),
            )
        };
        let (a, b) = (run(query_hexaplanes), run(query_hexaplanes_grid_sample));
        let close = |p: &[f32], q: &[f32], what: &str| {
            let d = p.iter().zip(q).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
            assert!(d < 1e-4, "{what}: max difference {d}");
        };
        close(&a.0, &b.0, "values");
        close(&a.1, &b.1, "plane gradients");
        close(&a.2, &b.2, "coordinate gradients");
    }

    /// The box SDF against hand-computed distances: inside (the nearest
    /// face), on a face, beyond a face, a edge and a corner.
    #[test]
    fn box_sdf_of_hand_computed_points() {
        let dev = Device::flex();
        let half =
            Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.5, 0.25], [1, 1, 3]), &dev);
        let pts = [
            [0.0f32, 0.0, 0.0], // inside: −0.25 (the z faces)
            [0.5, 0.2, 0.0],    // inside: −0.25 (z faces at 0.25, y at 0.3 away)
            [1.0, 0.0, 0.0],    // on the +x face
            [1.5, 0.0, 0.0],    // 0.5 beyond +x
            [1.3, 0.9, 0.0],    // beyond the x–y edge: hypot(0.3, 0.4) = 0.5
            [2.0, 1.5, 1.25],   // beyond the corner: ‖(1, 1, 1)‖
        ];
        let want = [-0.25f32, -0.25, 0.0, 0.5, 0.5, 3f32.sqrt()];
        let offset = Tensor::<3>::from_data(
            TensorData::new(pts.iter().flatten().copied().collect::<Vec<_>>(), [1, 6, 3]),
            &dev,
        );
        let got = values(box_sdf(offset, half));
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-5, "box SDF {got:?}, want {want:?}");
        }
    }

    /// The box prior's gradients with respect to the offsets and the box's
    /// half-sizes (the rendering loss reaches the box through them) match
    /// central differences, away from the box's kinks.
    #[test]
    fn box_sdf_gradients_match_finite_differences() {
        let dev = Device::flex().autodiff();
        let offsets = vec![0.3f32, -0.1, 0.05, 1.4, 0.2, -0.1, -1.3, 0.8, 0.4, 0.1, 0.6, -0.9];
        let halves = vec![1.0f32, 0.5, 0.25];
        let eval = |o: &[f32], h: &[f32]| -> f32 {
            let o = Tensor::<3>::from_data(TensorData::new(o.to_vec(), [1, 4, 3]), &dev);
            let h = Tensor::<3>::from_data(TensorData::new(h.to_vec(), [1, 1, 3]), &dev);
            box_sdf(o, h).sum().into_scalar::<f32>()
        };
        let o = Tensor::<3>::from_data(TensorData::new(offsets.clone(), [1, 4, 3]), &dev)
            .require_grad();
        let h =
            Tensor::<3>::from_data(TensorData::new(halves.clone(), [1, 1, 3]), &dev).require_grad();
        let grads = box_sdf(o.clone(), h.clone()).sum().backward();
        let (go, gh) =
            (values(o.grad(&grads).expect("offset")), values(h.grad(&grads).expect("half")));
        let eps = 1e-3f32;
        for i in 0..offsets.len() {
            let (mut a, mut b) = (offsets.clone(), offsets.clone());
            a[i] += eps;
            b[i] -= eps;
            let fd = (eval(&a, &halves) - eval(&b, &halves)) / (2.0 * eps);
            assert!((fd - go[i]).abs() < 2e-3, "offset {i}: analytic {} vs FD {fd}", go[i]);
        }
        for i in 0..3 {
            let (mut a, mut b) = (halves.clone(), halves.clone());
            a[i] += eps;
            b[i] -= eps;
            let fd = (eval(&offsets, &a) - eval(&offsets, &b)) / (2.0 * eps);
            assert!((fd - gh[i]).abs() < 2e-3, "half {i}: analytic {} vs FD {fd}", gh[i]);
        }
    }
}
