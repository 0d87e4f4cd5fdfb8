//! One part's field evaluated on the host, forward only, for meshing: the
//! same function as `FieldDecoder::sdf` / `FieldDecoder::query` (hexa-plane
//! lookup, the two MLPs, the sphere prior; DESIGN.md's conventions), but
//! cheaper per point.
//!
//! The hidden layer of each MLP is linear in the features, and the features
//! are bilinear blends of plane texels, so the layer can be moved in front
//! of the blend: every texel of a pair's planes is multiplied once by that
//! pair's rows of the hidden weight (`[C] → [hidden]`), and a point then
//! blends the 4 projected texels of each of its 3 planes (`3·4·hidden`
//! multiply-adds instead of `3C·hidden + 3·4·C`, a quarter for `C = 16`).
//! The activation, the output layer and the sphere prior follow per point,
//! in plain loops that vectorise (a polynomial `exp`). Through burn every
//! step of the query is a pass over a tensor of its own (the gathers, the
//! blend, the activation, the `hidden → 1` layer); those passes, not the
//! arithmetic, dominated meshing.
//!
//! The values equal burn's up to float rounding (different summation
//! order; `exp` is accurate to a few ulp): tested below.

use art_render::{Activation, FieldDecoder, Prior};
use burn::nn::Linear;
use burn::tensor::Tensor;

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

/// A linear layer's weight `[in, out]` (row-major) and bias `[out]`.
fn linear(l: &Linear) -> (Vec<f32>, Vec<f32>) {
    let [_, out] = l.weight.val().dims();
    let bias = l.bias.as_ref().map_or_else(|| vec![0.0; out], |b| host(b.val()));
    (host(l.weight.val()), bias)
}

/// One MLP (`3C → hidden → out`) with its hidden layer folded into the
/// texels.
#[derive(Debug, Clone)]
struct Folded {
    /// `[6·H·W, hidden]`: texel `(plane, row, col)` times the hidden weight
    /// rows of the plane's pair.
    texels: Vec<f32>,
    bias: Vec<f32>,
    /// Output layer `[out, hidden]` (transposed: a row per output) + bias.
    out_w: Vec<f32>,
    out_b: Vec<f32>,
}

impl Folded {
    fn new(table: &[f32], channels: usize, hidden: &Linear, output: &Linear) -> Self {
        let (w1, bias) = linear(hidden);
        let n = bias.len();
        let texels_per_plane = table.len() / channels / 6;
        let mut texels = vec![0f32; table.len() / channels * n];
        for (t, (src, dst)) in
            table.chunks_exact(channels).zip(texels.chunks_exact_mut(n)).enumerate()
        {
            let pair = t / texels_per_plane / 2;
            for (ch, &v) in src.iter().enumerate() {
                let row = &w1[(pair * channels + ch) * n..(pair * channels + ch + 1) * n];
                for (d, w) in dst.iter_mut().zip(row) {
                    *d += v * w;
                }
            }
        }
        let (w2, out_b) = linear(output);
        let out = out_b.len();
        let out_w = (0..out * n).map(|i| w2[out * (i % n) + i / n]).collect();
        Folded { texels, bias, out_w, out_b }
    }

    fn hidden(&self) -> usize {
        self.bias.len()
    }
}

/// The SDF prior of one part on the host: the sphere's radius, or the
/// inset box's half-sizes (object units).
#[derive(Debug, Clone, Copy)]
enum HostPrior {
    Sphere(f32),
    Box([f32; 3]),
}

/// One part's field on the host.
#[derive(Debug, Clone)]
pub struct HostField {
    height: usize,
    width: usize,
    center: [f32; 3],
    half: [f32; 3],
    prior: HostPrior,
    activation: Activation,
    sdf: Folded,
    rgb: Folded,
}

/// Where a point reads the planes: per pair, the index of the lower corner
/// texel and the bilinear fractions.
type Lookup = [(usize, f32, f32); 3];

impl HostField {
    /// Part `k` of planes `[P, 6, C, R, R]` with boxes `center`, `size`
    /// `[P, 3]`, decoded by `decoder`.
    pub fn new(
        decoder: &FieldDecoder,
        planes: &Tensor<5>,
        center: &Tensor<2>,
        size: &Tensor<2>,
        k: usize,
    ) -> Self {
        let [_, six, c, h, w] = planes.dims();
        assert!(six == 6 && h >= 2 && w >= 2, "planes must be [P, 6, C, R, R] with R ≥ 2");
        let table =
            host(planes.clone().narrow(0, k, 1).permute([0, 1, 3, 4, 2]).reshape([6 * h * w * c]));
        let c3 = host(center.clone().narrow(0, k, 1).reshape([3]));
        let s3 = host(size.clone().narrow(0, k, 1).reshape([3]));
        let cfg = &decoder.config;
        HostField {
            height: h,
            width: w,
            center: [c3[0], c3[1], c3[2]],
            half: [s3[0] * 0.5, s3[1] * 0.5, s3[2] * 0.5],
            prior: match cfg.prior {
                Prior::Sphere => HostPrior::Sphere((cfg.prior_fraction * cfg.radius) as f32),
                Prior::Box => {
                    let inset = (1.0 - cfg.prior_fraction) as f32;
                    HostPrior::Box(std::array::from_fn(|a| s3[a] * 0.5 * inset))
                }
            },
            activation: cfg.activation,
            sdf: Folded::new(&table, c, &decoder.sdf_hidden, &decoder.sdf_out),
            rgb: Folded::new(&table, c, &decoder.rgb_hidden, &decoder.rgb_out),
        }
    }

