//! Reading the weights: the tensors of a safetensors file by their Hugging
//! Face names (with alternatives and a `dinov2.` prefix), converted from
//! f32, f16 or bf16 and shape-checked, and built into burn modules (torch
//! `Linear` weights transposed).

use super::err;
use crate::ModelError;
use burn::module::Param;
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::{Dtype, SafeTensors};
use std::path::PathBuf;

/// The tensors of one safetensors file.
pub(super) struct Source<'a> {
    pub(super) st: SafeTensors<'a>,
    pub(super) path: PathBuf,
    pub(super) prefix: &'static str,
    pub(super) device: Device,
}

impl Source<'_> {
    /// The f32 values of the first of `names` (alternatives) that exists,
    /// checked to have `shape`.
    fn values<S: AsRef<str>>(&self, names: &[S], shape: &[usize]) -> Result<Vec<f32>, ModelError> {
        let full: Vec<String> =
            names.iter().map(|n| format!("{}{}", self.prefix, n.as_ref())).collect();
        let Some((name, view)) = full.iter().find_map(|n| self.st.tensor(n).ok().map(|v| (n, v)))
        else {
            let alt: Vec<String> = full.iter().skip(1).map(|n| format!("`{n}`")).collect();
            let alt =
                if alt.is_empty() { String::new() } else { format!(" (nor {})", alt.join(", ")) };
            return Err(err(&self.path, format!("missing tensor `{}`{alt}", full[0])));
        };
        if view.shape() != shape {
            return Err(err(
                &self.path,
                format!("tensor `{name}` has shape {:?}, expected {shape:?}", view.shape()),
            ));
        }
        let data = view.data();
        let values: Vec<f32> = match view.dtype() {
            Dtype::F32 => {
                data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
            }
            Dtype::F16 => {
                data.chunks_exact(2).map(|b| f16_to_f32(u16::from_le_bytes([b[0], b[1]]))).collect()
            }
            Dtype::BF16 => data
                .chunks_exact(2)
                .map(|b| f32::from_bits(u32::from(u16::from_le_bytes([b[0], b[1]])) << 16))
                .collect(),
            other => {
                return Err(err(
                    &self.path,
                    format!("tensor `{name}` has dtype {other:?}, expected F32, F16 or BF16"),
                ))
            }
        };
        if values.len() != shape.iter().product::<usize>() {
            return Err(err(&self.path, format!("tensor `{name}` has a truncated buffer")));
        }
        Ok(values)
    }

    pub(super) fn tensor<S: AsRef<str>, const D: usize>(
        &self,
        names: &[S],
        shape: [usize; D],
    ) -> Result<Tensor<D>, ModelError> {
        let values = self.values(names, &shape)?;
        Ok(Tensor::from_data(TensorData::new(values, shape), &self.device))
    }

    /// A torch `Linear` (`{name}.weight` `[out, in]`, `{name}.bias`) as a
    /// burn one (weight `[in, out]`); `names` are alternative prefixes.
    pub(super) fn linear(
        &self,
        names: &[String],
        d_in: usize,
        d_out: usize,
        bias: bool,
    ) -> Result<Linear, ModelError> {
        let weights: Vec<String> = names.iter().map(|n| format!("{n}.weight")).collect();
        let w = self.values(&weights, &[d_out, d_in])?;
        let mut t = vec![0.0f32; w.len()];
        for o in 0..d_out {
            for i in 0..d_in {
                t[i * d_out + o] = w[o * d_in + i];
            }
        }
        let weight =
            Param::from_tensor(Tensor::from_data(TensorData::new(t, [d_in, d_out]), &self.device));
        let bias = if bias {
            let biases: Vec<String> = names.iter().map(|n| format!("{n}.bias")).collect();
            Some(Param::from_tensor(self.tensor(&biases, [d_out])?))
        } else {
            None
        };
        Ok(Linear { weight, bias })
    }

    pub(super) fn layer_norm(
        &self,
        name: &str,
        d: usize,
        eps: f64,
    ) -> Result<LayerNorm, ModelError> {
        let mut ln = LayerNormConfig::new(d).with_epsilon(eps).init(&self.device);
        ln.gamma = Param::from_tensor(self.tensor(&[format!("{name}.weight")], [d])?);
        ln.beta = Some(Param::from_tensor(self.tensor(&[format!("{name}.bias")], [d])?));
        Ok(ln)
    }
}

/// IEEE half → single precision.
pub(super) fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1f);
    let frac = u32::from(h & 0x3ff);
    match exp {
        0 => {
            // Zero or subnormal: frac · 2⁻²⁴.
            let v = frac as f32 * f32::from_bits(0x3380_0000);
            if sign != 0 {
                -v
            } else {
                v
            }
        }
        31 => f32::from_bits(sign | 0x7f80_0000 | (frac << 13)),
        _ => f32::from_bits(sign | ((exp + 112) << 23) | (frac << 13)),
    }
}
