//! The fused CPU hexa-plane query (feature `fused`): the whole lookup —
//! corner indices, bilinear weights, the `±` plane choice, the blend — in
//! one pass per sample, with a hand-written backward (one pass, scatter-add
//! into the texel table and the coordinate gradient), through burn's
//! backend-extension mechanism: the operation is a trait implemented for
//! the `Flex` backend (the kernels in [`kernel`] and [`kernel_bwd`], forward
//! and backward side by side) and for `Autodiff<B>`, where it registers its
//! backward step. Same contract and results as
//! [`crate::field::query_hexaplanes`] (tested: values and gradients, and
//! finite differences in `f64`). CPU (`flex`) devices only.

pub mod kernel;
pub mod kernel_bwd;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex};
use burn::tensor::{DType, Int, Tensor, TensorData};
use kernel::{Geometry, Real};

/// The fused query as a backend operation: `table [P·6·H·W, C]` (the planes
/// channel-last), `x_hat [K, 3]`, `part [K]` → features `[K, 3C]`.
#[backend_extension(Flex, Autodiff)]
pub trait FusedHexaPlaneOps: Backend {
    fn fused_hexaplane_query(
        table: FloatTensor<Self>,
        x_hat: FloatTensor<Self>,
        part: IntTensor<Self>,
        height: usize,
        width: usize,
    ) -> FloatTensor<Self>;
}

/// The backward of [`FusedHexaPlaneOps`] on a concrete backend:
/// `(∂L/∂table, ∂L/∂x̂)` from `∂L/∂out`. Not an extension itself: only the
/// autodiff step calls it, on the inner backend.
pub trait FusedHexaPlaneBackward: Backend {
    fn fused_hexaplane_query_backward(
        table: FloatTensor<Self>,
        x_hat: FloatTensor<Self>,
        part: IntTensor<Self>,
        grad: FloatTensor<Self>,
        height: usize,
        width: usize,
    ) -> (FloatTensor<Self>, FloatTensor<Self>);
}

fn host<T: Real + burn::tensor::Element>(t: &FlexTensor) -> Vec<T> {
    t.clone().into_data().try_into_vec::<T>().expect("fused hexa-plane query: tensor dtype")
}

fn parts_of(part: &FlexTensor) -> Vec<usize> {
    let data = part.clone().into_data();
    match part.dtype() {
        DType::I32 => data.iter::<i32>().map(|p| p as usize).collect(),
        DType::I64 => data.iter::<i64>().map(|p| p as usize).collect(),
        other => panic!("fused hexa-plane query: part indices of dtype {other:?}"),
    }
}

fn geometry(table: &FlexTensor, height: usize, width: usize) -> Geometry {
    let shape = table.layout().shape();
    Geometry { channels: shape[1], height, width }
}

impl FusedHexaPlaneOps for Flex {
    fn fused_hexaplane_query(
        table: FlexTensor,
        x_hat: FlexTensor,
        part: FlexTensor,
        height: usize,
        width: usize,
    ) -> FlexTensor {
        let g = geometry(&table, height, width);
        let part = parts_of(&part);
        let k = part.len();
        let shape = [k, 3 * g.channels];
        match table.dtype() {
            DType::F32 => FlexTensor::from_data(TensorData::new(
                kernel::forward(&host::<f32>(&table), &host::<f32>(&x_hat), &part, &g),
                shape,
            )),
            DType::F64 => FlexTensor::from_data(TensorData::new(
                kernel::forward(&host::<f64>(&table), &host::<f64>(&x_hat), &part, &g),
                shape,
            )),
            other => panic!("fused hexa-plane query: dtype {other:?}"),
        }
    }
}

impl FusedHexaPlaneBackward for Flex {
    fn fused_hexaplane_query_backward(
        table: FlexTensor,
        x_hat: FlexTensor,
        part: FlexTensor,
        grad: FlexTensor,
        height: usize,
        width: usize,
    ) -> (FlexTensor, FlexTensor) {
        let g = geometry(&table, height, width);
        let part = parts_of(&part);
        let table_shape = [table.layout().shape()[0], g.channels];
        let x_shape = [part.len(), 3];
        macro_rules! run {
            ($t:ty) => {{
                let (gt, gx) = kernel_bwd::backward(
                    &host::<$t>(&table),
                    &host::<$t>(&x_hat),
                    &part,
                    &host::<$t>(&grad),
                    &g,
                );
                (
                    FlexTensor::from_data(TensorData::new(gt, table_shape)),
                    FlexTensor::from_data(TensorData::new(gx, x_shape)),
                )
            }};
        }
        match table.dtype() {
            DType::F32 => run!(f32),
            DType::F64 => run!(f64),
            other => panic!("fused hexa-plane query: dtype {other:?}"),
        }
    }
}

/// The autodiff step: the forward on the inner backend, and a backward that
/// calls [`FusedHexaPlaneBackward`] with the saved inputs.
#[derive(Debug)]
struct FusedHexaPlaneStep;

impl<B: Backend + FusedHexaPlaneBackward> Backward<B, 2> for FusedHexaPlaneStep {
    type State = (FloatTensor<B>, FloatTensor<B>, IntTensor<B>, usize, usize);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [table_node, x_node] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (table, x_hat, part, height, width) = ops.state;
        let (grad_table, grad_x) =
            B::fused_hexaplane_query_backward(table, x_hat, part, grad, height, width);
        if let Some(node) = table_node {
            grads.register::<B>(node.id, grad_table);
        }
        if let Some(node) = x_node {
            grads.register::<B>(node.id, grad_x);
        }
    }
}

