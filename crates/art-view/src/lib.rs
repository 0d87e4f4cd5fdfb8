//! `art view`: one self-contained HTML page — no network, CDN or server —
//! that shows an object folder (a reconstruction, or a sample's `gt/`) in a
//! WebGL2 viewer written for this project (`web/viewer.js`): orbit, pan and
//! zoom, one slider per joint, a button per observed state, joint arrows,
//! per-part colours and a part list. A second folder (the truth) can sit
//! beside or over the first with its joints linked, and a capture's cameras
//! can be looked through.
//!
//! The page embeds the meshes as base64 typed arrays and a small JSON scene.
//! The joint maths the page uses is `web/pose.js`, the one file the interop
//! test also runs under Node against MuJoCo's body poses.

use art_core::formats::{capture::Capture, parts_json};
use art_core::{ArticulatedObject, Motion, TriMesh};
use base64::Engine as _;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The page's `<script id="art-scene">` JSON, versioned.
pub const SCENE_FORMAT: &str = "art-view/1";

/// A texture embedded as it is only up to this PNG size; a larger one (a
/// reconstruction's baked atlas) becomes vertex colours, which is several
/// times smaller and looks the same at the meshes' resolution.
pub const TEXTURE_BUDGET_BYTES: usize = 512 * 1024;

const PAGE: &str = include_str!("../web/view.html");
const STYLE: &str = include_str!("../web/viewer.css");
const POSE_JS: &str = include_str!("../web/pose.js");
const VIEWER_JS: &str = include_str!("../web/viewer.js");

/// What can go wrong while making a page. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(transparent)]
    Core(#[from] art_core::Error),
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
}

/// What to put on the page beside the object itself.
#[derive(Debug, Clone, Default)]
pub struct ViewOptions {
    /// A second object folder (parts.json + meshes), shown beside or over
    /// the first with its joints linked: usually the truth, `SAMPLE/gt`.
    pub compare: Option<PathBuf>,
    /// A capture (folder or transforms.json) whose cameras the page can look
    /// through, each at its frame's state.
    pub capture: Option<PathBuf>,
    /// The page title (default: the object folder's name).
    pub title: Option<String>,
}

/// The capture a folder belongs to, if it is a dataset sample's `gt/`: the
/// sample folder itself, when it holds a transforms.json.
pub fn sample_capture_of(object_dir: &Path) -> Option<PathBuf> {
    let is_gt = object_dir.file_name().is_some_and(|n| n == "gt");
    let sample = object_dir.parent()?;
    (is_gt && sample.join("transforms.json").is_file()).then(|| sample.to_path_buf())
}

/// The whole page for `object_dir`.
pub fn view_html(object_dir: &Path, opts: &ViewOptions) -> Result<String, ViewError> {
    let mut objects = vec![scene_object(object_dir, "prediction")?];
    if let Some(other) = &opts.compare {
        objects.push(scene_object(other, "truth")?);
    } else if object_dir.file_name().is_some_and(|n| n == "gt") {
        objects[0].label = "truth".into();
    }
    let (cameras, background) = match &opts.capture {
        Some(c) => scene_cameras(c)?,
        None => (Vec::new(), [1.0; 3]),
    };
    let title = opts.title.clone().unwrap_or_else(|| folder_title(object_dir));
    let scene = Scene { format: SCENE_FORMAT, title: title.clone(), background, objects, cameras };
    let json = serde_json::to_string(&scene).map_err(|e| ViewError::Input {
        path: object_dir.to_path_buf(),
        message: format!("cannot encode the scene: {e}"),
    })?;
    // `</` inside a <script> would end it; `<\/` is the same JSON string.
    let json = json.replace("</", "<\\/");
    Ok(PAGE
        .replace("{{TITLE}}", &html_escape(&title))
        .replace("{{STYLE}}", STYLE)
        .replace("{{POSE_JS}}", POSE_JS)
        .replace("{{VIEWER_JS}}", VIEWER_JS)
        .replace("{{SCENE}}", &json))
}

/// Writes the page to `out` atomically; returns its size in bytes.
pub fn write_view(object_dir: &Path, opts: &ViewOptions, out: &Path) -> Result<usize, ViewError> {
    let html = view_html(object_dir, opts)?;
    art_core::atomic::write_file(out, html.as_bytes())?;
    Ok(html.len())
}

