//! Wavefront OBJ + MTL (+ texture PNG) for one part's mesh, in the rest-state
//! object frame. Vertex colours use the common `v x y z r g b` extension;
//! reading goes through `tobj`.

use crate::{Error, Result, Texture, TriMesh};
use std::fmt::Write as _;
use std::path::Path;

/// Writes `dir/NAME.obj`, `dir/NAME.mtl` and, if the mesh has a texture,
/// `dir/NAME.png`. Vertices are written in first-use order
/// ([`TriMesh::in_first_use_order`]) so that reading keeps their order.
pub fn write_obj(mesh: &TriMesh, dir: &Path, name: &str) -> Result<()> {
    let ordered = mesh.in_first_use_order();
    let mesh = &ordered;
    let mut obj = String::new();
    let _ = writeln!(obj, "# art: part mesh in the rest-state object frame (+Z up)");
    let _ = writeln!(obj, "mtllib {name}.mtl");
    // The object name must differ from the URDF link name (`part_K`):
    // yourdfpy otherwise drops the <collision> origin offset.
    let _ = writeln!(obj, "o {name}_mesh");
    for (i, p) in mesh.positions.iter().enumerate() {
        match &mesh.colors {
            Some(c) => {
                let c = c[i];
                let _ = writeln!(obj, "v {} {} {} {} {} {}", p[0], p[1], p[2], c[0], c[1], c[2]);
            }
            None => {
                let _ = writeln!(obj, "v {} {} {}", p[0], p[1], p[2]);
            }
        }
    }
    let uvs = mesh.uvs.as_ref().filter(|u| u.len() == mesh.positions.len());
    if let Some(uvs) = uvs {
        for t in uvs {
            let _ = writeln!(obj, "vt {} {}", t[0], t[1]);
        }
    }
    let _ = writeln!(obj, "usemtl {name}");
    for t in &mesh.triangles {
        let (a, b, c) = (t[0] + 1, t[1] + 1, t[2] + 1);
        if uvs.is_some() {
            let _ = writeln!(obj, "f {a}/{a} {b}/{b} {c}/{c}");
        } else {
            let _ = writeln!(obj, "f {a} {b} {c}");
        }
    }
    let kd = mesh.base_color;
    let mut mtl = format!(
        "newmtl {name}\nKa 0 0 0\nKd {} {} {}\nKs 0 0 0\nd 1\nillum 1\n",
        kd[0], kd[1], kd[2]
    );
    if let (Some(tex), Some(_)) = (&mesh.texture, uvs) {
        let png = dir.join(format!("{name}.png"));
        write_texture_png(tex, &png)?;
        let _ = writeln!(mtl, "map_Kd {name}.png");
    }
    crate::atomic::write_file(&dir.join(format!("{name}.mtl")), mtl.as_bytes())?;
    crate::atomic::write_file(&dir.join(format!("{name}.obj")), obj.as_bytes())
}

/// Encodes a texture as an 8-bit RGB PNG.
pub fn texture_png_bytes(tex: &Texture) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let enc = image::codecs::png::PngEncoder::new(&mut bytes);
    image::ImageEncoder::write_image(
        enc,
        &tex.rgb,
        tex.width,
        tex.height,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|source| Error::Image { path: "<texture>".into(), source })?;
    Ok(bytes)
}

fn write_texture_png(tex: &Texture, path: &Path) -> Result<()> {
    crate::atomic::write_file(path, &texture_png_bytes(tex)?)
}

/// Reads an OBJ file (all its objects merged into one mesh) with its first
/// material's `Kd` as base colour and `map_Kd` as texture. Vertices come in
/// the order the faces first use them (one per position/UV pair) — the
/// file's own order for files our writer made. Where every face uses the same
/// index for position and texture coordinate, the faster multi-index path
/// is taken.
pub fn read_obj(path: &Path) -> Result<TriMesh> {
    if !path.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "mesh file does not exist"),
        ));
    }
    let load = |single_index: bool| {
        let opts = tobj::LoadOptions { single_index, triangulate: true, ..Default::default() };
        tobj::load_obj(path, &opts)
            .map_err(|e| Error::Obj { path: path.to_path_buf(), message: e.to_string() })
    };
    let (mut models, mut materials) = load(false)?;
    let shared_indices = models
        .iter()
        .all(|m| m.mesh.texcoord_indices.is_empty() || m.mesh.texcoord_indices == m.mesh.indices);
    if !shared_indices {
        (models, materials) = load(true)?;
    }
    let mut mesh = TriMesh::default();
    let mut colors: Vec<[f32; 3]> = Vec::new();
    let mut uvs: Vec<[f32; 2]> = Vec::new();
    let mut all_uvs = true;
    for m in &models {
        let mm = &m.mesh;
        let offset = mesh.positions.len() as u32;
        let n = mm.positions.len() / 3;
        mesh.positions.extend(
            (0..n).map(|i| [mm.positions[3 * i], mm.positions[3 * i + 1], mm.positions[3 * i + 2]]),
        );
        if mm.vertex_color.len() == 3 * n {
            colors.extend((0..n).map(|i| {
                [mm.vertex_color[3 * i], mm.vertex_color[3 * i + 1], mm.vertex_color[3 * i + 2]]
            }));
        }
        if mm.texcoords.len() == 2 * n {
            uvs.extend((0..n).map(|i| [mm.texcoords[2 * i], mm.texcoords[2 * i + 1]]));
        } else {
            all_uvs = false;
        }
        for t in mm.indices.chunks_exact(3) {
            mesh.triangles.push([t[0] + offset, t[1] + offset, t[2] + offset]);
        }
    }
    if colors.len() == mesh.positions.len() && !colors.is_empty() {
        mesh.colors = Some(colors);
    }
    if all_uvs && uvs.len() == mesh.positions.len() && !uvs.is_empty() {
        mesh.uvs = Some(uvs);
    }
    mesh.base_color = [1.0; 3];
    if let Ok(mats) = materials {
        if let Some(mat) = mats.first() {
            if let Some(kd) = mat.diffuse {
                mesh.base_color = kd;
            }
            if let Some(tex) = &mat.diffuse_texture {
                let tex_path = path.parent().unwrap_or(Path::new(".")).join(tex);
                let img = image::open(&tex_path)
                    .map_err(|source| Error::Image { path: tex_path.clone(), source })?
                    .to_rgb8();
                mesh.texture =
                    Some(Texture { width: img.width(), height: img.height(), rgb: img.into_raw() });
            }
        }
    }
    Ok(mesh)
}
