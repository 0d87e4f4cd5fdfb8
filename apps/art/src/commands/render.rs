//! `art render`: a reconstruction (or any object folder with parts.json and
//! meshes) posed at a state's values or explicit values, rendered from the
//! cameras of a transforms.json with the generator's rasteriser (or, with
//! --field, the reconstruction's fields with the volume renderer):
//! OUT/view_K.png per camera, and with --gif OUT/animation.gif.

use super::common::per_part_values;
use anyhow::{Context, Result};
use art_core::atomic::claim_output;
use art_core::formats::parts_json;
use std::path::{Path, PathBuf};

/// Arguments of `art render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Object folder (parts.json, meshes/; with --field, field.safetensors).
    pub object: PathBuf,
    /// Pose at the predicted values of this state.
    #[arg(long, conflicts_with = "values")]
    pub state: Option<usize>,
    /// Pose at these values, one per movable part in part order.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub values: Option<Vec<f64>>,
    /// Cameras: a transforms.json (its images need not exist).
    #[arg(long)]
    pub cameras: PathBuf,
    /// Volume-render the reconstruction's field.safetensors (the
    /// predicted SDF and colour fields, all parts composited) with the
    /// differentiable renderer instead of rasterising the meshes.
    #[arg(long)]
    pub field: bool,
    /// Also write animation.gif: the first camera, every joint from its
    /// first to its last state value and back (with --field too).
    #[arg(long)]
    pub gif: bool,
    /// Output folder, written atomically: view_K.png per camera. An
    /// existing one is replaced only if an art command wrote it (or with
    /// --force), never if it holds an input.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Replace OUT even when it is not an art output (see `--out`).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { object, state, values, cameras, field, gif, out, force } = args;
    let _claim = claim_output(&out, &[&object, &cameras], force)?;
    let obj = parts_json::read_parts_json(&object.join("parts.json"), !field)?;
    let per_part = per_part_values(&obj, values, state)?;
    let art_core::formats::capture::CameraSet { cameras: cams, background } =
        art_core::formats::capture::read_cameras(&cameras)?;
    let mut view =
        if field { field_views(&object, &obj, background)? } else { mesh_views(&obj, background) };
    let dir = art_core::atomic::AtomicDir::create(&out)?;
    for (i, (cam, _)) in cams.iter().enumerate() {
        let r = view(cam, &per_part)?;
        std::fs::write(dir.path().join(format!("view_{i}.png")), r.rgb_png()?)?;
    }
    if gif {
        write_gif(&dir.path().join("animation.gif"), &obj, &mut |vals| view(&cams[0].0, vals))?;
    }
    dir.commit()?;
    println!(
        "wrote {} ({} views{})",
        out.display(),
        cams.len(),
        if gif { " + animation.gif" } else { "" }
    );
    Ok(())
}

/// Renders a camera's view of an object posed at per-part values.
type ViewRenderer<'a> =
    Box<dyn FnMut(&art_core::camera::Camera, &[f64]) -> Result<art_raster::Render> + 'a>;

/// `art render`: the object's meshes posed and rasterised with the
/// generator's rasteriser.
fn mesh_views(obj: &art_core::ArticulatedObject, background: [f32; 3]) -> ViewRenderer<'_> {
    use art_raster::{MeshInstance, RenderSettings, Renderer};
    let settings = RenderSettings { background, ..Default::default() };
    let mut renderer = Renderer::new();
    Box::new(move |cam, vals| {
        Ok(renderer.render(&MeshInstance::object_at(obj, vals), cam, &settings))
    })
}

/// `art render --field`: the reconstruction's `field.safetensors` volume
/// rendered with the SDF renderer (CPU, rays in chunks), the parts posed
/// with parts.json's joints.
fn field_views<'a>(
    object: &'a Path,
    obj: &'a art_core::ArticulatedObject,
    background: [f32; 3],
) -> Result<ViewRenderer<'a>> {
    let field =
        art_recon::load_field(&object.join("field.safetensors"), &art_model::default_device())?;
    let opts = art_recon::FieldRenderOptions::default();
    Ok(Box::new(move |cam, vals| {
        let parts = art_recon::field_parts(&field, obj, vals)
            .with_context(|| format!("{}: field and parts.json disagree", object.display()))?;
        let img = art_recon::render_field(&field, &parts, cam, background, &opts)?;
        Ok(art_raster::Render::from_color(img.width, img.height, img.rgb, img.opacity, background))
    }))
}

/// `animation.gif`: 24 frames of `frame(values)`, every joint going from its
/// first to its last state value and back, 80 ms apart.
fn write_gif(
    path: &Path,
    obj: &art_core::ArticulatedObject,
    frame: &mut dyn FnMut(&[f64]) -> Result<art_raster::Render>,
) -> Result<()> {
    let t = obj.state_count().max(1);
    let frames = 24usize;
    let renders = (0..frames)
        .map(|f| {
            // closed → open → closed
            let a = if f < frames / 2 {
                f as f64 / (frames / 2 - 1) as f64
            } else {
                (frames - 1 - f) as f64 / (frames / 2 - 1) as f64
            };
            let vals: Vec<f64> = obj
                .parts
                .iter()
                .map(|p| p.values[0] + (p.values[t - 1] - p.values[0]) * a)
                .collect();
            frame(&vals)
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::write(path, art_raster::encode_gif(&renders, 80)?)?;
    Ok(())
}
