//! The renderer: instances → clipped, projected triangles → two sample grids
//! (supersamples for colour and coverage, pixel centres for depth and part)
//! → a resolve pass that shades each visible triangle once per pixel.

use crate::clip::{ClipPlanes, ClipVert, MAX_POLY};
use crate::raster::TriSetup;
use art_core::camera::{Camera, Intrinsics};
use art_core::{ArticulatedObject, Isometry, TriMesh, Vec3};

mod resolve;

/// One mesh placed in the world, rendered with the given part index.
#[derive(Debug, Clone, Copy)]
pub struct MeshInstance<'a> {
    pub mesh: &'a TriMesh,
    /// Pose of the mesh in the world (the camera's frame of reference).
    pub world_from_mesh: Isometry,
    /// Written to [`Render::part`]; 255 is reserved for the background
    /// ([`BACKGROUND_PART`]). Where surfaces of two instances are at exactly
    /// the same depth, the earlier instance wins.
    pub part: u8,
}

impl<'a> MeshInstance<'a> {
    /// The mesh where it is (identity pose).
    pub fn new(mesh: &'a TriMesh, part: u8) -> Self {
        MeshInstance { mesh, world_from_mesh: Isometry::identity(), part }
    }

    /// The mesh moved by `world_from_mesh`.
    pub fn posed(mesh: &'a TriMesh, world_from_mesh: Isometry, part: u8) -> Self {
        MeshInstance { mesh, world_from_mesh, part }
    }

    /// Every part of `object` that has a mesh, posed at its value in
    /// `values` (one per part, in part order; a missing value is 0), tagged
    /// with its part index.
    pub fn object_at(object: &'a ArticulatedObject, values: &[f64]) -> Vec<Self> {
        object
            .parts
            .iter()
            .enumerate()
            .filter_map(|(k, p)| {
                let v = values.get(k).copied().unwrap_or(0.0);
                p.mesh.as_ref().map(|m| MeshInstance::posed(m, p.world_from_rest(v), k as u8))
            })
            .collect()
    }
}

/// Fixed ambient plus one directional light, flat shading per face
/// ([`face_light`]): Lambert, `albedo · (ambient + diffuse · max(0, n·l))`,
/// plus, where `specular > 0`, a white Blinn–Phong highlight
/// `specular · max(0, n·h)^shininess` with `h` halfway between the light
/// and the direction to the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    pub ambient: f32,
    pub diffuse: f32,
    /// Unit direction from the surface towards the light, in the world frame
    /// (normalised again on use).
    pub direction_to_light: Vec3,
    /// Strength of the highlight (0: none, the default).
    pub specular: f32,
    /// Blinn–Phong exponent of the highlight.
    pub shininess: f32,
}

impl Default for Lighting {
    /// Ambient 0.45, diffuse 0.6, light from the front (−Y), left (−X) and
    /// above (+Z): direction `(−1, −2, 2)/3`; no highlight.
    fn default() -> Self {
        Lighting {
            ambient: 0.45,
            diffuse: 0.6,
            direction_to_light: Vec3::new(-1.0, -2.0, 2.0) / 3.0,
            specular: 0.0,
            shininess: 32.0,
        }
    }
}

/// The light of one face ([`Lighting`]): `(shade, highlight)` for the unit
/// normal `n` turned towards the camera, the unit direction `l` to the light
/// and the unit direction `v` from the face to the camera (all in one
/// frame). A face's colour is `albedo · shade + highlight`, clamped.
pub fn face_light(lighting: &Lighting, n: [f64; 3], l: [f64; 3], v: [f64; 3]) -> (f32, f32) {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cos = dot(n, l).max(0.0) as f32;
    let shade = lighting.ambient + lighting.diffuse * cos;
    if lighting.specular <= 0.0 {
        return (shade, 0.0);
    }
    let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
    let len = dot(h, h).sqrt();
    if len.is_nan() || len <= 1e-12 {
        return (shade, 0.0);
    }
    let nh = (dot(n, h) / len).max(0.0) as f32;
    (shade, lighting.specular * nh.powf(lighting.shininess))
}

/// How to render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Supersamples per pixel along each axis (default 2, i.e. 2×2); clamped
    /// to `1..=8`.
    pub supersample: u32,
    /// Linear RGB in [0, 1] (default white).
    pub background: [f32; 3],
    pub lighting: Lighting,
    /// Near clipping distance along the viewing axis, object units
    /// (default 1e-3). Geometry closer to the camera is cut away.
    pub near: f64,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            supersample: 2,
            background: [1.0; 3],
            lighting: Lighting::default(),
            near: 1e-3,
        }
    }
}

