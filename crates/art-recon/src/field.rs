//! A saved reconstruction's field: `field.safetensors` ([`FieldFile`], read
//! back by [`load_field`]), posed like its `parts.json` ([`field_parts`])
//! and volume-rendered with `art-render` ([`render_field`], `art render
//! --field`).

use crate::ReconError;
use art_core::kinematics::normalised_from_physical;
use art_core::ArticulatedObject;
use art_render::{FieldConfig, FieldDecoder};
use burn::module::{Module, Param};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::SafeTensors;
use std::path::Path;

/// The per-part fields as one module, so burn-store writes them with the
/// decoder into `field.safetensors` (names `planes`, `center`, `size`,
/// `decoder.*`; the decoder config in the metadata).
#[derive(Module, Debug)]
pub struct FieldFile {
    pub planes: Param<Tensor<5>>,
    pub center: Param<Tensor<2>>,
    pub size: Param<Tensor<2>>,
    pub decoder: FieldDecoder,
}

/// The metadata key of `field.safetensors` that holds the decoder's
/// [`FieldConfig`] as JSON.
pub const FIELD_CONFIG_KEY: &str = "art_field_config";

/// Reads a reconstruction's `field.safetensors` (as
/// [`write_reconstruction`](crate::write_reconstruction) writes it): the
/// hexa-planes `[P, 6, C, R, R]`, the boxes `[P, 3]` the fields are
/// normalised by, and the decoder, whose configuration is the JSON under
/// [`FIELD_CONFIG_KEY`] in the file's metadata. A missing, truncated or
/// foreign file is an error naming it.
pub fn load_field(path: &Path, device: &Device) -> Result<FieldFile, ReconError> {
    let bad = |m: String| ReconError::Weights { path: path.to_path_buf(), message: m };
    let bytes = std::fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            bad("file does not exist (write it with `art reconstruct`)".into())
        } else {
            ReconError::Core(art_core::Error::io(path, e))
        }
    })?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
    let config = header.metadata().as_ref().and_then(|m| m.get(FIELD_CONFIG_KEY));
    let config = config.ok_or_else(|| {
        bad(format!(
            "no `{FIELD_CONFIG_KEY}` in the metadata: not a field written by `art reconstruct`"
        ))
    })?;
    let config: FieldConfig = serde_json::from_str(config)
        .map_err(|e| bad(format!("metadata `{FIELD_CONFIG_KEY}`: {e}")))?;
    let shape = |name: &str| {
        header
            .info(name)
            .map(|info| info.shape.clone())
            .ok_or_else(|| bad(format!("no tensor `{name}`")))
    };
    let planes = shape("planes")?;
    let p = planes.first().copied().unwrap_or(0);
    if planes.len() != 5 || p == 0 || planes[1] != 6 || planes[3] < 2 || planes[4] < 2 {
        return Err(bad(format!("planes of shape {planes:?}, expected [P, 6, C, R, R]")));
    }
    if planes[2] != config.plane_channels {
        return Err(bad(format!(
            "planes have {} channels, the decoder in the metadata expects {}",
            planes[2], config.plane_channels
        )));
    }
    for name in ["center", "size"] {
        let s = shape(name)?;
        if s != [p, 3] {
            return Err(bad(format!("{name} of shape {s:?}, expected [{p}, 3]")));
        }
    }
    let dims: [usize; 5] = std::array::from_fn(|k| planes[k]);
    let mut field = FieldFile {
        planes: Param::from_tensor(Tensor::zeros(dims, device)),
        center: Param::from_tensor(Tensor::zeros([p, 3], device)),
        size: Param::from_tensor(Tensor::zeros([p, 3], device)),
        decoder: config.init(device),
    };
    let mut store = SafetensorsStore::from_file(path).allow_partial(false);
    let r = field.load_from(&mut store).map_err(|e| {
        bad(format!(
            "corrupt or incompatible field: {}",
            art_model::checkpoint::first_line(&e.to_string())
        ))
    })?;
    if !r.errors.is_empty() || !r.missing.is_empty() {
        return Err(bad(format!(
            "tensors do not fit the field ({} errors, {} missing: {:?})",
            r.errors.len(),
            r.missing.len(),
            r.missing.iter().take(3).collect::<Vec<_>>()
        )));
    }
    Ok(field)
}

/// Settings of [`render_field`].
#[derive(Debug, Clone)]
pub struct FieldRenderOptions {
    /// Samples per part per ray (default 64: against 128, half the colour
    /// error of 32, at twice its cost).
    pub samples_per_part: usize,
    /// VolSDF's `β` (default 0.005, where training's annealing ends).
    pub beta: f64,
    /// Rays per renderer call, so memory stays bounded (default 1024: at
    /// 5 parts × 64 samples, 128² views rendered ~25% faster than with 4096,
    /// measured on 2 cores).
    pub chunk: usize,
}

impl Default for FieldRenderOptions {
    fn default() -> Self {
        FieldRenderOptions { samples_per_part: 64, beta: 0.005, chunk: 1024 }
    }
}