    /// The plane lookup of a point (object units, the part's rest frame),
    /// as `art_render::field::query_hexaplanes_flat`: normalised box
    /// coordinates, pairs xy, yz, xz with split coordinates z, x, y (the
    /// `−` plane where it is negative), corners aligned, border-clamped.
    fn lookup(&self, p: &[f32; 3]) -> Lookup {
        let (h, w) = (self.height, self.width);
        let (sx, sy) = (((w - 1) as f64 / 2.0) as f32, ((h - 1) as f64 / 2.0) as f32);
        let x: [f32; 3] = std::array::from_fn(|a| (p[a] - self.center[a]) / self.half[a]);
        let pairs = [(x[0], x[1], x[2]), (x[1], x[2], x[0]), (x[0], x[2], x[1])];
        std::array::from_fn(|pair| {
            let (u, v, split) = pairs[pair];
            let plane = 2 * pair + usize::from(split < 0.0);
            let px = ((u + 1.0) * sx).clamp(0.0, (w - 1) as f32);
            let py = ((v + 1.0) * sy).clamp(0.0, (h - 1) as f32);
            // px, py ≥ 0 (NaN clamps to 0): truncation is the floor
            let x0 = (px as usize).min(w - 2);
            let y0 = (py as usize).min(h - 2);
            ((plane * h + y0) * w + x0, px - x0 as f32, py - y0 as f32)
        })
    }

    /// The MLP's hidden activations at a point into `out` `[hidden]`.
    fn hidden(&self, mlp: &Folded, at: &Lookup, out: &mut [f32]) {
        let n = mlp.hidden();
        let w = self.width;
        out.copy_from_slice(&mlp.bias);
        for &(base, fx, fy) in at {
            let weights = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
            for (corner, wt) in [base, base + 1, base + w, base + w + 1].into_iter().zip(weights) {
                let row = &mlp.texels[corner * n..(corner + 1) * n];
                for (o, t) in out.iter_mut().zip(row) {
                    *o += wt * t;
                }
            }
        }
        match self.activation {
            Activation::Silu => out.iter_mut().for_each(|v| *v /= 1.0 + exp(-*v)),
            Activation::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
        }
    }

    /// Signed distances at the points (the part's rest frame, object
    /// units), as `FieldDecoder::sdf`; on all cores for large batches.
    pub fn sdf(&self, points: &[[f32; 3]]) -> Vec<f32> {
        in_parallel(points, |chunk| self.sdf_serial(chunk))
    }

    /// Colours in [0, 1] at the points, as `FieldDecoder::query(..).rgb`;
    /// on all cores for large batches.
    pub fn rgb(&self, points: &[[f32; 3]]) -> Vec<[f32; 3]> {
        in_parallel(points, |chunk| self.rgb_serial(chunk))
    }

    /// The SDF prior at offset `d` from the box centre, as
    /// `FieldDecoder::sdf_prior`.
    fn prior_at(&self, d: [f32; 3]) -> f32 {
        match self.prior {
            HostPrior::Sphere(r) => (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 1e-12).sqrt() - r,
            HostPrior::Box(half) => {
                let q: [f32; 3] = std::array::from_fn(|a| d[a].abs() - half[a]);
                let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f32>() + 1e-12;
                outside.sqrt() + q[0].max(q[1]).max(q[2]).min(0.0)
            }
        }
    }

    fn sdf_serial(&self, points: &[[f32; 3]]) -> Vec<f32> {
        let mut h = vec![0f32; self.sdf.hidden()];
        points
            .iter()
            .map(|p| {
                self.hidden(&self.sdf, &self.lookup(p), &mut h);
                let mlp = dot(&h, &self.sdf.out_w) + self.sdf.out_b[0];
                let d: [f32; 3] = std::array::from_fn(|a| p[a] - self.center[a]);
                mlp + self.prior_at(d)
            })
            .collect()
    }

    fn rgb_serial(&self, points: &[[f32; 3]]) -> Vec<[f32; 3]> {
        let n = self.rgb.hidden();
        let mut h = vec![0f32; n];
        points
            .iter()
            .map(|p| {
                self.hidden(&self.rgb, &self.lookup(p), &mut h);
                std::array::from_fn(|o| {
                    let w = &self.rgb.out_w[o * n..(o + 1) * n];
                    1.0 / (1.0 + exp(-(dot(&h, w) + self.rgb.out_b[o])))
                })
            })
            .collect()
    }
}