/// Rendered images, row-major with row 0 at the top. `Default` is an empty
/// 0 × 0 render (for [`Renderer::render_into`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Render {
    pub width: u32,
    pub height: u32,
    /// `3 · width · height` linear RGB in [0, 1], composited on the background.
    pub rgb: Vec<f32>,
    /// Coverage: the fraction of the pixel's supersamples the meshes cover.
    pub alpha: Vec<f32>,
    /// Ray depth at the pixel centre: distance from the camera centre to the
    /// nearest surface along the pixel-centre ray; 0 where it hits nothing.
    pub depth: Vec<f32>,
    /// Part index of the nearest surface at the pixel centre, 255 for none.
    /// (`depth` and `part` come from the centre sample alone, so a sliver
    /// can set them where `alpha` is 0, and miss a pixel whose alpha isn't.)
    pub part: Vec<u8>,
    /// The background `rgb` was composited on (to un-composite for RGBA).
    pub background: [f32; 3],
}

impl Render {
    /// An image made elsewhere (e.g. a volume render) as a `Render`, to be
    /// encoded like one: `rgb` composited on `background` and its coverage
    /// `alpha`; no depth (0: no hit) and no part index (255).
    pub fn from_color(
        width: u32,
        height: u32,
        rgb: Vec<f32>,
        alpha: Vec<f32>,
        background: [f32; 3],
    ) -> Render {
        let n = alpha.len();
        Render {
            width,
            height,
            rgb,
            alpha,
            depth: vec![0.0; n],
            part: vec![BACKGROUND_PART; n],
            background,
        }
    }

    /// Resizes to `width × height` and fills with the background.
    fn clear(&mut self, width: u32, height: u32, background: [f32; 3]) {
        let n = width as usize * height as usize;
        (self.width, self.height, self.background) = (width, height, background);
        self.rgb.clear();
        if background[0] == background[1] && background[0] == background[2] {
            self.rgb.resize(3 * n, background[0]);
        } else {
            self.rgb.resize(3 * n, 0.0);
            self.rgb.chunks_exact_mut(3).for_each(|c| c.copy_from_slice(&background));
        }
        for (v, fill) in [(&mut self.alpha, 0.0), (&mut self.depth, 0.0)] {
            v.clear();
            v.resize(n, fill);
        }
        self.part.clear();
        self.part.resize(n, BACKGROUND_PART);
    }
}

/// Part value of background pixels.
pub const BACKGROUND_PART: u8 = 255;

/// Guard band (pixels outside the image) beyond which triangles are clipped.
const GUARD_PX: f64 = 4096.0;
/// Image sizes above this would overflow the fixed-point range.
const MAX_SIZE: u32 = 16384;
const MAX_SUPERSAMPLE: u32 = 8;

/// How a triangle's albedo is found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Albedo {
    /// Constant: the final shaded colour is known.
    Flat([f32; 3]),
    /// `base_color × texture(uv)`.
    Texture,
    /// `base_color × vertex colour`.
    Colors,
    /// `base_color × texture(uv) × vertex colour` (glTF's rule; the
    /// generator's flat pieces sample a white texel and carry their colour).
    TextureColors,
}

/// A clipped, projected triangle with everything the resolve pass needs.
#[derive(Debug, Clone, Copy)]
struct Prim {
    instance: u32,
    part: u8,
    albedo: Albedo,
    /// Lighting factor `ambient + diffuse · max(0, n·l)`.
    shade: f32,
    /// The highlight added to the lit colour ([`face_light`]).
    highlight: f32,
    base: [f32; 3],
    /// Pixel position the attribute planes are relative to (vertex 0).
    origin: [f32; 2],
    /// Affine functions `c + a·dx + b·dy` of the pixel offset from `origin`:
    /// 1/w, then u/w, v/w (texture) or r/w, g/w, b/w (vertex colours). A
    /// ratio of two gives the perspective-correct attribute.
    planes: [[f32; 3]; 6],
    /// The triangle's plane in the camera frame, `n · x = d`.
    plane_n: [f64; 3],
    plane_d: f64,
}

