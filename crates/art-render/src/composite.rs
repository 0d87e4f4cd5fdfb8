//! Volume rendering quadrature: transmittance accumulation along a ray
//! (NeRF / VolSDF) and the merge of all parts' samples for the composite
//! (supp.: "merge the sampled points from all parts along each ray, sort
//! their orderings by the sampled ray distance, and apply standard alpha
//! compositing"; the paper uses nerfacc, here plain burn ops).

use burn::tensor::Tensor;

/// The accumulated values of rays.
#[derive(Debug, Clone)]
pub struct Accumulated {
    /// `Σ wᵢ cᵢ` `[B, 3]` (premultiplied, no background).
    pub rgb: Tensor<2>,
    /// `Σ wᵢ` `[B]`.
    pub opacity: Tensor<1>,
    /// `Σ wᵢ tᵢ` `[B]` (premultiplied by the opacity).
    pub depth: Tensor<1>,
}

/// Transmittance accumulation over samples ordered by `t` along dim 1:
/// `t`, `tau = σ·δ` `[B, K]`, `rgb [B, K, 3]`. With `αᵢ = 1 − exp(−τᵢ)` and
/// `Tᵢ = Πⱼ<ᵢ (1 − αⱼ) = exp(−Σⱼ<ᵢ τⱼ)` (the exclusive cumulative sum, which
/// is exact and needs no `log(1 − α + ε)`), the weights are `wᵢ = Tᵢ·αᵢ`.
pub fn accumulate(t: Tensor<2>, tau: Tensor<2>, rgb: Tensor<3>) -> Accumulated {
    let [b, _] = t.dims();
    let alpha = -(-tau.clone()).exp() + 1.0;
    let transmittance = (-(tau.clone().cumsum(1) - tau)).exp();
    let w = transmittance * alpha;
    Accumulated {
        rgb: (w.clone().unsqueeze_dim::<3>(2) * rgb).sum_dim(1).reshape([b, 3]),
        opacity: w.clone().sum_dim(1).reshape([b]),
        depth: (w * t).sum_dim(1).reshape([b]),
    }
}

/// Every part's samples `t`, `tau` `[P, N, S]`, `rgb [P, N, S, 3]` merged per
/// ray into `[N, P·S]`, sorted by `t` (argsort, then gather; the order is a
/// constant, gradients flow through the gathered values) and accumulated.
pub fn composite_parts(t: Tensor<3>, tau: Tensor<3>, rgb: Tensor<4>) -> Accumulated {
    let [p, n, s] = t.dims();
    let k = p * s;
    let t = t.swap_dims(0, 1).reshape([n, k]);
    let tau = tau.swap_dims(0, 1).reshape([n, k]);
    let rgb = rgb.swap_dims(0, 1).reshape([n, k, 3]);
    let order = t.clone().argsort(1);
    let t = t.gather(1, order.clone());
    let tau = tau.gather(1, order.clone());
    let rgb = rgb.gather(1, order.unsqueeze_dim::<3>(2).expand([n, k, 3]));
    accumulate(t, tau, rgb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    /// Against the explicit product `Tᵢ = Πⱼ<ᵢ (1 − αⱼ)`.
    #[test]
    fn accumulation_matches_the_explicit_product() {
        let dev = Device::flex();
        let t = [0.1f32, 0.4, 0.5, 0.9];
        let tau = [0.2f32, 1.5, 0.0, 3.0];
        let rgb = [[0.1f32, 0.2, 0.3], [0.9, 0.5, 0.1], [0.3, 0.3, 0.3], [0.0, 1.0, 0.5]];
        let acc = accumulate(
            Tensor::<1>::from_floats(t, &dev).reshape([1, 4]),
            Tensor::<1>::from_floats(tau, &dev).reshape([1, 4]),
            Tensor::<1>::from_floats(rgb.concat().as_slice(), &dev).reshape([1, 4, 3]),
        );
        let (mut trans, mut op, mut depth, mut col) = (1.0f32, 0.0, 0.0, [0.0f32; 3]);
        for i in 0..4 {
            let alpha = 1.0 - (-tau[i]).exp();
            let w = trans * alpha;
            op += w;
            depth += w * t[i];
            (0..3).for_each(|k| col[k] += w * rgb[i][k]);
            trans *= 1.0 - alpha;
        }
        assert!((values(acc.opacity)[0] - op).abs() < 1e-6);
        assert!((values(acc.depth)[0] - depth).abs() < 1e-6);
        for (a, b) in values(acc.rgb).iter().zip(col) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    /// The composite sorts merged samples by `t`: two interleaved parts
    /// equal one ray holding all samples in order.
    #[test]
    fn composite_sorts_interleaved_samples() {
        let dev = Device::flex();
        let t = Tensor::<1>::from_floats([0.2, 0.6, 0.1, 0.4], &dev).reshape([2, 1, 2]);
        let tau = Tensor::<1>::from_floats([0.5, 0.7, 0.3, 1.1], &dev).reshape([2, 1, 2]);
        let rgb = Tensor::<1>::from_floats([1.0, 0., 0., 0., 1., 0., 0., 0., 1., 1., 1., 0.], &dev)
            .reshape([2, 1, 2, 3]);
        let merged = composite_parts(t, tau, rgb);
        let sorted = accumulate(
            Tensor::<1>::from_floats([0.1, 0.2, 0.4, 0.6], &dev).reshape([1, 4]),
            Tensor::<1>::from_floats([0.3, 0.5, 1.1, 0.7], &dev).reshape([1, 4]),
            Tensor::<1>::from_floats([0., 0., 1., 1., 0., 0., 1., 1., 0., 0., 1., 0.], &dev)
                .reshape([1, 4, 3]),
        );
        for (a, b) in values(merged.rgb).iter().zip(values(sorted.rgb)) {
            assert!((a - b).abs() < 1e-6);
        }
        assert!((values(merged.depth)[0] - values(sorted.depth)[0]).abs() < 1e-6);
    }
}