impl<B, C> FusedHexaPlaneOps for Autodiff<B, C>
where
    B: Backend + FusedHexaPlaneOps + FusedHexaPlaneBackward,
    C: CheckpointStrategy,
{
    fn fused_hexaplane_query(
        table: FloatTensor<Self>,
        x_hat: FloatTensor<Self>,
        part: IntTensor<Self>,
        height: usize,
        width: usize,
    ) -> FloatTensor<Self> {
        let prep = FusedHexaPlaneStep.prepare::<C>([table.node(), x_hat.node()]).compute_bound();
        let (table, x_hat) = (table.into_primitive(), x_hat.into_primitive());
        match prep.stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::fused_hexaplane_query(
                    table.clone(),
                    x_hat.clone(),
                    part.clone(),
                    height,
                    width,
                );
                prep.finish((table, x_hat, part, height, width), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::fused_hexaplane_query(table, x_hat, part, height, width))
            }
        }
    }
}

/// [`crate::field::query_hexaplanes_flat`] through the fused operation.
pub fn query_hexaplanes_flat_fused(
    planes: Tensor<5>,
    x_hat: Tensor<2>,
    part: Tensor<1, Int>,
) -> Tensor<2> {
    let (table, [_, _, _, rh, rw]) = crate::field::texel_table(planes);
    let out = <Dispatch as FusedHexaPlaneOps>::fused_hexaplane_query(
        table.into_dispatch(),
        x_hat.into_dispatch(),
        part.into_dispatch(),
        rh,
        rw,
    );
    Tensor::from_dispatch(out)
}

/// [`crate::field::query_hexaplanes`] through the fused operation.
pub fn query_hexaplanes_fused(planes: Tensor<5>, x_hat: Tensor<3>) -> Tensor<3> {
    let [p, _, c, _, _] = planes.dims();
    let [_, m, _] = x_hat.dims();
    let part = Tensor::<1, Int>::arange(0..p as i64, &x_hat.device())
        .reshape([p, 1])
        .expand([p, m])
        .reshape([p * m]);
    query_hexaplanes_flat_fused(planes, x_hat.reshape([p * m, 3]), part).reshape([p, m, 3 * c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{query_hexaplanes, query_hexaplanes_flat};
    use burn::tensor::{Device, Distribution};

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    fn close(a: &[f32], b: &[f32], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        let d = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(d < 1e-4, "{what}: max difference {d}");
    }

    /// Values and gradients (planes and coordinates) of the fused operation
    /// equal the burn-ops gather query, dense and flat with mixed parts,
    /// inside and outside [-1, 1], and on the split planes.
    #[test]
    fn fused_query_equals_the_gather_query() {
        let dev = Device::flex().autodiff();
        dev.seed(11);
        let planes = Tensor::<5>::random([3, 6, 5, 6, 7], Distribution::Normal(0.0, 1.0), &dev);
        let mut x = Tensor::<2>::random([90, 3], Distribution::Uniform(-1.3, 1.3), &dev);
        // a few points exactly on split planes and on the corners
        let special = Tensor::<2>::from_floats(
            [
                [0.0, 0.3, -0.2],
                [0.5, 0.0, 0.1],
                [-0.4, 0.2, 0.0],
                [1.0, 1.0, 1.0],
                [-1.0, -1.0, -1.0],
                [0.0, 0.0, 0.0],
            ],
            &dev,
        );
        x = Tensor::cat(vec![x, special], 0);
        let k = 96;
        let w = Tensor::<2>::random([k, 15], Distribution::Normal(0.0, 1.0), &dev);
        let part = Tensor::<1, Int>::from_data(
            TensorData::new((0..k as i64).map(|i| (i * 7 + i / 5) % 3).collect::<Vec<i64>>(), [k]),
            &dev,
        );
        type Flat = fn(Tensor<5>, Tensor<2>, Tensor<1, Int>) -> Tensor<2>;
        let run = |f: Flat| {
            let (pl, xl) =
                (planes.clone().detach().require_grad(), x.clone().detach().require_grad());
            let out = f(pl.clone(), xl.clone(), part.clone());
            let grads = (out.clone() * w.clone()).sum().backward();
            (
                values(out),
                values(pl.grad(&grads).expect("planes")),
                values(xl.grad(&grads).expect("x")),
            )
        };
        let (a, b) = (run(query_hexaplanes_flat_fused), run(query_hexaplanes_flat));
        close(&a.0, &b.0, "flat values");
        close(&a.1, &b.1, "flat plane gradients");
        close(&a.2, &b.2, "flat coordinate gradients");
        // dense layout, and without autodiff
        let base = Device::flex();
        let planes = Tensor::<5>::from_data(planes.to_data(), &base);
        let x3 = Tensor::<2>::from_data(x.to_data(), &base).reshape([3, 32, 3]);
        close(
            &values(query_hexaplanes_fused(planes.clone(), x3.clone())),
            &values(query_hexaplanes(planes, x3)),
            "dense values",
        );
    }
}
