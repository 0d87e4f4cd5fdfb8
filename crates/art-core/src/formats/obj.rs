//! Wavefront OBJ + MTL (+ texture PNG) for one part's mesh, in the rest-state
//! object frame. Vertex colours use the common `v x y z r g b` extension;
//! reading goes through `tobj`.

use crate::{Error, Result, Texture, TriMesh};
use std::fmt::Write as _;
use std::path::Path;

/// Writes `dir/NAME.obj`, `dir/NAME.mtl` and, if the mesh has a texture,
/// `dir/NAME.png`. Vertices are written in first-use order
/// ([`TriMesh::in_first_use_order`]) so that reading keeps their order;
/// with texture coordinates, a `vt` line per vertex and a `v` line per
/// distinct position and colour.
pub fn write_obj(mesh: &TriMesh, dir: &Path, name: &str) -> Result<()> {
    let ordered = mesh.in_first_use_order();
    let mesh = &ordered;
    let mut obj = String::new();
    let _ = writeln!(obj, "# art: part mesh in the rest-state object frame (+Z up)");
    let _ = writeln!(obj, "mtllib {name}.mtl");
    // The object name must differ from the URDF link name (`part_K`):
    // yourdfpy otherwise drops the <collision> origin offset.
    let _ = writeln!(obj, "o {name}_mesh");
    let uvs = mesh.uvs.as_ref().filter(|u| u.len() == mesh.positions.len());
    // With texture coordinates, each vertex keeps its own `vt` line but
    // vertices at one position (of one colour) share a `v` line: a baked
    // texture gives every triangle corner its own UV, and writing the
    // position again for each tripled the file. Without them, `v` lines are
    // the vertices.
    let position_of = match uvs {
        Some(_) => shared_positions(mesh),
        None => (0..mesh.positions.len()).collect(),
    };
    let mut written = 0;
    for (i, p) in mesh.positions.iter().enumerate() {
        if position_of[i] < written {
            continue;
        }
        written += 1;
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
    if let Some(uvs) = uvs {
        for t in uvs {
            let _ = writeln!(obj, "vt {} {}", t[0], t[1]);
        }
    }
    let _ = writeln!(obj, "usemtl {name}");
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i as usize + 1);
        if uvs.is_some() {
            let [pa, pb, pc] = t.map(|i| position_of[i as usize] + 1);
            let _ = writeln!(obj, "f {pa}/{a} {pb}/{b} {pc}/{c}");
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

/// For each vertex of `mesh`, the index of its `v` line: vertices of equal
/// position and colour (bit for bit) share the line of the first of them,
/// and the lines are numbered in the order of those first vertices.
fn shared_positions(mesh: &TriMesh) -> Vec<usize> {
    let mut line_of = std::collections::HashMap::new();
    (0..mesh.positions.len())
        .map(|i| {
            let colour = mesh.colors.as_ref().map_or([0.0; 3], |c| c[i]);
            let key = (mesh.positions[i].map(f32::to_bits), colour.map(f32::to_bits));
            let next = line_of.len();
            *line_of.entry(key).or_insert(next)
        })
        .collect()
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
///
/// Read strictly: a file that is not UTF-8 text, a vertex, texture
/// coordinate, normal or vertex colour that is not a finite number, and a
/// mesh without triangles are errors that name the file (and the line).
pub fn read_obj(path: &Path) -> Result<TriMesh> {
    if !path.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "mesh file does not exist"),
        ));
    }
    check_obj_numbers(path)?;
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
    if models.iter().all(|m| m.mesh.indices.is_empty()) {
        return Err(Error::Obj {
            path: path.to_path_buf(),
            message: "no triangles (an OBJ mesh needs `f` lines)".into(),
        });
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

/// The pre-pass of [`read_obj`]: every `v`, `vt` and `vn` line holds only
/// finite numbers (a parser would read `nan` as a number, and `inf` too).
fn check_obj_numbers(path: &Path) -> Result<()> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| Error::Obj {
        path: path.to_path_buf(),
        message: format!("not a text file ({e})"),
    })?;
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let (what, least) = match words.next() {
            Some("v") => ("vertex", 3),
            Some("vt") => ("texture coordinate", 1),
            Some("vn") => ("normal", 3),
            _ => continue,
        };
        let bad = |m: String| Error::Obj {
            path: path.to_path_buf(),
            message: format!("line {}: {what}: {m}", i + 1),
        };
        let mut count = 0;
        for w in words {
            // As f32, the precision a mesh keeps: 1e39 is finite as f64, not as f32.
            match w.parse::<f32>() {
                Ok(v) if v.is_finite() => count += 1,
                _ => return Err(bad(format!("`{w}` is not a finite number"))),
            }
        }
        if count < least {
            return Err(bad(format!("{count} numbers, at least {least} needed")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> std::result::Result<TriMesh, String> {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("m.obj");
        std::fs::write(&p, text).expect("write");
        read_obj(&p).map_err(|e| e.to_string())
    }

    #[test]
    fn non_finite_numbers_and_meshes_without_faces_are_errors() {
        let good = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n";
        assert_eq!(read(good).expect("good").triangles.len(), 1);
        for (text, says) in [
            (good.replace("vt 1 0", "vt nan nan"), "line 5: texture coordinate: `nan`"),
            (good.replace("v 1 0 0", "v 1 inf 0"), "line 2: vertex: `inf`"),
            (good.replace("v 1 0 0", "v 1 0 0 NaN 0.5 0.5"), "line 2: vertex: `NaN`"),
            (good.replace("v 1 0 0", "v 1 0"), "line 2: vertex: 2 numbers"),
            // finite as f64, infinite as the f32 a mesh keeps (found by art-fuzz)
            (good.replace("v 1 0 0", "v 1 0 -0.06e309"), "line 2: vertex: `-0.06e309`"),
            ("v 0 0 0\nv 1 0 0\n".to_string(), "no triangles"),
            (String::new(), "no triangles"),
            ("root:x:0:0:root:/root:/bin/bash\n".to_string(), "no triangles"),
        ] {
            let e = read(&text).expect_err(&text);
            assert!(e.contains("m.obj") && e.contains(says), "{text:?}: {e}");
        }
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("b.obj");
        std::fs::write(&p, [0xff, 0xfe, 0x00, 0x80]).expect("write");
        assert!(read_obj(&p).expect_err("binary").to_string().contains("not a text file"));
    }
}
