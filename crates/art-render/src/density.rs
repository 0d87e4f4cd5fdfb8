//! SDF → volume density (VolSDF, supp. Eq. (S3)).

use burn::tensor::Tensor;

/// VolSDF's density `σ(s) = (1/β)·Ψ_β(−s)`, with `Ψ_β` the CDF of the
/// zero-mean Laplace distribution of scale `β`:
///
/// - `s ≥ 0` (outside): `σ = (1/β)·½·exp(−s/β)`;
/// - `s < 0` (inside): `σ = (1/β)·(1 − ½·exp(s/β))`.
///
/// The paper's supp. Eq. (S3) prints `½·exp(−s/β)` and `1 − ½·exp(−s/β)`:
/// it drops VolSDF's factor `1/β` (without it the density inside a solid
/// would stay at 1 however small β, and annealing `1/β` would not sharpen
/// anything), and the second branch has a sign typo (`exp(−s/β)` grows
/// without bound for `s < 0`, giving a negative density). We follow VolSDF
/// (Yariv et al. 2021, Eq. 2–3), as `DESIGN.md` fixes it.
///
/// Written branch-free as `σ = ((1 − m) + e·(2m − 1)) / β` with
/// `e = ½·exp(−|s|/β)` and the constant mask `m = [s ≥ 0]`, so the gradient
/// w.r.t. `s` is the exact derivative on both sides (σ is C¹ at `s = 0`).
pub fn density<const D: usize>(sdf: Tensor<D>, beta: f64) -> Tensor<D> {
    assert!(beta > 0.0, "β must be positive, got {beta}");
    let outside = sdf.clone().greater_equal_elem(0.0).float();
    let e = (sdf.abs() * (-1.0 / beta)).exp() * 0.5;
    ((outside.clone() * (-1.0) + 1.0) + e * (outside * 2.0 - 1.0)) / beta
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    #[test]
    fn density_is_volsdf_laplace_cdf() {
        let dev = Device::flex();
        let beta = 0.05;
        let s: [f64; 7] = [-1.0, -0.1, -0.01, 0.0, 0.01, 0.1, 1.0];
        let got: Vec<f32> =
            density(Tensor::<1>::from_floats(s, &dev), beta).into_data().iter::<f32>().collect();
        for (s, g) in s.iter().zip(&got) {
            let expect =
                if *s >= 0.0 { 0.5 * (-s / beta).exp() } else { 1.0 - 0.5 * (s / beta).exp() }
                    / beta;
            assert!(
                (*g as f64 - expect).abs() < 1e-4 * expect.max(1.0),
                "σ({s}) = {g}, expected {expect}"
            );
        }
        // σ(0) = 1/(2β); deep inside → 1/β; far outside → 0
        assert!((got[3] as f64 - 10.0).abs() < 1e-5);
        assert!((got[0] as f64 - 20.0).abs() < 1e-4 && got[6] < 1e-6);
    }
}
