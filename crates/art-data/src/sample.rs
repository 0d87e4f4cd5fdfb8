//! One dataset sample (FORMATS.md, "A dataset sample"): an object sequence
//! rendered as a capture (input views per state: RGB, mask, depth, part
//! index), each part rendered alone at the supervision resolution, optional
//! extra supervision views (`supervise/`: per-part images from cameras that
//! are not network inputs), held-out novel views, and the ground truth
//! (parts.json, URDF, meshes, GLB). The whole folder is written atomically.

use crate::cameras::{input_cameras, novel_cameras, CameraRanges};
use crate::categories::{build_object, Category, ObjectSpec};
use crate::looks::{degrade, restyle, Looks, LooksMode};
use crate::trajectory::draw_states;
use art_core::atomic::AtomicDir;
use art_core::camera::Camera;
use art_core::formats::capture::{matrix_from_rigid, write_transforms, FrameEntry, TransformsFile};
use art_core::formats::write_object_files;
use art_core::ArticulatedObject;
use art_raster::{MeshInstance, Render, RenderSettings, Renderer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::time::Instant;

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error("encoding {what}: {source}")]
    Encode { what: String, source: art_raster::EncodeError },
    #[error("{0}")]
    Invalid(String),
}

/// How every sample is rendered (the `art generate` flags).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleSettings {
    /// Input views per state (V).
    pub views: usize,
    /// Articulation states per sequence (T).
    pub states: usize,
    /// Held-out views per state.
    pub novel: usize,
    /// Extra supervision views per state (0: none): random cameras drawn
    /// like the inputs' but not given to the network, each with its
    /// per-part images, written to `supervise/` (beyond FORMATS.md's
    /// sample, which it leaves as it is). The LRM practice of supervising
    /// on other views than the inputs: without them the field is never
    /// told what the faces that no input sees look like.
    pub supervision: usize,
    /// Input resolution (square).
    pub res: u32,
    /// Per-part supervision resolution (default 2 × `res`).
    pub sup_res: u32,
    pub cameras: CameraRanges,
    pub background: [f32; 3],
    /// Radius `r` of the bounding sphere.
    pub radius: f64,
    /// Plain looks (`cameras`, `background`, `res` and the default light as
    /// they are) or random ones drawn per sequence ([`crate::looks`]).
    pub looks: LooksMode,
}

impl Default for SampleSettings {
    fn default() -> Self {
        SampleSettings {
            views: 4,
            states: 2,
            novel: 8,
            supervision: 0,
            res: 128,
            sup_res: 256,
            cameras: CameraRanges::default(),
            background: [1.0; 3],
            radius: 1.0,
            looks: LooksMode::Plain,
        }
    }
}

/// Largest input resolution random looks may render at.
pub const MAX_INPUT_RES: u32 = 2048;

/// What writing one sample cost.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleStats {
    pub images: usize,
    pub render_s: f64,
    pub encode_s: f64,
    pub total_s: f64,
}

/// splitmix64: a fixed, platform-independent mix for deriving seeds.
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_add(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of `text`: a fixed hash of a name into a seed.
pub(crate) fn fnv1a(text: &str) -> u64 {
    text.bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3))
}

fn category_id(c: Category) -> u64 {
    fnv1a(c.name())
}

/// The object of `(category, object_seed)`: the same whatever the sequence.
pub fn object_for(category: Category, object_seed: u64, radius: f64) -> ObjectSpec {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(category_id(category), object_seed));
    build_object(category, &mut rng, radius)
}

/// A sequence of an object: the object with its per-state values, and the
/// input cameras per state `cameras[t][v]`.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// How it is rendered (plain, or drawn for this sequence).
    pub looks: Looks,
    pub object: ArticulatedObject,
    pub cameras: Vec<Vec<Camera>>,
    /// Extra supervision cameras per state `supervision[t][v]`.
    pub supervision: Vec<Vec<Camera>>,
    pub novel: Vec<Camera>,
    /// Where an imported asset came from (`gt/source.json`); `None` for the
    /// generator's own objects.
    pub source: Option<crate::assets::SourceMap>,
}