impl Prim {
    /// Fits the attribute planes through the projected vertices.
    fn fit_planes(
        &mut self,
        px: &[[f64; 2]; 3],
        iw: &[f64; 3],
        uv: &[[f32; 2]; 3],
        col: &[[f32; 3]; 3],
    ) {
        let (d1, d2) = (
            [px[1][0] - px[0][0], px[1][1] - px[0][1]],
            [px[2][0] - px[0][0], px[2][1] - px[0][1]],
        );
        let det = d1[0] * d2[1] - d1[1] * d2[0];
        let fit = |f: [f64; 3]| -> [f32; 3] {
            if det.abs() < 1e-12 {
                return [((f[0] + f[1] + f[2]) / 3.0) as f32, 0.0, 0.0];
            }
            let (g1, g2) = (f[1] - f[0], f[2] - f[0]);
            [
                f[0] as f32,
                ((g1 * d2[1] - g2 * d1[1]) / det) as f32,
                ((g2 * d1[0] - g1 * d2[0]) / det) as f32,
            ]
        };
        self.origin = [px[0][0] as f32, px[0][1] as f32];
        self.planes[0] = fit(*iw);
        if matches!(self.albedo, Albedo::Texture | Albedo::TextureColors) {
            for k in 0..2 {
                self.planes[1 + k] = fit(std::array::from_fn(|i| uv[i][k] as f64 * iw[i]));
            }
        }
        if matches!(self.albedo, Albedo::Colors | Albedo::TextureColors) {
            for k in 0..3 {
                self.planes[3 + k] = fit(std::array::from_fn(|i| col[i][k] as f64 * iw[i]));
            }
        }
    }
}

/// A z-buffered grid of samples: reciprocal view depth (0 = empty, larger is
/// nearer) and the index + 1 of the prim that owns it (0 = none), with the
/// bounding rectangle of what was drawn so that clearing and resolving only
/// touch that.
#[derive(Debug, Default)]
struct Grid {
    width: usize,
    height: usize,
    iw: Vec<f32>,
    id: Vec<u32>,
    /// Inclusive `[x0, y0, x1, y1]` of the samples drawn since the last reset.
    dirty: Option<[usize; 4]>,
}

impl Grid {
    fn reset(&mut self, width: usize, height: usize) {
        if (width, height) == (self.width, self.height) {
            if let Some([x0, y0, x1, y1]) = self.dirty {
                for y in y0..=y1 {
                    self.iw[y * width + x0..=y * width + x1].fill(0.0);
                    self.id[y * width + x0..=y * width + x1].fill(0);
                }
            }
        } else {
            (self.width, self.height) = (width, height);
            self.iw = vec![0.0; width * height];
            self.id = vec![0; width * height];
        }
        self.dirty = None;
    }

    #[inline(always)]
    fn draw(&mut self, setup: &TriSetup, id: u32) {
        let d = self.dirty.get_or_insert([setup.x0, setup.y0, setup.x1, setup.y1]);
        *d = [d[0].min(setup.x0), d[1].min(setup.y0), d[2].max(setup.x1), d[3].max(setup.y1)];
        let (w, dx) = (self.width, setup.iw_dx());
        let (zs, ids) = (&mut self.iw[..], &mut self.id[..]);
        setup.for_each_span(|y, a, b, iw0| {
            let (zr, ir) = (&mut zs[y * w + a..=y * w + b], &mut ids[y * w + a..=y * w + b]);
            // Bit masks rather than branches or selects, so that it vectorises.
            for j in 0..zr.len().min(ir.len()) {
                let iw = iw0 + dx * j as i32 as f32;
                let old = zr[j];
                let m = 0u32.wrapping_sub(u32::from(iw > old));
                zr[j] = f32::from_bits((iw.to_bits() & m) | (old.to_bits() & !m));
                ir[j] = (id & m) | (ir[j] & !m);
            }
        });
    }
}

/// Per-vertex data of the instance being drawn.
#[derive(Debug, Clone, Copy, Default)]
struct VertexCache {
    cam: [f64; 3],
    outcode: u8,
    /// Pixel position and 1/w (valid where `outcode == 0`).
    px: [f64; 2],
    iw: f64,
}

/// A renderer with reusable scratch buffers: keep one per thread to avoid
/// reallocating the sample grids for every image. [`render`] makes a fresh one.
#[derive(Debug, Default)]
pub struct Renderer {
    samples: Grid,
    centres: Grid,
    prims: Vec<Prim>,
    verts: Vec<VertexCache>,
}