/// A volume-rendered view: `width × height` pixels, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldImage {
    pub width: u32,
    pub height: u32,
    /// `3 · width · height` RGB in [0, 1], composited on the background.
    pub rgb: Vec<f32>,
    /// Opacity per pixel.
    pub opacity: Vec<f32>,
}

/// The renderer's parts for `field` posed like `object` at `values` (one
/// physical value per part, as [`ArticulatedObject::values_at_state`]
/// gives): the field's planes and boxes (the ones the fields are normalised
/// by) and, from `parts.json`, every part's motion type, axis and pivot, the
/// values normalised as the renderer expects (`θ/2π`, `d/2r`).
pub fn field_parts(
    field: &FieldFile,
    object: &ArticulatedObject,
    values: &[f64],
) -> Result<art_render::Parts, ReconError> {
    let p = field.planes.dims()[0];
    if object.parts.len() != p || values.len() != p {
        return Err(ReconError::Input(format!(
            "the field has {p} parts, parts.json {} ({} values)",
            object.parts.len(),
            values.len()
        )));
    }
    let device = field.planes.device();
    let radius = field.decoder.config.radius;
    let (mut axis, mut pivot, mut dynamics, mut kinds) = (vec![], vec![], vec![], vec![]);
    for (part, &v) in object.parts.iter().zip(values) {
        match &part.joint {
            Some(j) => {
                axis.extend(j.axis.iter().map(|&a| a as f32));
                pivot.extend(j.pivot.iter().map(|&a| a as f32));
                dynamics.push(normalised_from_physical(j.kind, v, radius) as f32);
                kinds.push(Some(j.kind));
            }
            None => {
                axis.extend([0.0, 0.0, 1.0]);
                pivot.extend([0.0; 3]);
                dynamics.push(0.0);
                kinds.push(None);
            }
        }
    }
    let t2 = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [p, 3]), &device);
    Ok(art_render::Parts {
        planes: field.planes.val(),
        center: field.center.val(),
        size: field.size.val(),
        axis: t2(axis),
        pivot: t2(pivot),
        dynamics: Tensor::from_data(TensorData::new(dynamics, [p]), &device),
        kinds,
    })
}