/// Seed-stream tag of the extra supervision cameras.
const SUPERVISION_STREAM: u64 = 0x5355_5045_5256;
/// Seed-stream tag of the random looks.
const LOOKS_STREAM: u64 = 0x004C_4F4F_4B53;
/// Seed-stream tag of the input images' noise.
const NOISE_STREAM: u64 = 0x004E_4F49_5345;

/// Draws sequence `sequence` of an object.
pub fn sequence_for(
    category: Category,
    object_seed: u64,
    sequence: u64,
    s: &SampleSettings,
) -> Sequence {
    let spec = object_for(category, object_seed, s.radius);
    sequence_of(spec, mix(category_id(category), object_seed), sequence, s)
}

/// Draws sequence `sequence` of an imported asset (its object normalised
/// into `s.radius`): the states, cameras and looks from the asset's name.
pub fn sequence_for_asset(
    imported: &crate::assets::Imported,
    name: &str,
    sequence: u64,
    s: &SampleSettings,
) -> Sequence {
    let mut seq = sequence_of(imported.spec.clone(), fnv1a(&format!("asset:{name}")), sequence, s);
    seq.source = Some(imported.source.clone());
    seq
}

/// Draws sequence `sequence` of the object `spec` whose seed is `object_id`.
fn sequence_of(spec: ObjectSpec, object_id: u64, sequence: u64, s: &SampleSettings) -> Sequence {
    let sequence_seed = mix(object_id, sequence + 1);
    let mut rng = ChaCha8Rng::seed_from_u64(sequence_seed);
    let values = draw_states(&spec, s.states, &mut rng);
    let mut object = spec.object;
    for (p, v) in object.parts.iter_mut().zip(values) {
        p.values = v;
    }
    // The looks from a stream of their own: the object, its states and the
    // camera draws below are the same whatever the looks.
    let looks = match s.looks {
        LooksMode::Plain => Looks::plain(s.res, &s.cameras, s.background),
        LooksMode::Random => {
            let mut looks_rng = ChaCha8Rng::seed_from_u64(mix(sequence_seed, LOOKS_STREAM));
            Looks::draw(&mut looks_rng, s.res, MAX_INPUT_RES)
        }
    };
    restyle(&mut object, &looks);
    let (res, ranges) = (looks.input_res, looks.cameras());
    let cameras =
        (0..s.states).map(|_| input_cameras(&mut rng, s.views, res, &ranges, s.radius)).collect();
    // A stream of its own, so that the inputs of a seed stay what they were
    // with or without extra supervision views.
    let mut sup_rng = ChaCha8Rng::seed_from_u64(mix(sequence_seed, SUPERVISION_STREAM));
    let supervision = (0..s.states)
        .map(|_| input_cameras(&mut sup_rng, s.supervision, res, &ranges, s.radius))
        .collect();
    // Held-out views: the settings' cameras, whatever the looks, so that
    // every sample is scored from the same kind of viewpoint.
    let novel = novel_cameras(s.novel, s.res, &s.cameras, s.radius);
    Sequence { looks, object, cameras, supervision, novel, source: None }
}

/// The instances of `object` posed at state `t` (only part `only`, if given).
pub fn posed_instances(
    object: &ArticulatedObject,
    t: usize,
    only: Option<usize>,
) -> Vec<MeshInstance<'_>> {
    MeshInstance::object_at(object, &object.values_at_state(t))
        .into_iter()
        .filter(|i| only.is_none_or(|o| o == i.part as usize))
        .collect()
}

struct Writer<'a> {
    dir: &'a Path,
    stats: SampleStats,
}

impl Writer<'_> {
    fn png(
        &mut self,
        rel: &str,
        what: &str,
        encode: impl FnOnce() -> Result<Vec<u8>, art_raster::EncodeError>,
    ) -> Result<(), DataError> {
        let t = Instant::now();
        let bytes = encode()
            .map_err(|source| DataError::Encode { what: format!("{what} {rel}"), source })?;
        self.stats.encode_s += t.elapsed().as_secs_f64();
        let path = self.dir.join(rel);
        std::fs::write(&path, bytes).map_err(|e| art_core::Error::io(&path, e))?;
        self.stats.images += 1;
        Ok(())
    }

    fn render(
        &mut self,
        renderer: &mut Renderer,
        inst: &[MeshInstance],
        cam: &Camera,
        settings: &RenderSettings,
    ) -> Render {
        let t = Instant::now();
        let r = renderer.render(inst, cam, settings);
        self.stats.render_s += t.elapsed().as_secs_f64();
        r
    }
}

