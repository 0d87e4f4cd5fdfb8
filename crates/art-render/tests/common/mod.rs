//! Scenes shared by the integration tests: host-side (`f64`) descriptions
//! of parts, a field decoder and rays, built into tensors on any device.

#![allow(dead_code)]

use art_core::camera::{Camera, Intrinsics};
use art_core::{JointKind, Ray, Vec3};
use art_render::{FieldConfig, FieldDecoder, Parts, Rays};
use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Host copy of a tensor.
#[derive(Debug, Clone)]
pub struct HostTensor {
    pub data: Vec<f64>,
    pub shape: Vec<usize>,
}

impl HostTensor {
    pub fn new(data: Vec<f64>, shape: &[usize]) -> Self {
        assert_eq!(data.len(), shape.iter().product::<usize>());
        HostTensor { data, shape: shape.to_vec() }
    }

    pub fn random(rng: &mut ChaCha8Rng, shape: &[usize], lo: f64, hi: f64) -> Self {
        let n = shape.iter().product();
        HostTensor::new((0..n).map(|_| rng.random_range(lo..hi)).collect(), shape)
    }

    pub fn tensor<const D: usize>(&self, device: &Device) -> Tensor<D> {
        Tensor::from_data(TensorData::new(self.data.clone(), self.shape.clone()), device)
    }

    pub fn from_tensor<const D: usize>(t: Tensor<D>) -> Self {
        let shape = t.dims().to_vec();
        HostTensor::new(to_vec(t), &shape)
    }
}

pub fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.into_data().iter::<f64>().collect()
}

/// Parts on the host.
#[derive(Debug, Clone)]
pub struct HostParts {
    pub planes: HostTensor,
    pub center: HostTensor,
    pub size: HostTensor,
    pub axis: HostTensor,
    pub pivot: HostTensor,
    pub dynamics: HostTensor,
    pub kinds: Vec<Option<JointKind>>,
}

impl HostParts {
    pub fn build(&self, device: &Device, require_grad: bool) -> Parts {
        let g = |t: Tensor<2>| if require_grad { t.require_grad() } else { t };
        let planes: Tensor<5> = self.planes.tensor(device);
        let dynamics: Tensor<1> = self.dynamics.tensor(device);
        Parts {
            planes: if require_grad { planes.require_grad() } else { planes },
            center: g(self.center.tensor(device)),
            size: g(self.size.tensor(device)),
            axis: g(self.axis.tensor(device)),
            pivot: g(self.pivot.tensor(device)),
            dynamics: if require_grad { dynamics.require_grad() } else { dynamics },
            kinds: self.kinds.clone(),
        }
    }
}

/// The decoder's eight tensors (weight, bias of the four layers) on the host.
#[derive(Debug, Clone)]
pub struct HostDecoder {
    pub config: FieldConfig,
    pub tensors: Vec<HostTensor>,
}

fn linear_from(w: &HostTensor, b: &HostTensor, device: &Device) -> Linear {
    Linear {
        weight: Param::from_tensor(w.tensor(device)),
        bias: Some(Param::from_tensor(b.tensor(device))),
    }
}

impl HostDecoder {
    /// Weights `U(−1/√fan_in, 1/√fan_in)` from a ChaCha stream (not the
    /// device's global RNG, which parallel tests would race on).
    pub fn new(config: FieldConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = config.feature_width();
        let h = config.hidden;
        let mut tensors = vec![];
        for (i, o) in [(f, h), (h, 1), (f, h), (h, 3)] {
            let k = 1.0 / (i as f64).sqrt();
            tensors.push(HostTensor::random(&mut rng, &[i, o], -k, k));
            tensors.push(HostTensor::random(&mut rng, &[o], -k, k));
        }
        HostDecoder { config, tensors }
    }

    pub fn build(&self, device: &Device) -> FieldDecoder {
        let t = &self.tensors;
        FieldDecoder {
            sdf_hidden: linear_from(&t[0], &t[1], device),
            sdf_out: linear_from(&t[2], &t[3], device),
            rgb_hidden: linear_from(&t[4], &t[5], device),
            rgb_out: linear_from(&t[6], &t[7], device),
            config: self.config.clone(),
        }
    }

    /// Zero the SDF MLP's last layer: the SDF becomes the sphere prior.
    pub fn zero_sdf_output(&mut self) {
        for k in [2, 3] {
            self.tensors[k].data.iter_mut().for_each(|v| *v = 0.0);
        }
    }
}

/// Three parts: a static base, a prismatic and a revolute part, random
/// planes of `channels × res²`.
pub fn three_parts(seed: u64, channels: usize, res: usize) -> HostParts {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = 3;
    let mut axis = HostTensor::random(&mut rng, &[p, 3], -1.0, 1.0);
    for row in axis.data.chunks_mut(3) {
        let n = (row[0] * row[0] + row[1] * row[1] + row[2] * row[2]).sqrt();
        row.iter_mut().for_each(|v| *v /= n);
    }
    HostParts {
        planes: HostTensor::random(&mut rng, &[p, 6, channels, res, res], -0.6, 0.6),
        center: HostTensor::new(vec![0.0, 0.0, -0.1, 0.15, -0.1, 0.1, -0.15, 0.1, 0.05], &[p, 3]),
        size: HostTensor::new(vec![0.9, 0.8, 0.5, 0.5, 0.6, 0.45, 0.55, 0.4, 0.6], &[p, 3]),
        axis,
        pivot: HostTensor::random(&mut rng, &[p, 3], -0.3, 0.3),
        dynamics: HostTensor::new(vec![0.3, 0.12, -0.07], &[p]),
        kinds: vec![None, Some(JointKind::Prismatic), Some(JointKind::Revolute)],
    }
}

/// `w × h` pixel rays of a camera at `eye` looking at `target` (fov 0.9).
pub fn camera_rays(eye: Vec3, target: Vec3, w: u32, h: u32) -> Vec<Ray> {
    let cam = Camera::look_at(Intrinsics::from_fov(w, h, 0.9), eye, target);
    (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| cam.ray_through(i as f64 + 0.5, j as f64 + 0.5))
        .collect()
}

pub fn rays(rays: &[Ray], device: &Device) -> Rays {
    Rays::from_core(rays, device)
}