/// Volume-renders `parts` (see [`field_parts`]) from `camera` at the
/// camera's resolution with the differentiable SDF renderer (no autodiff):
/// one ray per pixel centre, all parts composited, on `background`.
pub fn render_field(
    field: &FieldFile,
    parts: &art_render::Parts,
    camera: &art_core::camera::Camera,
    background: [f32; 3],
    opts: &FieldRenderOptions,
) -> Result<FieldImage, ReconError> {
    let k = camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let options = art_render::RenderOptions {
        samples_per_part: opts.samples_per_part,
        beta: opts.beta,
        background,
        ..Default::default()
    };
    let rays = art_render::pixel_rays(camera, w, h);
    let r = art_render::render_on_host(&field.decoder, parts, &rays, &options, opts.chunk)?;
    Ok(FieldImage {
        width: k.width,
        height: k.height,
        rgb: r.rgb.into_iter().flatten().collect(),
        opacity: r.opacity,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use art_core::camera::{Camera, Intrinsics};
    use art_core::{Aabb, Joint, JointKind, Part, UnitVec3, Vec3};
    use burn::nn::{Initializer, LinearConfig};

    /// A decoder whose MLPs are all zero: every part's SDF is the prior
    /// alone, a sphere of radius 0.1 around its box centre, grey.
    fn sphere_decoder(device: &Device) -> FieldDecoder {
        let cfg = FieldConfig { prior: art_render::field::Prior::Sphere, ..FieldConfig::default() };
        let zero = |i: usize, o: usize| {
            LinearConfig::new(i, o).with_initializer(Initializer::Zeros).init(device)
        };
        let (f, h) = (cfg.feature_width(), cfg.hidden);
        FieldDecoder {
            sdf_hidden: zero(f, h),
            sdf_out: zero(h, 1),
            rgb_hidden: zero(f, h),
            rgb_out: zero(h, 3),
            config: cfg,
        }
    }

    fn part(center: Vec3, joint: Option<Joint>) -> Part {
        Part {
            name: "p".into(),
            bbox: Aabb { center, size: Vec3::repeat(0.4) },
            joint,
            values: vec![0.0],
            mesh: None,
        }
    }

    /// Three spheres: the base at the origin, a revolute part at (0.5, 0, 0)
    /// hinged on the z axis through the origin, a prismatic part at
    /// (0, −0.5, 0) sliding along x.
    fn spheres(device: &Device) -> (FieldFile, ArticulatedObject) {
        let centers = [Vec3::zeros(), Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.0, -0.5, 0.0)];
        let z = UnitVec3::new_normalize(Vec3::z());
        let x = UnitVec3::new_normalize(Vec3::x());
        let object = ArticulatedObject {
            radius: 1.0,
            category: None,
            capture_from_object: None,
            parts: vec![
                part(centers[0], None),
                part(
                    centers[1],
                    Some(Joint {
                        kind: JointKind::Revolute,
                        axis: z,
                        pivot: Vec3::zeros(),
                        limits: [0.0, 2.0],
                    }),
                ),
                part(
                    centers[2],
                    Some(Joint {
                        kind: JointKind::Prismatic,
                        axis: x,
                        pivot: centers[2],
                        limits: [0.0, 0.5],
                    }),
                ),
            ],
        };
        let flat: Vec<f32> = centers.iter().flat_map(|c| c.iter().map(|&v| v as f32)).collect();
        let field = FieldFile {
            planes: Param::from_tensor(Tensor::zeros([3, 6, 16, 4, 4], device)),
            center: Param::from_tensor(Tensor::from_data(TensorData::new(flat, [3, 3]), device)),
            size: Param::from_tensor(Tensor::full([3, 3], 0.4, device)),
            decoder: sphere_decoder(device),
        };
        (field, object)
    }

    /// The volume render poses each part where `art_core`'s forward
    /// kinematics (the mesh path's) puts it, seen through the camera as
    /// `Camera::project` sees it.
    #[test]
    fn field_render_poses_parts_like_the_kinematics() {
        let dev = Device::flex();
        let (field, object) = spheres(&dev);
        // an oblique camera (not symmetric in the image's axes)
        let k = Intrinsics::from_fov(48, 40, 0.9);
        let camera = Camera::look_at(k, Vec3::new(0.7, -1.6, 2.2), Vec3::new(0.1, -0.1, 0.0));
        let values = [0.0, std::f64::consts::FRAC_PI_2, 0.3];
        let parts = field_parts(&field, &object, &values).expect("parts");
        let opts = FieldRenderOptions { chunk: 500, ..Default::default() };
        let img = render_field(&field, &parts, &camera, [1.0, 0.0, 0.0], &opts).expect("render");
        assert_eq!((img.width, img.height, img.rgb.len(), img.opacity.len()), (48, 40, 5760, 1920));
        let opacity_at = |p: Vec3| {
            let (px, py, _) = camera.project(&p).expect("in front");
            img.opacity[py as usize * 48 + px as usize]
        };
        for (p, &v) in object.parts.iter().zip(&values) {
            let posed = p.world_from_rest(v).transform_point(&p.bbox.center.into());
            assert!(opacity_at(posed.coords) > 0.9, "posed centre {posed:?}");
            if v != 0.0 {
                assert!(opacity_at(p.bbox.center) < 0.05, "rest centre {:?}", p.bbox.center);
            }
        }
        // three discs of radius 0.1 seen from ~2.8 units: a small share of
        // the image; the rest is the (red) background
        let covered = img.opacity.iter().filter(|&&a| a > 0.5).count();
        assert!(covered > 20 && covered < 300, "{covered}");
        assert!(img.rgb[..3] == [1.0, 0.0, 0.0], "{:?}", &img.rgb[..3]);
        let errs = field_parts(&field, &object, &values[..2]);
        assert!(matches!(errs, Err(ReconError::Input(_))));
    }
    #[test]
    fn field_file_round_trips_and_bad_files_are_named() {
        let dev = Device::flex();
        let (field, _) = spheres(&dev);
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("field.safetensors");
        let cfg = serde_json::to_string(&field.decoder.config).expect("json");
        let mut store =
            SafetensorsStore::from_file(&path).metadata(FIELD_CONFIG_KEY, cfg).overwrite(true);
        field.clone().save_into(&mut store).expect("save");
        let back = load_field(&path, &dev).expect("load");
        assert_eq!(back.planes.dims(), [3, 6, 16, 4, 4]);
        let v = |t: Tensor<2>| t.into_data().iter::<f32>().collect::<Vec<_>>();
        assert_eq!(v(back.center.val()), v(field.center.val()));
        assert_eq!(back.decoder.config, field.decoder.config);

        let msg = |p: &Path| load_field(p, &dev).expect_err("must fail").to_string();
        let missing = dir.path().join("nope.safetensors");
        let m = msg(&missing);
        assert!(m.contains("nope.safetensors") && m.contains("does not exist"), "{m}");
        let garbage = dir.path().join("garbage.safetensors");
        std::fs::write(&garbage, b"\x10\0\0\0\0\0\0\0not json at all!").expect("write");
        let m = msg(&garbage);
        assert!(m.contains("garbage.safetensors") && m.contains("not a safetensors file"), "{m}");
        let bytes = std::fs::read(&path).expect("read");
        let truncated = dir.path().join("truncated.safetensors");
        std::fs::write(&truncated, &bytes[..bytes.len() - 100]).expect("write");
        let m = msg(&truncated);
        assert!(m.contains("truncated.safetensors"), "{m}");
        // weights without the field's metadata
        let plain = dir.path().join("plain.safetensors");
        let mut store = SafetensorsStore::from_file(&plain).overwrite(true);
        field.save_into(&mut store).expect("save");
        let m = msg(&plain);
        assert!(m.contains("plain.safetensors") && m.contains(FIELD_CONFIG_KEY), "{m}");
    }
}
