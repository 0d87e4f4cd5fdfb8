//! Ray–box intersection with each part's rest-state box and the samples on
//! the valid segment (supp.: "intersect the ray with the part's
//! axis-aligned bounding box and sample 3D points along the valid ray
//! segment").

pub use crate::importance::Sampling;
use crate::importance::SegmentPositions;
use burn::tensor::{Tensor, TensorData};

/// Directions whose component is smaller than this in magnitude are
/// replaced by it (sign kept) before the slab division.
const MIN_DIRECTION: f64 = 1e-9;

/// Slab test of rays (`origins`, `directions` `[P, N, 3]`, one ray set per
/// part, in its rest frame) against each part's box (`center`, `size`
/// `[P, 3]`) → (`t_near`, `t_far`, `hit`) `[P, N]`, the segment clipped to
/// `t ≥ near`. `hit` is the constant 0/1 mask of rays that meet the box
/// (`t_far > t_near`); `t_near`, `t_far` are differentiable w.r.t. the box
/// and the rays (through the min/max of the slab planes) but meaningful
/// only where `hit` is 1. Mirrors `art_core::Aabb::intersect_ray`.
pub fn intersect_boxes(
    origins: Tensor<3>,
    directions: Tensor<3>,
    center: Tensor<2>,
    size: Tensor<2>,
    near: f64,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let [p, n, _] = origins.dims();
    let center = center.reshape([p, 1, 3]);
    let half = size.reshape([p, 1, 3]) * 0.5;
    let lo = center.clone() - half.clone();
    let hi = center + half;
    let small = directions.clone().abs().lower_elem(MIN_DIRECTION);
    let signed_min =
        directions.clone().greater_equal_elem(0.0).float() * (2.0 * MIN_DIRECTION) - MIN_DIRECTION;
    let inv = directions.mask_where(small, signed_min).recip();
    let t_lo = (lo - origins.clone()) * inv.clone();
    let t_hi = (hi - origins) * inv;
    let t_enter = t_lo.clone().min_pair(t_hi.clone()).max_dim(2).reshape([p, n]);
    let t_exit = t_lo.max_pair(t_hi).min_dim(2).reshape([p, n]);
    let t_near = t_enter.clamp_min(near);
    let hit = t_exit.clone().greater(t_near.clone()).float();
    (t_near, t_exit, hit)
}

/// Samples at given positions of each segment (fractions `u` of
/// `[t_near, t_far]` `[P, N]`, each with the width of its interval; see
/// [`crate::importance`]) → `t = t_near + u·L` and `δ = width·L` `[P, N, K]`
/// with `L = (t_far − t_near)·hit`, differentiable in `t_near` and `t_far`;
/// missed pairs get `t = 0`, `δ = 0` (so they add nothing, α = 0, and stay
/// finite).
pub fn segment_samples(
    t_near: Tensor<2>,
    t_far: Tensor<2>,
    hit: Tensor<2>,
    positions: &SegmentPositions,
) -> (Tensor<3>, Tensor<3>) {
    let [p, n] = t_near.dims();
    let k = positions.count;
    assert_eq!(positions.pairs, p * n, "one set of positions per ray–part pair");
    let device = t_near.device();
    let start = (t_near.clone() * hit.clone()).reshape([p, n, 1]);
    let length = ((t_far - t_near) * hit).reshape([p, n, 1]);
    let table = |v: &[f32]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [p, n, k]), &device);
    let t = start + length.clone() * table(&positions.u);
    let delta = length * table(&positions.width);
    (t, delta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::importance::uniform_positions;
    use art_core::{Aabb, Ray, Vec3};
    use burn::tensor::Device;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    /// The tensor slab test agrees with `art_core::Aabb::intersect_ray`
    /// (whose `t_near` may be negative: clipped at `near = 0` here).
    #[test]
    fn slab_test_matches_core_boxes() {
        let dev = Device::flex();
        let b = Aabb { center: Vec3::new(0.1, -0.2, 0.05), size: Vec3::new(0.6, 0.4, 0.8) };
        let mut rays = vec![];
        for i in 0..60 {
            let a = i as f64 * 0.37;
            let o = Vec3::new(1.5 * a.cos(), 1.5 * (1.3 * a).sin(), 0.2 * (i % 5) as f64 - 0.4);
            let target =
                Vec3::new(0.3 * (2.1 * a).sin(), 0.25 * a.cos() - 0.2, 0.3 * (0.7 * a).cos());
            rays.push(Ray::new(o, (target - o).normalize()));
        }
        rays.push(Ray::new(Vec3::new(0.1, -0.2, 0.0), Vec3::new(0.0, 0.0, 1.0))); // from inside
        rays.push(Ray::new(Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0))); // axis-parallel miss
        let n = rays.len();
        let flat = |f: &dyn Fn(&Ray) -> Vec3| -> Tensor<3> {
            let v: Vec<f32> = rays
                .iter()
                .flat_map(|r| f(r).iter().map(|&x| x as f32).collect::<Vec<_>>())
                .collect();
            Tensor::<1>::from_floats(v.as_slice(), &dev).reshape([1, n, 3])
        };
        let (o, d) = (flat(&|r| r.origin), flat(&|r| r.direction));
        let center = Tensor::<2>::from_floats([[0.1, -0.2, 0.05]], &dev);
        let size = Tensor::<2>::from_floats([[0.6, 0.4, 0.8]], &dev);
        let (t0, t1, hit) = intersect_boxes(o, d, center, size, 0.0);
        let (t0, t1, hit) = (values(t0), values(t1), values(hit));
        let mut hits = 0;
        for (i, r) in rays.iter().enumerate() {
            match b.intersect_ray(r) {
                Some((a, z)) if z > a.max(0.0) + 1e-6 => {
                    hits += 1;
                    assert_eq!(hit[i], 1.0, "ray {i}");
                    assert!(
                        (t0[i] as f64 - a.max(0.0)).abs() < 1e-5 && (t1[i] as f64 - z).abs() < 1e-5,
                        "ray {i}"
                    );
                }
                Some(_) => {}
                None => assert_eq!(hit[i], 0.0, "ray {i}"),
            }
        }
        assert!(hits > 10 && hits < n - 5, "{hits} of {n}");
    }

    #[test]
    fn strata_cover_the_segment() {
        let dev = Device::flex();
        let t0 = Tensor::<2>::from_floats([[1.0, 2.0]], &dev);
        let t1 = Tensor::<2>::from_floats([[3.0, 5.0]], &dev);
        let hit = Tensor::<2>::from_floats([[1.0, 0.0]], &dev);
        let strata = |sampling| uniform_positions(2, 4, sampling);
        let (t, d) =
            segment_samples(t0.clone(), t1.clone(), hit.clone(), &strata(Sampling::Midpoint));
        assert_eq!(values(t), [1.25, 1.75, 2.25, 2.75, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(values(d), [0.5, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0]);
        let (t, _) = segment_samples(t0, t1, hit, &strata(Sampling::Stratified { seed: 3 }));
        let t = values(t);
        for k in 0..4 {
            assert!(t[k] >= 1.0 + 0.5 * k as f32 && t[k] < 1.5 + 0.5 * k as f32, "{t:?}");
        }
    }
}