/// Whether `path` is a page `art view` wrote (its generator tag is within
/// the first kilobyte), so that `-o` may replace it.
pub fn is_view_page(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 1024];
    let n = std::fs::File::open(path).and_then(|mut f| f.read(&mut head)).unwrap_or(0);
    String::from_utf8_lossy(&head[..n]).contains(GENERATOR_TAG)
}

/// The `<meta>` tag that marks the pages `art view` writes.
const GENERATOR_TAG: &str = "<meta name=\"generator\" content=\"art view\">";

#[derive(Debug, Serialize)]
struct Scene {
    format: &'static str,
    title: String,
    background: [f32; 3],
    objects: Vec<SceneObject>,
    cameras: Vec<SceneCamera>,
}

#[derive(Debug, Serialize)]
struct SceneObject {
    label: String,
    source: String,
    radius: f64,
    state_count: usize,
    parts: Vec<ScenePart>,
}

#[derive(Debug, Serialize)]
struct ScenePart {
    index: usize,
    name: String,
    motion: &'static str,
    bbox_center: [f64; 3],
    bbox_size: [f64; 3],
    axis: Option<[f64; 3]>,
    pivot: Option<[f64; 3]>,
    limits: Option<[f64; 2]>,
    values: Vec<f64>,
    /// The existence head's probability (reconstructions with scores.json).
    existence: Option<f64>,
    mesh: Option<SceneMesh>,
}

/// A mesh as base64 little-endian typed arrays.
#[derive(Debug, Serialize)]
struct SceneMesh {
    vertices: usize,
    triangles: usize,
    /// `Float32Array`, xyz per vertex, rest-state object frame.
    positions: String,
    /// `Uint32Array`, three per triangle.
    indices: String,
    /// `Float32Array`, uv per vertex (OBJ convention, v = 0 at the bottom).
    uvs: Option<String>,
    /// `Uint8Array`, rgb per vertex.
    colors: Option<String>,
    /// `data:image/png;base64,…`.
    texture: Option<String>,
    base_color: [f32; 3],
}

#[derive(Debug, Serialize)]
struct SceneCamera {
    label: String,
    state: usize,
    width: u32,
    height: u32,
    fl_x: f64,
    fl_y: f64,
    cx: f64,
    cy: f64,
    /// Row-major camera-to-world (NeRF convention: the camera looks down −Z).
    world_from_camera: [[f64; 4]; 4],
}

fn folder_title(dir: &Path) -> String {
    let canon = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    match name(&canon) {
        // `SAMPLE/gt` is best named by its sample
        Some(n) if n == "gt" => canon.parent().and_then(name).map_or(n, |s| format!("{s} (truth)")),
        Some(n) => n,
        None => "art".into(),
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn f32_bytes(values: impl Iterator<Item = f32>) -> Vec<u8> {
    values.flat_map(f32::to_le_bytes).collect()
}

/// Existence probabilities per part from `scores.json`, when the folder has
/// one (`art reconstruct` writes it).
fn existence_scores(dir: &Path) -> Result<Option<Vec<f64>>, ViewError> {
    #[derive(serde::Deserialize)]
    struct Scores {
        existence: Vec<f64>,
    }
    let path = dir.join("scores.json");
    if !path.is_file() {
        return Ok(None);
    }
    let s: Scores = art_core::error::read_json(&path)?;
    Ok(Some(s.existence))
}

fn scene_object(dir: &Path, label: &str) -> Result<SceneObject, ViewError> {
    let obj: ArticulatedObject = parts_json::read_parts_json(&dir.join("parts.json"), true)?;
    let existence = existence_scores(dir)?;
    let parts = obj
        .parts
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mesh =
                p.mesh.as_ref().map(|m| encode_mesh(m, &dir.join("parts.json"))).transpose()?;
            let v3 = |v: &art_core::Vec3| [v.x, v.y, v.z];
            Ok(ScenePart {
                index: k,
                name: p.name.clone(),
                motion: p.motion().as_str(),
                bbox_center: v3(&p.bbox.center),
                bbox_size: v3(&p.bbox.size),
                axis: p.joint.map(|j| v3(&j.axis.into_inner())),
                pivot: p.joint.map(|j| v3(&j.pivot)),
                limits: p.joint.map(|j| j.limits),
                values: p.values.clone(),
                existence: existence.as_ref().and_then(|e| e.get(k).copied()),
                mesh,
            })
        })
        .collect::<Result<Vec<_>, ViewError>>()?;
    debug_assert!(parts.first().is_none_or(|p| p.motion == Motion::Static.as_str()));
    Ok(SceneObject {
        label: label.into(),
        source: folder_title(dir),
        radius: obj.radius,
        state_count: obj.state_count(),
        parts,
    })
}

