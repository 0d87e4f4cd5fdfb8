//! The inverse ray transform of moving parts in tensors (supp. "Dynamic
//! parts rendering"), the differentiable counterpart of
//! `art_core::kinematics::ray_in_part`: gradients reach the axis, the pivot
//! and the dynamics `S`.

use art_core::JointKind;
use burn::tensor::{Device, Tensor};
use std::f64::consts::PI;

/// Per-part constant `[P]` masks (prismatic, revolute) from the kinds;
/// `None` (the static base) is neither.
fn kind_masks(kinds: &[Option<JointKind>], device: &Device) -> (Tensor<1>, Tensor<1>) {
    let pick = |k: JointKind| -> Vec<f32> {
        kinds.iter().map(|x| if *x == Some(k) { 1.0 } else { 0.0 }).collect()
    };
    (
        Tensor::from_floats(pick(JointKind::Prismatic).as_slice(), device),
        Tensor::from_floats(pick(JointKind::Revolute).as_slice(), device),
    )
}

/// Physical motion values `[P]` from the normalised dynamics `S [P]`
/// (supp. "Dynamic parts rendering"; `art_core::kinematics::
/// physical_from_normalised`): revolute `θ = 2π·S` radians, prismatic
/// `d = 2r·S` object units, static parts 0.
pub fn motion_values(dynamics: Tensor<1>, kinds: &[Option<JointKind>], radius: f64) -> Tensor<1> {
    let (prismatic, revolute) = kind_masks(kinds, &dynamics.device());
    dynamics * (prismatic * (2.0 * radius) + revolute * (2.0 * PI))
}

/// `R(D, φ)` `[P, 3, 3]` for unit axes `D [P, 3]` and angles `φ [P]`
/// (right-handed), by Rodrigues' formula
/// `R = cos φ·I + sin φ·[D]× + (1 − cos φ)·D Dᵀ`.
pub fn rotation_matrices(axis: Tensor<2>, angle: Tensor<1>) -> Tensor<3> {
    let [p, _] = axis.dims();
    let device = axis.device();
    let c = angle.clone().cos().reshape([p, 1, 1]);
    let s = angle.sin().reshape([p, 1, 1]);
    let x = axis.clone().narrow(1, 0, 1);
    let y = axis.clone().narrow(1, 1, 1);
    let z = axis.clone().narrow(1, 2, 1);
    let zero = Tensor::<2>::zeros([p, 1], &device);
    let row = |a: Tensor<2>, b: Tensor<2>, c: Tensor<2>| Tensor::cat(vec![a, b, c], 1);
    let cross = Tensor::stack::<3>(
        vec![
            row(zero.clone(), -z.clone(), y.clone()),
            row(z, zero.clone(), -x.clone()),
            row(-y, x, zero),
        ],
        1,
    );
    let outer = axis.clone().reshape([p, 3, 1]) * axis.reshape([p, 1, 3]);
    let eye = Tensor::<2>::eye(3, &device).reshape([1, 3, 3]);
    eye * c.clone() + cross * s + outer * (-c + 1.0)
}

/// World rays (`origins`, unit `directions` `[N, 3]`) moved inversely into
/// each part's rest frame → (`ô`, `v̂`) `[P, N, 3]`
/// (supp. "Dynamic parts rendering"):
///
/// - prismatic: `ô = o − d·D`, `v̂ = v`, with `d = 2r·S`;
/// - revolute: `ô = O + R(D, −θ)(o − O)`, `v̂ = R(D, −θ) v`, with `θ = 2π·S`;
/// - static (`None`, the base): unchanged.
///
/// The paper prints the revolute origin as `ô = o + R(D, −θ)(o − O) + O`,
/// a typo (it is not the inverse of `T_{p,t}`; at θ = 0 it gives `2o`); this
/// is the correct inverse, as in `art_core::kinematics::ray_in_part`. The
/// transforms are rigid, so the ray parameter `t` is preserved. Axes are
/// normalised again here (the model's already are), so any non-zero vector
/// is accepted. Kinds enter as constant 0/1 blends of the two transforms, so
/// one batched computation serves mixed kinds.
pub fn rays_in_parts(
    origins: Tensor<2>,
    directions: Tensor<2>,
    axis: Tensor<2>,
    pivot: Tensor<2>,
    dynamics: Tensor<1>,
    kinds: &[Option<JointKind>],
    radius: f64,
) -> (Tensor<3>, Tensor<3>) {
    let [p, _] = axis.dims();
    let [n, _] = origins.dims();
    assert_eq!(kinds.len(), p, "one kind per part");
    let device = origins.device();
    let (prismatic, revolute) = kind_masks(kinds, &device);
    let axis = axis.clone() / (axis.square().sum_dim(1) + 1e-20).sqrt();
    let value = motion_values(dynamics, kinds, radius);
    let o = origins.reshape([1, n, 3]);
    let v = directions.reshape([1, n, 3]);
    // prismatic: ô = o − d·D
    let o_prismatic = o.clone() - (axis.clone() * value.clone().reshape([p, 1])).reshape([p, 1, 3]);
    // revolute: rows of R(D, −θ) applied to row vectors: w ↦ w·Rᵀ
    let r_t = rotation_matrices(axis, -value).swap_dims(1, 2); // [P, 3, 3]
    let pivot = pivot.reshape([p, 1, 3]);
    let o_revolute = pivot.clone() + (o.clone() - pivot).matmul(r_t.clone());
    let v_revolute = v.clone().expand([p, n, 3]).matmul(r_t);
    let mp = prismatic.reshape([p, 1, 1]);
    let mr = revolute.reshape([p, 1, 1]);
    let o_hat = o.clone() + (o_prismatic - o.clone()) * mp + (o_revolute - o) * mr.clone();
    let v_hat = v.clone() + (v_revolute - v) * mr;
    (o_hat, v_hat)
}