/// Renders `instances` seen by `camera` (single-threaded; parallelise over
/// images or objects in the caller). See [`Renderer::render`].
pub fn render(instances: &[MeshInstance], camera: &Camera, settings: &RenderSettings) -> Render {
    Renderer::default().render(instances, camera, settings)
}

fn project(k: &Intrinsics, p: &[f64; 3]) -> ([f64; 2], f64) {
    let iw = 1.0 / -p[2];
    ([k.cx + k.fl_x * p[0] * iw, k.cy - k.fl_y * p[1] * iw], iw)
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Renderer {
    pub fn new() -> Self {
        Renderer::default()
    }

    /// Renders `instances` seen by `camera`, on one thread.
    ///
    /// Colour and coverage come from a `s × s` grid of supersamples per pixel
    /// (`s = settings.supersample`, samples at `(i + (k + ½)/s, j + (l + ½)/s)`);
    /// depth and part come from a separate one-sample-per-pixel grid at the
    /// exact pixel centres `(i + ½, j + ½)`, so they match a ray cast through
    /// the centre. Both grids are z-buffered on perspective-correct 1/w.
    pub fn render(
        &mut self,
        instances: &[MeshInstance],
        camera: &Camera,
        settings: &RenderSettings,
    ) -> Render {
        let mut out = Render::default();
        self.render_into(instances, camera, settings, &mut out);
        out
    }

    /// [`Renderer::render`] into an existing [`Render`], reusing its buffers
    /// (every field is overwritten): saves allocating and page-faulting fresh
    /// images when rendering many.
    pub fn render_into(
        &mut self,
        instances: &[MeshInstance],
        camera: &Camera,
        settings: &RenderSettings,
        out: &mut Render,
    ) {
        let k = camera.intrinsics;
        let (w, h) = (k.width.min(MAX_SIZE) as usize, k.height.min(MAX_SIZE) as usize);
        let s = settings.supersample.clamp(1, MAX_SUPERSAMPLE) as usize;
        let k = Intrinsics { width: w as u32, height: h as u32, ..k };
        self.samples.reset(w * s, h * s);
        self.centres.reset(w, h);
        self.prims.clear();

        let camera_from_world = camera.world_from_camera.inverse();
        let light = {
            let l = camera_from_world.rotation * settings.lighting.direction_to_light;
            let n = l.norm();
            if n > 0.0 {
                [l.x / n, l.y / n, l.z / n]
            } else {
                [0.0; 3]
            }
        };
        let planes = ClipPlanes::new(&k, settings.near.max(1e-9), GUARD_PX);
        for (index, inst) in instances.iter().enumerate() {
            self.draw_instance(
                index as u32,
                inst,
                &(camera_from_world * inst.world_from_mesh),
                &k,
                &planes,
                light,
                settings,
                s,
            );
        }
        self.resolve(instances, &k, s, settings.background, out);
    }

    #[allow(clippy::too_many_arguments)]
    fn draw_instance(
        &mut self,
        index: u32,
        inst: &MeshInstance,
        camera_from_mesh: &Isometry,
        k: &Intrinsics,
        planes: &ClipPlanes,
        light: [f64; 3],
        settings: &RenderSettings,
        s: usize,
    ) {
        let mesh = inst.mesh;
        let nv = mesh.positions.len();
        let uvs = mesh.uvs.as_deref().filter(|u| u.len() == nv);
        let colors = mesh.colors.as_deref().filter(|c| c.len() == nv);
        let has_texture = mesh.texture.as_ref().is_some_and(|t| {
            t.width > 0 && t.height > 0 && t.rgb.len() >= t.width as usize * t.height as usize * 3
        });
        let kind = if has_texture && uvs.is_some() && colors.is_some() {
            Albedo::TextureColors
        } else if has_texture && uvs.is_some() {
            Albedo::Texture
        } else if colors.is_some() {
            Albedo::Colors
        } else {
            Albedo::Flat(mesh.base_color)
        };

        let r = camera_from_mesh.rotation.to_rotation_matrix();
        let (m, t) = (r.matrix(), camera_from_mesh.translation.vector);
        self.verts.clear();
        self.verts.extend(mesh.positions.iter().map(|p| {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            let cam = std::array::from_fn(|i| m[(i, 0)] * x + m[(i, 1)] * y + m[(i, 2)] * z + t[i]);
            let outcode = planes.outcode(&cam);
            let (px, iw) = if outcode == 0 { project(k, &cam) } else { ([0.0; 2], 0.0) };
            VertexCache { cam, outcode, px, iw }
        }));

        let (gw, gh) = (k.width as usize, k.height as usize);
        let lighting = &settings.lighting;
        for tri in &mesh.triangles {
            let idx = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
            if idx.iter().any(|&i| i >= nv) {
                continue;
            }
            let v = [self.verts[idx[0]], self.verts[idx[1]], self.verts[idx[2]]];
            if v[0].outcode & v[1].outcode & v[2].outcode != 0 {
                continue; // entirely outside one plane
            }
            // Flat, two-sided Lambert: the face normal turned towards the camera.
            let n = cross(&sub(&v[1].cam, &v[0].cam), &sub(&v[2].cam, &v[0].cam));
            let len = dot(&n, &n).sqrt();
            if !len.is_finite() || len <= 0.0 {
                continue;
            }
            let plane_d = dot(&n, &v[0].cam);
            let facing = if plane_d > 0.0 { -1.0 } else { 1.0 };
            let (shade, highlight) = if lighting.specular > 0.0 {
                let unit = n.map(|c| facing * c / len);
                let centre: [f64; 3] =
                    std::array::from_fn(|i| (v[0].cam[i] + v[1].cam[i] + v[2].cam[i]) / 3.0);
                let d = dot(&centre, &centre).sqrt().max(1e-12);
                face_light(lighting, unit, light, centre.map(|c| -c / d))
            } else {
                // The Lambert term alone, as it always was (bit for bit).
                let cos = (facing * dot(&n, &light) / len).max(0.0) as f32;
                (lighting.ambient + lighting.diffuse * cos, 0.0)
            };
            let albedo = match kind {
                Albedo::Flat(c) => Albedo::Flat(c.map(|c| (c * shade + highlight).clamp(0.0, 1.0))),
                other => other,
            };
            let uv = idx.map(|i| uvs.map_or([0.0; 2], |u| u[i]));
            let col = idx.map(|i| colors.map_or([1.0; 3], |c| c[i]));
            let mut prim = Prim {
                instance: index,
                part: inst.part,
                albedo,
                shade,
                highlight,
                base: mesh.base_color,
                origin: [0.0; 2],
                planes: [[0.0; 3]; 6],
                plane_n: n,
                plane_d,
            };
            let clip_mask = v[0].outcode | v[1].outcode | v[2].outcode;
            if clip_mask == 0 {
                let (px, iw) = (v.map(|q| q.px), v.map(|q| q.iw));
                self.draw_prim(&mut prim, &px, &iw, &uv, &col, s, gw, gh);
                continue;
            }
            let cv = |i: usize| ClipVert { p: v[i].cam, uv: uv[i], col: col[i] };
            let mut poly = [ClipVert::default(); MAX_POLY];
            let n = planes.clip([cv(0), cv(1), cv(2)], clip_mask, &mut poly);
            if n < 3 {
                continue;
            }
            let proj: [([f64; 2], f64); MAX_POLY] =
                std::array::from_fn(
                    |i| if i < n { project(k, &poly[i].p) } else { ([0.0; 2], 0.0) },
                );
            for j in 1..n - 1 {
                let c = [0, j, j + 1];
                let (px, iw) = (c.map(|i| proj[i].0), c.map(|i| proj[i].1));
                let (uv, col) = (c.map(|i| poly[i].uv), c.map(|i| poly[i].col));
                self.draw_prim(&mut prim, &px, &iw, &uv, &col, s, gw, gh);
            }
        }
    }

    /// Rasterises one projected triangle into both grids (if it covers any
    /// sample) and records it.
    #[allow(clippy::too_many_arguments)]
    fn draw_prim(
        &mut self,
        prim: &mut Prim,
        px: &[[f64; 2]; 3],
        iw: &[f64; 3],
        uv: &[[f32; 2]; 3],
        col: &[[f32; 3]; 3],
        s: usize,
        w: usize,
        h: usize,
    ) {
        let sf = s as f64;
        let scaled = px.map(|p| [p[0] * sf, p[1] * sf]);
        let ss = TriSetup::new(scaled, *iw, w * s, h * s);
        let centre = TriSetup::new(*px, *iw, w, h);
        if ss.is_none() && centre.is_none() {
            return;
        }
        prim.fit_planes(px, iw, uv, col);
        self.prims.push(*prim);
        let id = self.prims.len() as u32;
        if let Some(ss) = ss {
            self.samples.draw(&ss, id);
        }
        if let Some(c) = centre {
            self.centres.draw(&c, id);
        }
    }
}