/// Encodes one mesh. A small texture travels as it is (PNG); a large one is
/// baked into vertex colours, with the corners that share a position welded
/// into one vertex (a reconstruction's OBJ has three vertices per triangle
/// for its texture atlas).
fn encode_mesh(mesh: &TriMesh, source: &Path) -> Result<SceneMesh, ViewError> {
    let nv = mesh.positions.len();
    let bad = |message: String| ViewError::Input { path: source.to_path_buf(), message };
    if let Some(t) = mesh.triangles.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
        return Err(bad(format!("a mesh triangle {t:?} indexes past its {nv} vertices")));
    }
    let uvs = mesh.uvs.as_ref().filter(|u| u.len() == nv);
    let colors = mesh.colors.as_ref().filter(|c| c.len() == nv);
    let texture_png = match (&mesh.texture, uvs) {
        (Some(t), Some(_)) => Some(art_core::formats::obj::texture_png_bytes(t)?),
        _ => None,
    };
    let to_u8 = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    match texture_png {
        Some(png) if png.len() > TEXTURE_BUDGET_BYTES => {
            let (tex, uvs) = (mesh.texture.as_ref(), uvs);
            let corner_color = |i: usize| -> [f32; 3] {
                let t = match (tex, uvs) {
                    (Some(t), Some(u)) => t.sample(u[i][0], u[i][1]),
                    _ => [1.0; 3],
                };
                let c = colors.map_or([1.0; 3], |c| c[i]);
                std::array::from_fn(|k| t[k] * c[k])
            };
            let mut index_of: HashMap<[u32; 3], u32> = HashMap::new();
            let mut positions: Vec<[f32; 3]> = Vec::new();
            let mut sums: Vec<([f32; 3], f32)> = Vec::new();
            let mut remap = Vec::with_capacity(nv);
            for (i, p) in mesh.positions.iter().enumerate() {
                let key = p.map(f32::to_bits);
                let j = *index_of.entry(key).or_insert_with(|| {
                    positions.push(*p);
                    sums.push(([0.0; 3], 0.0));
                    (positions.len() - 1) as u32
                });
                let c = corner_color(i);
                let s = &mut sums[j as usize];
                (0..3).for_each(|k| s.0[k] += c[k]);
                s.1 += 1.0;
                remap.push(j);
            }
            let indices = mesh.triangles.iter().flat_map(|t| t.map(|i| remap[i as usize]));
            let colors: Vec<u8> = sums.iter().flat_map(|(s, n)| s.map(|c| to_u8(c / n))).collect();
            Ok(SceneMesh {
                vertices: positions.len(),
                triangles: mesh.triangles.len(),
                positions: b64(&f32_bytes(positions.iter().flatten().copied())),
                indices: b64(&indices.flat_map(u32::to_le_bytes).collect::<Vec<u8>>()),
                uvs: None,
                colors: Some(b64(&colors)),
                texture: None,
                base_color: mesh.base_color,
            })
        }
        png => Ok(SceneMesh {
            vertices: nv,
            triangles: mesh.triangles.len(),
            positions: b64(&f32_bytes(mesh.positions.iter().flatten().copied())),
            indices: b64(&mesh
                .triangles
                .iter()
                .flatten()
                .flat_map(|i| i.to_le_bytes())
                .collect::<Vec<u8>>()),
            uvs: png.as_ref().and(uvs).map(|u| b64(&f32_bytes(u.iter().flatten().copied()))),
            colors: colors
                .map(|c| b64(&c.iter().flatten().map(|&v| to_u8(v)).collect::<Vec<u8>>())),
            texture: png.map(|p| format!("data:image/png;base64,{}", b64(&p))),
            base_color: mesh.base_color,
        }),
    }
}