fn frame_entry(cam: &Camera, file_path: String) -> FrameEntry {
    FrameEntry {
        file_path,
        transform_matrix: matrix_from_rigid(&cam.world_from_camera),
        ..Default::default()
    }
}

fn intrinsics_file(
    cam: &Camera,
    part_count: Option<usize>,
    background: [f32; 3],
    frames: Vec<FrameEntry>,
) -> TransformsFile {
    let k = cam.intrinsics;
    TransformsFile {
        fl_x: Some(k.fl_x),
        fl_y: Some(k.fl_y),
        cx: Some(k.cx),
        cy: Some(k.cy),
        w: Some(k.width),
        h: Some(k.height),
        part_count: part_count.map(|n| n as i64),
        background: Some(background.map(|c| c as f64)),
        frames,
        ..Default::default()
    }
}

fn mkdirs(root: &Path, dirs: &[&str]) -> Result<(), DataError> {
    for d in dirs {
        let p = root.join(d);
        std::fs::create_dir_all(&p).map_err(|e| art_core::Error::io(&p, e))?;
    }
    Ok(())
}

/// Renders and writes the views `cameras[t][v]` of a sample under `prefix`
/// (`""` for the input views, which also get depth and part-index maps):
/// the composite RGB and mask, and every part alone at the supervision
/// resolution. Returns their `transforms.json` frames (paths relative to
/// the folder of `prefix`).
fn write_views(
    w: &mut Writer,
    renderer: &mut Renderer,
    settings: &RenderSettings,
    seq: &Sequence,
    cameras: &[Vec<Camera>],
    s: &SampleSettings,
    prefix: &str,
    noise_seed: u64,
) -> Result<Vec<FrameEntry>, DataError> {
    let obj = &seq.object;
    let inputs = prefix.is_empty();
    let mut frames = vec![];
    let degraded = seq.looks.blur_sigma > 0.0 || seq.looks.noise_std > 0.0;
    let mut noise = degraded.then(|| ChaCha8Rng::seed_from_u64(noise_seed));
    for (t, cams) in cameras.iter().enumerate() {
        let all = posed_instances(obj, t, None);
        for (v, cam) in cams.iter().enumerate() {
            let name = format!("s{t}_v{v}");
            let mut r = w.render(renderer, &all, cam, settings);
            if inputs {
                if let Some(rng) = noise.as_mut() {
                    let (width, height) = (r.width as usize, r.height as usize);
                    let l = &seq.looks;
                    degrade(&mut r.rgb, width, height, l.blur_sigma, l.noise_std, rng);
                }
            }
            w.png(&format!("{prefix}images/{name}.png"), "image", || r.rgb_png())?;
            w.png(&format!("{prefix}masks/{name}.png"), "mask", || r.mask_png())?;
            let mut f = frame_entry(cam, format!("images/{name}.png"));
            f.mask_path = Some(format!("masks/{name}.png"));
            if inputs {
                w.png(&format!("depth/{name}.png"), "depth", || r.depth_png())?;
                w.png(&format!("partmasks/{name}.png"), "part index", || r.part_png())?;
                f.depth_path = Some(format!("depth/{name}.png"));
                f.partmask_path = Some(format!("partmasks/{name}.png"));
            }
            let scale = s.sup_res as f64 / cam.intrinsics.width as f64;
            let sup_cam = Camera {
                intrinsics: cam.intrinsics.cropped_resized(0.0, 0.0, scale, s.sup_res, s.sup_res),
                ..*cam
            };
            let (mut part_paths, mut part_depth_paths) = (vec![], vec![]);
            for k in 0..obj.parts.len() {
                let one = posed_instances(obj, t, Some(k));
                let r = w.render(renderer, &one, &sup_cam, settings);
                let rel = format!("parts/{name}_p{k}.png");
                w.png(&format!("{prefix}{rel}"), "part image", || r.rgba_png())?;
                part_paths.push(rel);
                let rel = format!("partdepth/{name}_p{k}.png");
                w.png(&format!("{prefix}{rel}"), "part depth", || r.depth_png())?;
                part_depth_paths.push(rel);
            }
            f.part_paths = Some(part_paths);
            f.part_depth_paths = Some(part_depth_paths);
            f.state = Some(t as i64);
            frames.push(f);
        }
    }
    Ok(frames)
}