/// Points per thread below which a batch is evaluated on the calling thread.
const MIN_POINTS_PER_THREAD: usize = 4096;

/// `f` over the points, split into one contiguous run per core (scoped
/// threads; no pool is kept), concatenated in order.
fn in_parallel<T: Send>(points: &[[f32; 3]], f: impl Fn(&[[f32; 3]]) -> Vec<T> + Sync) -> Vec<T> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cores.min(points.len() / MIN_POINTS_PER_THREAD).max(1);
    if threads == 1 {
        return f(points);
    }
    let chunk = points.len().div_ceil(threads);
    std::thread::scope(|s| {
        let f = &f;
        let handles: Vec<_> = points.chunks(chunk).skip(1).map(|c| s.spawn(move || f(c))).collect();
        let mut out = f(&points[..chunk]);
        for h in handles {
            out.extend(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
        out
    })
}

/// `e^x` in `f32` without a library call or a rounding instruction, so that
/// loops over it vectorise (also with only SSE2): `x = n·ln 2 + r`,
/// `|r| ≤ ln 2 / 2`, `e^r` by a degree-6 Taylor polynomial (relative error
/// below 2·10⁻⁷ there), `2^n` through the exponent bits; `n` is rounded by
/// adding and subtracting `1.5·2²³`. Inputs are clamped to `[-87, 88]` (the
/// result stays finite and normal; `silu` and `sigmoid` saturate long
/// before).
#[inline]
fn exp(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const MAGIC: f32 = 12_582_912.0; // 1.5·2²³: x + MAGIC rounds x to an integer
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // the low mantissa bits of t hold n (offset by MAGIC's 0x4B40_0000)
    let k = t.to_bits().wrapping_sub(0x4B40_0000);
    p * f32::from_bits(k.wrapping_add(127) << 23)
}

/// `Σ a[i]·b[i]` with 8 partial sums (so that it vectorises).
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ac.zip(bc) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_render::FieldConfig;
    use burn::tensor::{Device, Distribution, TensorData};

    #[test]
    fn exp_is_accurate() {
        let mut worst = 0f64;
        for i in -8700..=8800 {
            let x = i as f32 / 100.0;
            let e = (x as f64).exp();
            worst = worst.max(((exp(x) as f64 - e) / e).abs());
        }
        assert!(worst < 5e-7, "{worst}");
    }

    #[test]
    fn host_field_equals_the_decoder() {
        let dev = Device::flex();
        use art_render::field::Prior;
        let drawn: Vec<_> = crate::seeded(&dev, 3, || {
            [
                (Activation::Silu, Prior::Sphere),
                (Activation::Relu, Prior::Sphere),
                (Activation::Silu, Prior::Box),
            ]
            .map(|(activation, prior)| {
                let cfg = FieldConfig { activation, prior, ..Default::default() };
                let normal = Distribution::Normal(0.0, 1.0);
                (
                    activation,
                    {
                        let decoder = cfg.init(&dev);
                        art_model::materialise(&decoder);
                        decoder
                    },
                    Tensor::<5>::random([3, 6, 16, 9, 7], normal, &dev),
                    Tensor::<2>::random([3, 3], Distribution::Uniform(-0.3, 0.3), &dev),
                    Tensor::<2>::random([3, 3], Distribution::Uniform(0.2, 1.0), &dev),
                )
            })
            .into()
        });
        for (activation, decoder, planes, center, size) in drawn {
            let k = 1;
            let m = 500;
            // inside the box and beyond it (border padding)
            let pts: Vec<[f32; 3]> = (0..m)
                .map(|i| {
                    let t = i as f32 / m as f32;
                    [(t * 37.0).sin() * 0.7, (t * 53.0).cos() * 0.6, t * 1.4 - 0.7]
                })
                .collect();
            let field = HostField::new(&decoder, &planes, &center, &size, k);
            let flat: Vec<f32> = pts.iter().flatten().copied().collect();
            let points = Tensor::<3>::from_data(TensorData::new(flat, [1, m, 3]), &dev);
            let (pl, c, s) = (
                planes.clone().narrow(0, k, 1),
                center.clone().narrow(0, k, 1),
                size.clone().narrow(0, k, 1),
            );
            let want = decoder.query(pl, c, s, points);
            let close = |a: &[f32], b: &[f32], what: &str| {
                let d = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
                assert!(d < 2e-5, "{activation:?} {what}: max difference {d}");
            };
            close(&field.sdf(&pts), &host(want.sdf), "sdf");
            let rgb: Vec<f32> = field.rgb(&pts).into_iter().flatten().collect();
            close(&rgb, &host(want.rgb), "rgb");
            assert!(field.sdf(&[]).is_empty() && field.rgb(&[]).is_empty());
        }
    }
}
