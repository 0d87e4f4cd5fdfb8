//! One optimisation step's losses for one object (paper Sec. 3.4): random
//! rays of every state (a share drawn on the object) rendered per part
//! against the per-part images, an LPIPS crop, the eikonal, depth and
//! free-space terms, the articulation and existence losses, and the step's
//! metrics.

use crate::config::{Stage, TrainConfig};
use crate::data::{joint_kinds, SupervisionView, TrainSample};
use crate::error::TrainError;
use crate::losses::{articulation_losses, existence_loss};
use crate::metrics::{articulation_error, StepMetrics, StepSplit};
use crate::trainable::Trainable;
use art_render::field::{EIKONAL_POINTS, EIKONAL_STEP};
use art_render::{render, Parts, Rays, RenderOptions};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Rays and per-part targets of one state of one object.
struct RayBatch {
    rays: Vec<art_core::Ray>,
    /// `[P][N]` RGB on the background and alpha.
    rgb: Vec<Vec<[f32; 3]>>,
    alpha: Vec<Vec<f32>>,
    /// `[P][N]` ray depth of part `k`'s surface (object units) where the
    /// ray's whole block shows part `k`, with weight 1 there and 0
    /// elsewhere ([`depth_loss`]): in part `k`'s own render where the view
    /// has per-part depth maps (loaded only for runs with `part_depth`),
    /// else where part `k` is the nearest surface of the composite's depth
    /// map.
    depth: Vec<Vec<f32>>,
    depth_weight: Vec<Vec<f32>>,
    /// `[P][N]` the nearest ray depth of part `k` around the ray
    /// ([`BlockDepth::least_around`]), 0 where unknown (no per-part depth maps, or
    /// the block not filled by the part).
    free: Vec<Vec<f32>>,
}

/// Random rays of state `t`: `n` (view, pixel) picks among the state's
/// supervision views at `1/factor` resolution; targets are the per-part
/// images box-filtered over each `factor × factor` block. A share
/// `foreground` of the picks (rounded) is drawn among the blocks that some
/// part covers, the rest among all blocks: the rendering losses then see
/// the object, not mostly the background (beyond the paper, which does not
/// say how its rays are drawn).
fn pick_rays(
    sample: &TrainSample,
    t: usize,
    n: usize,
    factor: usize,
    foreground: f64,
    rng: &mut ChaCha8Rng,
) -> Option<RayBatch> {
    let views: Vec<&SupervisionView> = sample.supervision.iter().filter(|v| v.state == t).collect();
    if views.is_empty() {
        return None;
    }
    let p = sample.parts;
    let bg = sample.background;
    // (view, block x, block y) of every block with any part in it
    let covered: Vec<(usize, usize, usize)> = if foreground > 0.0 {
        let mut list = vec![];
        for (vi, v) in views.iter().enumerate() {
            let (bw, bh) = ((v.width / factor).max(1), (v.height / factor).max(1));
            for by in 0..bh {
                for bx in 0..bw {
                    let any = (0..factor * factor).any(|d| {
                        let (x, y) = (bx * factor + d % factor, by * factor + d / factor);
                        x < v.width
                            && y < v.height
                            && v.parts.iter().any(|part| part[y * v.width + x][3] > 0.0)
                    });
                    if any {
                        list.push((vi, bx, by));
                    }
                }
            }
        }
        list
    } else {
        vec![]
    };
    let n_fg = if covered.is_empty() {
        0
    } else {
        (foreground.clamp(0.0, 1.0) * n as f64).round() as usize
    };
    let mut out = RayBatch {
        rays: Vec::with_capacity(n),
        rgb: vec![Vec::with_capacity(n); p],
        alpha: vec![Vec::with_capacity(n); p],
        depth: vec![Vec::with_capacity(n); p],
        depth_weight: vec![Vec::with_capacity(n); p],
        free: vec![Vec::with_capacity(n); p],
    };
    for i in 0..n {
        let (v, bx, by) = if i < n_fg {
            let (vi, bx, by) = covered[rng.random_range(0..covered.len())];
            (views[vi], bx, by)
        } else {
            let v = views[rng.random_range(0..views.len())];
            let (bw, bh) = ((v.width / factor).max(1), (v.height / factor).max(1));
            (v, rng.random_range(0..bw), rng.random_range(0..bh))
        };
        let (px, py) = ((bx as f64 + 0.5) * factor as f64, (by as f64 + 0.5) * factor as f64);
        out.rays.push(v.camera.ray_through(px, py));
        for k in 0..p {
            let (mut c, mut a) = ([0.0f32; 3], 0.0f32);
            let mut count = 0.0f32;
            for dy in 0..factor {
                for dx in 0..factor {
                    let (x, y) = (bx * factor + dx, by * factor + dy);
                    if x < v.width && y < v.height {
                        let texel = v.parts[k][y * v.width + x];
                        for ch in 0..3 {
                            c[ch] += texel[ch] * texel[3] + bg[ch] * (1.0 - texel[3]);
                        }
                        a += texel[3];
                        count += 1.0;
                    }
                }
            }
            out.rgb[k].push(c.map(|x| x / count.max(1.0)));
            out.alpha[k].push(a / count.max(1.0));
        }
        let nearest = block_surface(v, bx, by, factor);
        for k in 0..p {
            let own = v.part_depths.as_ref().map(|d| block_depth(&d[k], v, bx, by, factor));
            let target = match own {
                Some(own) => own.map(|b| b.mean),
                None => nearest.filter(|&(_, part)| part == k).map(|(d, _)| d),
            };
            out.depth[k].push(target.unwrap_or(0.0));
            out.depth_weight[k].push(if target.is_some() { 1.0 } else { 0.0 });
            out.free[k].push(own.flatten().map_or(0.0, |b| b.least_around));
        }
    }
    Some(out)
}

