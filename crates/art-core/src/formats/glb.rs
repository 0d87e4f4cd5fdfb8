//! glTF 2.0 binary (FORMATS.md, "object.glb"). glTF is +Y up, so a root node
//! rotates the +Z-up object frame into it (−90° about X); under it one node
//! per part, named as in parts.json, translated to the part's pivot (the
//! base: the origin), with the mesh stored relative to that point, so that
//! rotating or translating a node along its axis moves the part as its joint
//! does. An animation takes every joint from its first to its last state
//! value. The JSON chunk is built with `serde_json` and packed by `gltf`'s
//! GLB writer; colours are converted from sRGB to glTF's linear factors.

use crate::{kinematics, ArticulatedObject, Error, JointKind, Result, TriMesh};
use serde_json::{json, Value};
use std::path::Path;

/// Keyframes of the opening animation (linear in the motion value).
const ANIMATION_KEYS: usize = 9;
/// Length of the animation in seconds.
const ANIMATION_SECONDS: f32 = 2.0;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Accumulates the binary chunk and the accessors / buffer views over it.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    /// A float accessor of `N`-vectors; `with_bounds` adds min/max.
    fn floats<const N: usize>(
        &mut self,
        data: &[[f32; N]],
        target: Option<u32>,
        with_bounds: bool,
    ) -> usize {
        let bytes: Vec<u8> = data.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let ty = match N {
            1 => "SCALAR",
            2 => "VEC2",
            3 => "VEC3",
            _ => "VEC4",
        };
        let mut a =
            json!({"bufferView": view, "componentType": FLOAT, "count": data.len(), "type": ty});
        if with_bounds && !data.is_empty() {
            let lo: Vec<f32> =
                (0..N).map(|k| data.iter().map(|v| v[k]).fold(f32::INFINITY, f32::min)).collect();
            let hi: Vec<f32> = (0..N)
                .map(|k| data.iter().map(|v| v[k]).fold(f32::NEG_INFINITY, f32::max))
                .collect();
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn indices(&mut self, tris: &[[u32; 3]]) -> usize {
        let bytes: Vec<u8> = tris.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        self.accessors.push(json!({"bufferView": view, "componentType": UNSIGNED_INT, "count": tris.len() * 3, "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

/// The GLB bytes of `obj` with one mesh per part (`meshes[k]` for part k, in
/// the rest-state object frame).
pub fn to_glb_bytes(obj: &ArticulatedObject, meshes: &[TriMesh]) -> Result<Vec<u8>> {
    let mut b = Builder::default();
    let (mut gl_meshes, mut materials, mut textures, mut images, mut nodes) =
        (vec![], vec![], vec![], vec![], vec![]);
    let mut children = vec![];
    for (k, (part, mesh)) in obj.parts.iter().zip(meshes).enumerate() {
        let origin = part.joint.map_or(crate::Vec3::zeros(), |j| j.pivot);
        let positions: Vec<[f32; 3]> = mesh
            .positions
            .iter()
            .map(|p| {
                [
                    (p[0] as f64 - origin.x) as f32,
                    (p[1] as f64 - origin.y) as f32,
                    (p[2] as f64 - origin.z) as f32,
                ]
            })
            .collect();
        let mut attributes = json!({"POSITION": b.floats(&positions, Some(ARRAY_BUFFER), true)});
        let c = mesh.base_color.map(srgb_to_linear);
        let mut pbr = json!({"baseColorFactor": [c[0], c[1], c[2], 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0});
        if let Some(colors) = &mesh.colors {
            let linear: Vec<[f32; 3]> = colors.iter().map(|c| c.map(srgb_to_linear)).collect();
            attributes["COLOR_0"] = json!(b.floats(&linear, Some(ARRAY_BUFFER), false));
        }
        if let (Some(uvs), Some(tex)) = (&mesh.uvs, &mesh.texture) {
            // glTF puts v = 0 at the top of the image, OBJ at the bottom.
            let flipped: Vec<[f32; 2]> = uvs.iter().map(|t| [t[0], 1.0 - t[1]]).collect();
            attributes["TEXCOORD_0"] = json!(b.floats(&flipped, Some(ARRAY_BUFFER), false));
            let png = super::obj::texture_png_bytes(tex)?;
            let view = b.view(&png, None);
            images.push(json!({"bufferView": view, "mimeType": "image/png", "name": format!("{}_texture", part.name)}));
            textures.push(json!({"source": images.len() - 1, "sampler": 0}));
            pbr["baseColorTexture"] = json!({"index": textures.len() - 1});
        }
        let indices = b.indices(&mesh.triangles);
        materials.push(json!({"name": format!("{}_material", part.name), "pbrMetallicRoughness": pbr, "doubleSided": true}));
        gl_meshes.push(json!({"name": part.name, "primitives": [{"attributes": attributes, "indices": indices, "material": k, "mode": 4}]}));
        nodes.push(json!({"name": part.name, "mesh": k, "translation": [origin.x as f32, origin.y as f32, origin.z as f32]}));
        children.push(k);
    }
    let root = nodes.len();
    let half = std::f32::consts::FRAC_1_SQRT_2;
    nodes
        .push(json!({"name": "object", "rotation": [-half, 0.0, 0.0, half], "children": children}));

    let mut animations = vec![];
    let t = obj.state_count();
    if t >= 2 && obj.movable().next().is_some() {
        let times: Vec<[f32; 1]> = (0..ANIMATION_KEYS)
            .map(|i| [ANIMATION_SECONDS * i as f32 / (ANIMATION_KEYS - 1) as f32])
            .collect();
        let input = b.floats(&times, None, true);
        let (mut samplers, mut channels) = (vec![], vec![]);
        for (k, part, joint) in obj.movable() {
            let (first, last) = (part.values[0], part.values[t - 1]);
            let value_at =
                |i: usize| first + (last - first) * i as f64 / (ANIMATION_KEYS - 1) as f64;
            let output = match joint.kind {
                JointKind::Revolute => {
                    let q: Vec<[f32; 4]> = (0..ANIMATION_KEYS)
                        .map(|i| {
                            let r = kinematics::world_from_rest(joint, value_at(i)).rotation;
                            [r.i as f32, r.j as f32, r.k as f32, r.w as f32]
                        })
                        .collect();
                    channels.push(json!({"sampler": samplers.len(), "target": {"node": k, "path": "rotation"}}));
                    b.floats(&q, None, false)
                }
                JointKind::Prismatic => {
                    let p: Vec<[f32; 3]> = (0..ANIMATION_KEYS)
                        .map(|i| {
                            let v = joint.pivot + joint.axis.into_inner() * value_at(i);
                            [v.x as f32, v.y as f32, v.z as f32]
                        })
                        .collect();
                    channels.push(json!({"sampler": samplers.len(), "target": {"node": k, "path": "translation"}}));
                    b.floats(&p, None, false)
                }
            };
            samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
        }
        animations.push(json!({"name": "articulate", "samplers": samplers, "channels": channels}));
    }
    while b.bin.len() % 4 != 0 {
        b.bin.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "art (Articulated Reconstruction Transformer)"},
        "scene": 0,
        "scenes": [{"name": "object", "nodes": [root]}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "materials": materials,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": b.bin.len()}],
    });
    if !images.is_empty() {
        doc["images"] = json!(images);
        doc["textures"] = json!(textures);
        doc["samplers"] =
            json!([{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]);
    }
    if !animations.is_empty() {
        doc["animations"] = json!(animations);
    }
    let mut json_bytes =
        serde_json::to_vec(&doc).map_err(|source| Error::Json { path: "<glb>".into(), source })?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: json_bytes.into(),
        bin: Some(b.bin.into()),
    };
    glb.to_vec().map_err(|e| Error::Invalid(format!("GLB packing failed: {e}")))
}

/// Writes `object.glb` atomically.
pub fn write_glb(obj: &ArticulatedObject, meshes: &[TriMesh], path: &Path) -> Result<()> {
    crate::atomic::write_file(path, &to_glb_bytes(obj, meshes)?)
}