fn scene_cameras(capture: &Path) -> Result<(Vec<SceneCamera>, [f32; 3]), ViewError> {
    let cap = Capture::read(capture)?;
    let cameras = cap
        .frames
        .iter()
        .map(|f| {
            let k = &f.camera.intrinsics;
            let m = art_core::formats::capture::matrix_from_rigid(&f.camera.world_from_camera);
            let label =
                f.image.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
            SceneCamera {
                label,
                state: f.state,
                width: k.width,
                height: k.height,
                fl_x: k.fl_x,
                fl_y: k.fl_y,
                cx: k.cx,
                cy: k.cy,
                world_from_camera: m,
            }
        })
        .collect();
    Ok((cameras, cap.background))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(dir: &Path) {
        let obj = art_core::example::example_object();
        art_core::formats::write_object_folder(&obj, dir, "example").expect("write the example");
    }

    /// The JSON scene inside a page.
    fn scene_of(html: &str) -> serde_json::Value {
        let start = html.find("id=\"art-scene\">").expect("scene tag") + "id=\"art-scene\">".len();
        let end = start + html[start..].find("</script>").expect("scene end");
        serde_json::from_str(&html[start..end]).expect("scene JSON")
    }

    #[test]
    fn the_page_embeds_every_part_and_its_joint() {
        let tmp = tempfile::tempdir().expect("tempdir");
        example(tmp.path());
        let html = view_html(tmp.path(), &ViewOptions::default()).expect("page");
        assert!(!html.contains("{{"), "every placeholder is filled");
        assert!(!html.contains("http://") && !html.contains("https://"), "nothing is fetched");
        let scene = scene_of(&html);
        assert_eq!(scene["format"], SCENE_FORMAT);
        let parts = scene["objects"][0]["parts"].as_array().expect("parts");
        let obj = art_core::example::example_object();
        assert_eq!(parts.len(), obj.parts.len());
        for (p, q) in parts.iter().zip(&obj.parts) {
            assert_eq!(p["motion"], q.motion().as_str());
            let mesh = &p["mesh"];
            let positions = base64::engine::general_purpose::STANDARD
                .decode(mesh["positions"].as_str().expect("positions"))
                .expect("base64");
            let m = q.mesh.as_ref().expect("the example has meshes");
            assert_eq!(positions.len(), m.positions.len() * 12);
            let first = f32::from_le_bytes(positions[..4].try_into().expect("4 bytes"));
            assert_eq!(first, m.positions[0][0]);
        }
    }

    #[test]
    fn a_large_texture_becomes_welded_vertex_colours() {
        // two triangles of a quad, unwelded (six corners), with a big noisy
        // texture: the page gets four vertices with colours, no texture
        let n = 1024u32;
        let mut rgb = Vec::with_capacity((n * n * 3) as usize);
        let mut x: u32 = 1;
        for _ in 0..n * n * 3 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            rgb.push((x >> 24) as u8);
        }
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let mesh = TriMesh {
            positions: vec![p[0], p[1], p[2], p[0], p[2], p[3]],
            triangles: vec![[0, 1, 2], [3, 4, 5]],
            uvs: Some(vec![[0.1, 0.1]; 6]),
            colors: None,
            base_color: [1.0; 3],
            texture: Some(art_core::Texture { width: n, height: n, rgb }),
        };
        let m = encode_mesh(&mesh, Path::new("x.obj")).expect("encode");
        assert!(m.texture.is_none() && m.uvs.is_none());
        assert_eq!(m.vertices, 4);
        let colors = base64::engine::general_purpose::STANDARD
            .decode(m.colors.as_deref().expect("colours"))
            .expect("base64");
        assert_eq!(colors.len(), 12);
        let want = mesh.texture.as_ref().expect("texture").sample(0.1, 0.1);
        assert_eq!(colors[0], (want[0] * 255.0).round() as u8);
    }

    #[test]
    fn a_triangle_past_the_vertices_is_an_error_naming_the_file() {
        let mesh = TriMesh {
            positions: vec![[0.0; 3]; 3],
            triangles: vec![[0, 1, 7]],
            ..Default::default()
        };
        let e = encode_mesh(&mesh, Path::new("meshes/part_1.obj")).expect_err("bad index");
        assert!(e.to_string().contains("part_1.obj"), "{e}");
    }

    #[test]
    fn script_closing_tags_in_names_cannot_end_the_scene() {
        let tmp = tempfile::tempdir().expect("tempdir");
        example(tmp.path());
        let opts = ViewOptions { title: Some("</script><b>".into()), ..Default::default() };
        let html = view_html(tmp.path(), &opts).expect("page");
        let scene = scene_of(&html);
        assert_eq!(scene["title"], "</script><b>");
        assert!(html.contains("<title>&lt;/script&gt;&lt;b&gt;</title>"));
    }
}