/// One part's depth over one block of its own depth map.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BlockDepth {
    /// The mean over the block: the depth term's target.
    mean: f32,
    /// The least over the block and a ring of one pixel around it (pixels
    /// where the part is not hit do not count): every point of the block's
    /// centre ray nearer than it lies outside the part, and so does the
    /// cone of rays through the ring up to that depth (the free-space
    /// term's limit).
    least_around: f32,
}

/// Part depth map `depth` (0 = not hit) over block (`bx`, `by`) of `factor
/// × factor` pixels of `v`, where the part is hit at every pixel of the
/// block inside the image.
fn block_depth(
    depth: &[f32],
    v: &SupervisionView,
    bx: usize,
    by: usize,
    factor: usize,
) -> Option<BlockDepth> {
    let (mut sum, mut count) = (0.0f32, 0usize);
    for dy in 0..factor {
        for dx in 0..factor {
            let (x, y) = (bx * factor + dx, by * factor + dy);
            if x >= v.width || y >= v.height {
                continue;
            }
            let d = depth[y * v.width + x];
            if d <= 0.0 {
                return None;
            }
            sum += d;
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    let (x0, y0) = ((bx * factor).saturating_sub(1), (by * factor).saturating_sub(1));
    let (x1, y1) = (((bx + 1) * factor + 1).min(v.width), ((by + 1) * factor + 1).min(v.height));
    let mut least_around = f32::INFINITY;
    for y in y0..y1 {
        for x in x0..x1 {
            let d = depth[y * v.width + x];
            if d > 0.0 {
                least_around = least_around.min(d);
            }
        }
    }
    Some(BlockDepth { mean: sum / count as f32, least_around })
}

/// The mean ray depth and the part of block (`bx`, `by`) of `factor ×
/// factor` pixels of `v`, where the view has a depth map and every pixel of
/// the block inside the image shows the same part nearest.
fn block_surface(v: &SupervisionView, bx: usize, by: usize, factor: usize) -> Option<(f32, usize)> {
    let surface = v.surface.as_ref()?;
    let (mut sum, mut count, mut part) = (0.0f32, 0usize, None);
    for dy in 0..factor {
        for dx in 0..factor {
            let (x, y) = (bx * factor + dx, by * factor + dy);
            if x >= v.width || y >= v.height {
                continue;
            }
            let (d, k) = surface[y * v.width + x]?;
            if part.is_some_and(|p| p != k) {
                return None;
            }
            part = Some(k);
            sum += d;
            count += 1;
        }
    }
    Some((sum / count.max(1) as f32, usize::from(part?)))
}

/// The depth loss (beyond the paper, which has no depth term; the
/// generator writes depth maps, so training may use them): per part, on the
/// rays where the part's depth is known (where it is hit when rendered
/// alone, from the per-part depth maps, or else where it is the composite's
/// nearest surface), `(Σᵢ wᵢ tᵢ − (Σᵢ wᵢ)·d)²`
/// with `d` the true ray depth, i.e. `O²·(t̄ − d)²` in terms of the part's
/// opacity `O` and expected depth `t̄`. It moves the render's weight along
/// the ray onto the surface without pulling the opacity, which the mask
/// loss supervises. Mean over the weighted rays; `None` without any.
fn depth_loss(
    depth: Tensor<2>,
    opacity: Tensor<2>,
    target: &[Vec<f32>],
    weight: &[Vec<f32>],
    device: &Device,
) -> Option<Tensor<1>> {
    let total: f32 = weight.iter().flatten().sum();
    if total <= 0.0 {
        return None;
    }
    let shape = depth.dims();
    let flat = |v: &[Vec<f32>]| {
        let data: Vec<f32> = v.iter().flatten().copied().collect();
        Tensor::<2>::from_data(TensorData::new(data, shape), device)
    };
    let residual = depth - opacity * flat(target);
    Some((residual.powf_scalar(2.0) * flat(weight)).sum().reshape([1]) / total as f64)
}

/// The free-space term (beyond the paper): per part, on the rays where
/// its nearest surface around the ray is known (`limit > 0`,
/// [`BlockDepth::least_around`]), every sample
/// `i` nearer than `limit − margin` lies outside the part, so its signed
/// distance `sᵢ` should not be negative: `Σᵢ max(0, −sᵢ)`, a constant pull
/// that carves a filled cavity where the density, and so the colour and
/// depth terms, have no gradient left. The margin leaves the surface's
/// neighbourhood to those terms (docs/experiments.md, "Free space").
/// Summed over the samples, mean over the rays with a limit; `None`
/// without any.
fn free_space_loss(
    sdf: Tensor<3>,
    t: Tensor<3>,
    hit: Tensor<2>,
    limit: &[Vec<f32>],
    margin: f32,
    device: &Device,
) -> Option<Tensor<1>> {
    let rays = limit.iter().flatten().filter(|&&d| d > 0.0).count();
    if rays == 0 {
        return None;
    }
    let [p, n, s] = sdf.dims();
    let front: Vec<f32> =
        limit.iter().flatten().map(|&d| if d > 0.0 { d - margin } else { 0.0 }).collect();
    let front = Tensor::<2>::from_data(TensorData::new(front, [p, n]), device)
        .unsqueeze_dim::<3>(2)
        .expand([p, n, s]);
    let free = t.lower(front).float() * hit.unsqueeze_dim::<3>(2).expand([p, n, s]);
    Some((relu(sdf.neg()) * free).sum().reshape([1]) / rays as f64)
}

/// A square `c × c` crop of one supervision view of state `t`, around a
/// random foreground pixel (clamped inside the image): its rays and, per
/// part, the target RGB on the background, `[P][c·c]` row-major.
struct Crop {
    rays: Vec<art_core::Ray>,
    rgb: Vec<Vec<[f32; 3]>>,
}

fn pick_crop(sample: &TrainSample, t: usize, c: usize, rng: &mut ChaCha8Rng) -> Option<Crop> {
    let views: Vec<&SupervisionView> = sample.supervision.iter().filter(|v| v.state == t).collect();
    if views.is_empty() {
        return None;
    }
    let v = views[rng.random_range(0..views.len())];
    if v.width < c || v.height < c {
        return None;
    }
    let foreground: Vec<usize> =
        (0..v.width * v.height).filter(|&i| v.parts.iter().any(|p| p[i][3] > 0.5)).collect();
    let centre = if foreground.is_empty() {
        rng.random_range(0..v.width * v.height)
    } else {
        foreground[rng.random_range(0..foreground.len())]
    };
    let x0 = (centre % v.width).saturating_sub(c / 2).min(v.width - c);
    let y0 = (centre / v.width).saturating_sub(c / 2).min(v.height - c);
    let bg = sample.background;
    let mut crop = Crop {
        rays: Vec::with_capacity(c * c),
        rgb: vec![Vec::with_capacity(c * c); sample.parts],
    };
    for y in y0..y0 + c {
        for x in x0..x0 + c {
            crop.rays.push(v.camera.ray_through(x as f64 + 0.5, y as f64 + 0.5));
            for (k, part) in v.parts.iter().enumerate() {
                let px = part[y * v.width + x];
                crop.rgb[k].push(std::array::from_fn(|ch| px[ch] * px[3] + bg[ch] * (1.0 - px[3])));
            }
        }
    }
    Some(crop)
}

/// The LPIPS loss (paper Sec. 3.4, "Training objectives") of one crop: every
/// part rendered alone over the crop against its per-part image, LPIPS
/// averaged over the parts.
#[allow(clippy::too_many_arguments)]
fn lpips_crop_loss(
    lpips: &art_lpips::Lpips,
    net: &Trainable,
    out: &art_model::ModelOutput,
    sample: &TrainSample,
    cfg: &TrainConfig,
    options: &RenderOptions,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<Option<Tensor<1>>, TrainError> {
    let c = cfg.lpips_crop.max(art_lpips::MIN_SIZE);
    let t = rng.random_range(0..net.model.config.states);
    let Some(crop) = pick_crop(sample, t, c, rng) else { return Ok(None) };
    let p = sample.parts;
    let parts = Parts::from_model_output(out, t, joint_kinds(sample))?;
    let r = render(&net.decoder, &parts, &Rays::from_core(&crop.rays, device), options)?;
    let mut rgb = r.parts.rgb.reshape([p, c, c, 3]).permute([0, 3, 1, 2]);
    if cfg.cut_render_gradients {
        rgb = rgb.detach();
    }
    let target: Vec<f32> = crop.rgb.iter().flatten().flatten().copied().collect();
    let target =
        Tensor::<4>::from_data(TensorData::new(target, [p, c, c, 3]), device).permute([0, 3, 1, 2]);
    Ok(Some(lpips.forward(rgb, target).mean().reshape([1])))
}

/// One optimisation step's losses for one object (a scalar tensor) and its
/// metrics.
pub(crate) fn object_losses(
    net: &Trainable,
    lpips: Option<&art_lpips::Lpips>,
    sample: &TrainSample,
    cfg: &TrainConfig,
    step: usize,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<(Tensor<1>, StepMetrics), TrainError> {
    let mcfg = &net.model.config;
    let articulated = cfg.stage == Stage::Articulated;
    let p = sample.parts;
    let all_slots = articulated && p < mcfg.slots && rng.random_bool(cfg.all_slots_probability);
    let run_slots = if all_slots { mcfg.slots } else { p };
    let mut split = StepSplit::default();
    let clock = std::time::Instant::now();
    let full = net.model.forward(&sample.views, run_slots)?;
    sync(device)?;
    split.transformer = clock.elapsed().as_secs_f64();
    let clock = std::time::Instant::now();
    let out = if all_slots {
        art_model::ModelOutput {
            planes: full.planes.clone().narrow(0, 0, p),
            articulation: full.articulation.first(p),
        }
    } else {
        full.clone()
    };
    let w = &cfg.weights;
    let zero = || Tensor::<1>::zeros([1], device);
    // Rendering losses, per part, on random rays of every state.
    let factor = if (step as f64) < cfg.low_res_fraction * cfg.steps as f64 { 2 } else { 1 };
    let kinds = joint_kinds(sample);
    let sampling = art_render::Sampling::Stratified { seed: rng.random() };
    let options = cfg.render_options(step, sample.background, sampling);
    let (mut rgb_loss, mut mask_loss, mut depth_term) = (zero(), zero(), zero());
    let (mut states, mut depth_states) = (0usize, 0usize);
    let (mut free_term, mut free_states) = (zero(), 0usize);
    for t in 0..mcfg.states {
        let Some(batch) =
            pick_rays(sample, t, cfg.rays_per_state, factor, cfg.foreground_rays, rng)
        else {
            continue;
        };
        let n = batch.rays.len();
        let parts = Parts::from_model_output(&out, t, kinds.clone())?;
        let r = render(&net.decoder, &parts, &Rays::from_core(&batch.rays, device), &options)?;
        if w.free_space > 0.0 && !cfg.cut_render_gradients {
            let samples = &r.samples;
            let f = free_space_loss(
                samples.sdf.clone(),
                samples.t.clone(),
                samples.hit.clone(),
                &batch.free,
                cfg.free_space_margin as f32,
                device,
            );
            if let Some(f) = f {
                free_term = free_term + f;
                free_states += 1;
            }
        }
        let (mut rgb, mut opacity, mut depth) = (r.parts.rgb, r.parts.opacity, r.parts.depth);
        if cfg.cut_render_gradients {
            rgb = rgb.detach();
            opacity = opacity.detach();
            depth = depth.detach();
        }
        if w.depth > 0.0 {
            let d = depth_loss(depth, opacity.clone(), &batch.depth, &batch.depth_weight, device);
            if let Some(d) = d {
                depth_term = depth_term + d;
                depth_states += 1;
            }
        }
        let target_rgb: Vec<f32> = batch.rgb.iter().flatten().flatten().copied().collect();
        let target_a: Vec<f32> = batch.alpha.iter().flatten().copied().collect();
        let target_rgb = Tensor::<3>::from_data(TensorData::new(target_rgb, [p, n, 3]), device);
        let target_a = Tensor::<2>::from_data(TensorData::new(target_a, [p, n]), device);
        rgb_loss = rgb_loss + (rgb - target_rgb).powf_scalar(2.0).mean().reshape([1]);
        mask_loss = mask_loss + (opacity - target_a).powf_scalar(2.0).mean().reshape([1]);
        states += 1;
    }
    if states > 0 {
        rgb_loss = rgb_loss / states as f64;
        mask_loss = mask_loss / states as f64;
    }
    if depth_states > 0 {
        depth_term = depth_term / depth_states as f64;
    }
    if free_states > 0 {
        free_term = free_term / free_states as f64;
    }
    let lpips_loss = match lpips {
        Some(l) if w.lpips > 0.0 => {
            lpips_crop_loss(l, net, &out, sample, cfg, &options, rng, device)?.unwrap_or_else(zero)
        }
        _ => zero(),
    };
    let eikonal = if w.eikonal > 0.0 {
        crate::losses::eikonal_loss(
            &net.decoder,
            out.planes.clone(),
            out.articulation.center.clone(),
            out.articulation.size.clone(),
            EIKONAL_POINTS,
            EIKONAL_STEP,
            rng,
        )
    } else {
        zero()
    };
    sync(device)?;
    split.render = clock.elapsed().as_secs_f64();
    let clock = std::time::Instant::now();
    let a = articulation_losses(&out.articulation, &sample.targets, articulated, device);
    let existence = if all_slots {
        existence_loss(full.articulation.existence.clone(), p, device)
    } else {
        zero()
    };
    let total = rgb_loss.clone() * w.rgb
        + mask_loss.clone() * w.mask
        + lpips_loss.clone() * w.lpips
        + a.weighted(w)
        + existence.clone() * w.existence
        + eikonal.clone() * w.eikonal
        + depth_term.clone() * w.depth
        + free_term.clone() * w.free_space;
    let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
    let rgb_mse = scalar(&rgb_loss);
    let metrics = StepMetrics {
        step,
        loss: scalar(&total),
        rgb: rgb_mse,
        mask: scalar(&mask_loss),
        motion: scalar(&a.motion),
        bbox: scalar(&a.bbox),
        giou: scalar(&a.giou),
        axis: scalar(&a.axis),
        pivot: scalar(&a.pivot),
        dynamics: scalar(&a.dynamics),
        existence: scalar(&existence),
        limit: scalar(&a.limit),
        eikonal: scalar(&eikonal),
        depth: scalar(&depth_term),
        free_space: scalar(&free_term),
        lpips: scalar(&lpips_loss),
        psnr: -10.0 * rgb_mse.max(1e-10).log10(),
        articulation_error: articulation_error(&out, sample),
        ..Default::default()
    };
    split.losses = clock.elapsed().as_secs_f64();
    Ok((total, StepMetrics { split, ..metrics }))
}

/// Waits for the device's queued work (for the step's time split).
pub(crate) fn sync(device: &Device) -> Result<(), TrainError> {
    device.sync().map_err(|e| TrainError::Invalid(format!("device sync: {e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::{Camera, Intrinsics};

    fn tensor(v: &[f32], shape: [usize; 2]) -> Tensor<2> {
        Tensor::<2>::from_data(TensorData::new(v.to_vec(), shape), &Device::flex())
    }

    /// `(Σ wᵢ tᵢ − O·d)²` over the weighted rays: zero where the render's
    /// weight sits on the surface, whatever the opacity; the unweighted
    /// rays and parts do not count.
    #[test]
    fn the_depth_term_measures_the_weighted_rays_only() {
        let device = Device::flex();
        // 2 parts × 3 rays; premultiplied depths and opacities.
        let opacity = tensor(&[1.0, 0.5, 1.0, 1.0, 1.0, 1.0], [2, 3]);
        let depth = tensor(&[2.0, 1.25, 3.0, 9.0, 2.0, 2.0], [2, 3]);
        let target = vec![vec![2.0, 2.5, 2.5], vec![0.0, 1.5, 0.0]];
        let weight = vec![vec![1.0, 1.0, 1.0], vec![0.0, 1.0, 0.0]];
        let got = depth_loss(depth, opacity, &target, &weight, &device).expect("weighted rays");
        // rays: 0, 0, (3 − 2.5)² = 0.25 for part 0; (2 − 1.5)² = 0.25 for part 1.
        assert!((got.into_scalar::<f32>() - 0.5 / 4.0).abs() < 1e-6);
        let none = vec![vec![0.0; 3]; 2];
        assert!(depth_loss(
            tensor(&[0.0; 6], [2, 3]),
            tensor(&[0.0; 6], [2, 3]),
            &target,
            &none,
            &device
        )
        .is_none());
    }

    /// `max(0, −s)` on the samples in front of the limit less the margin,
    /// on the rays that have a limit and hit the part's box.
    #[test]
    fn the_free_space_term_counts_the_samples_in_front() {
        let device = Device::flex();
        let t3 =
            |v: &[f32]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [1, 3, 3]), &device);
        // rays: 0 with a limit at 1 (samples at 0.5 and 0.97 count, 0.99
        // is within the margin); 1 without a limit; 2 with a limit but
        // outside the part's box.
        let t = t3(&[0.5, 0.97, 0.99, 0.1, 0.2, 0.3, 0.1, 0.2, 0.3]);
        let sdf = t3(&[-0.5, -0.25, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0]);
        let hit = tensor(&[1.0, 1.0, 0.0], [1, 3]);
        let limit = vec![vec![1.0, 0.0, 1.0]];
        let got = free_space_loss(sdf, t, hit, &limit, 0.02, &device).expect("rays with a limit");
        // two rays have a limit; only ray 0's samples count.
        let got = got.into_scalar::<f32>();
        assert!((got - 0.75 / 2.0).abs() < 1e-6, "{got}");
        let outside = t3(&[0.5, 0.1, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let got = free_space_loss(
            outside,
            t3(&[0.5, 0.9, 0.99, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            tensor(&[1.0; 3], [1, 3]),
            &[vec![1.0, 0.0, 0.0]],
            0.02,
            &device,
        );
        assert_eq!(got.expect("a ray").into_scalar::<f32>(), 0.0, "samples outside cost nothing");
        let none = vec![vec![0.0; 3]];
        assert!(free_space_loss(
            t3(&[0.0; 9]),
            t3(&[0.0; 9]),
            tensor(&[1.0; 3], [1, 3]),
            &none,
            0.02,
            &device
        )
        .is_none());
    }

    /// A block is a depth target only where every pixel shows the same part.
    #[test]
    fn a_block_has_a_surface_only_where_one_part_fills_it() {
        let camera = Camera {
            intrinsics: Intrinsics::from_fov(4, 2, 40f64.to_radians()),
            world_from_camera: art_core::Isometry::identity(),
        };
        let hit = |d: f32, k: u8| Some((d, k));
        let view = SupervisionView {
            camera,
            state: 0,
            width: 4,
            height: 2,
            parts: vec![vec![[0.0; 4]; 8]],
            // columns 0–1: part 0 at depths 1, 2, 3, 4; column 2: part 1;
            // column 3: background.
            surface: Some(vec![
                hit(1.0, 0),
                hit(2.0, 0),
                hit(5.0, 1),
                None,
                hit(3.0, 0),
                hit(4.0, 0),
                hit(5.0, 0),
                None,
            ]),
            // part 0's own render: hit everywhere but column 3, and at
            // depth 6 behind part 1 where the composite shows part 1.
            part_depths: Some(vec![vec![1.0, 2.0, 6.0, 0.0, 3.0, 4.0, 5.0, 0.0]]),
        };
        assert_eq!(block_surface(&view, 0, 0, 2), Some((2.5, 0)));
        let own = &view.part_depths.as_ref().expect("set")[0];
        let mean = |bx, by, f| block_depth(own, &view, bx, by, f).map(|b| b.mean);
        assert_eq!(mean(0, 0, 2), Some(2.5));
        assert_eq!(mean(1, 0, 2), None, "a block the part does not fill");
        assert_eq!(mean(2, 0, 1), Some(6.0), "hidden in the composite");
        assert_eq!(mean(3, 1, 1), None);
        // the least depth over the block and its ring: pixel (1, 1)'s ring
        // reaches depths 1, 2, 6, 3, 5; pixel (2, 0)'s 2, 4, 5 besides its 6.
        let least = |bx, by| block_depth(own, &view, bx, by, 1).map(|b| b.least_around);
        assert_eq!(least(1, 1), Some(1.0));
        assert_eq!(least(2, 0), Some(2.0), "the ring's least, not 6");
        assert_eq!(least(0, 0), Some(1.0));
        assert_eq!(block_surface(&view, 1, 0, 2), None, "a block with background");
        assert_eq!(block_surface(&view, 2, 0, 1), Some((5.0, 1)));
        assert_eq!(block_surface(&view, 2, 1, 1), Some((5.0, 0)));
        assert_eq!(block_surface(&SupervisionView { surface: None, ..view }, 0, 0, 2), None);
    }
}