/// Renders and writes one sample folder at `out` (atomically).
pub fn write_sample(
    seq: &Sequence,
    s: &SampleSettings,
    robot_name: &str,
    out: &Path,
) -> Result<SampleStats, DataError> {
    let start = Instant::now();
    let atomic = AtomicDir::create(out)?;
    let root_buf = atomic.path().to_path_buf();
    let root = root_buf.as_path();
    mkdirs(
        root,
        &["images", "masks", "depth", "partmasks", "parts", "partdepth", "novel/images", "gt"],
    )?;
    let mut w = Writer { dir: root, stats: SampleStats::default() };
    let mut renderer = Renderer::new();
    let background = seq.looks.background;
    let settings =
        RenderSettings { background, lighting: seq.looks.lighting(), ..Default::default() };
    let obj = &seq.object;
    // From the sample's name: the same noise whatever order samples are
    // written in.
    let noise_seed = mix(fnv1a(robot_name), NOISE_STREAM);
    let frames =
        write_views(&mut w, &mut renderer, &settings, seq, &seq.cameras, s, "", noise_seed)?;
    let first = seq
        .cameras
        .first()
        .and_then(|c| c.first())
        .ok_or_else(|| DataError::Invalid("a sample needs at least one view".into()))?;
    write_transforms(
        &intrinsics_file(first, Some(obj.parts.len()), background, frames),
        &root.join("transforms.json"),
    )?;
    if let Some(cam) = seq.supervision.iter().flatten().next() {
        mkdirs(
            root,
            &["supervise/images", "supervise/masks", "supervise/parts", "supervise/partdepth"],
        )?;
        let frames = write_views(
            &mut w,
            &mut renderer,
            &settings,
            seq,
            &seq.supervision,
            s,
            "supervise/",
            noise_seed,
        )?;
        write_transforms(
            &intrinsics_file(cam, Some(obj.parts.len()), background, frames),
            &root.join("supervise/transforms.json"),
        )?;
    }

    // The novel views plainly lit, as the evaluation renders meshes.
    let plain_light = RenderSettings { background, ..Default::default() };
    let mut novel_frames = vec![];
    for t in 0..s.states {
        let all = posed_instances(obj, t, None);
        for (v, cam) in seq.novel.iter().enumerate() {
            let rel = format!("images/s{t}_v{v}.png");
            let r = w.render(&mut renderer, &all, cam, &plain_light);
            w.png(&format!("novel/{rel}"), "novel image", || r.rgb_png())?;
            let mut f = frame_entry(cam, rel);
            f.state = Some(t as i64);
            novel_frames.push(f);
        }
    }
    if let Some(cam) = seq.novel.first() {
        write_transforms(
            &intrinsics_file(cam, Some(obj.parts.len()), background, novel_frames),
            &root.join("novel/transforms.json"),
        )?;
    }
    write_object_files(obj, &root.join("gt"), robot_name)?;
    if let Some(source) = &seq.source {
        let path = root.join("gt/source.json");
        let text = serde_json::to_string_pretty(source)
            .map_err(|e| DataError::Invalid(format!("{}: {e}", path.display())))?;
        std::fs::write(&path, text).map_err(|e| art_core::Error::io(&path, e))?;
    }
    if seq.looks.mode == LooksMode::Random {
        let meta = serde_json::json!({ "looks": seq.looks });
        let path = root.join("meta.json");
        let text = serde_json::to_string_pretty(&meta)
            .map_err(|e| DataError::Invalid(format!("{}: {e}", path.display())))?;
        std::fs::write(&path, text).map_err(|e| art_core::Error::io(&path, e))?;
    }
    atomic.commit()?;
    w.stats.total_s = start.elapsed().as_secs_f64();
    Ok(w.stats)
}
