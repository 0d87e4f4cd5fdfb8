//! Vertex colours from a colour field, and baking them into a texture.
//!
//! # Atlas layout of [`bake_texture`]
//!
//! Triangles are packed in pairs into the square cells of a `g × g` grid
//! (`g = ⌈√⌈N / 2⌉⌉`), cell `q` at column `q mod g`, row `q div g` from the
//! top, `c` texels a side. Triangle `2q` is mapped onto the right isosceles
//! triangle in the cell's top-left half, with its right angle 1 texel in
//! from the cell's top-left corner and legs of `L = c − 4` texels; triangle
//! `2q + 1` onto the mirror image in the bottom-right half. That leaves a
//! 1-texel border around the cell and a 2-texel band along its diagonal.
//!
//! Every texel of a cell is filled from the triangle on its side of the
//! cell's diagonal, by barycentric *extrapolation* of the triangle's vertex
//! colours at the texel centre (clamped to [0, 1]): the border and diagonal
//! band are a dilation of each triangle, so a bilinear lookup anywhere in a
//! triangle's UV region reads only texels of that triangle and reproduces
//! its linear colour interpolation up to 8-bit rounding. (Mip-mapped lookups
//! at coarser levels do blend neighbouring cells.)
//!
//! Each mesh triangle gets its own three vertices (UVs differ per
//! triangle), so the result is unindexed but covers the same surface.
//! UVs follow OBJ: `v = 0` at the bottom, while texture row 0 is the top.

use crate::{MeshError, DEFAULT_BATCH_SIZE};
use art_core::{Texture, TriMesh};
use rayon::prelude::*;

/// A colour field queried in batches: linear RGB in [0, 1] at the given
/// points, one per point.
pub type ColorField<'a> = dyn FnMut(&[[f32; 3]]) -> Vec<[f32; 3]> + 'a;

/// Sets per-vertex colours from `color_fn`, queried in batches of
/// [`DEFAULT_BATCH_SIZE`] vertex positions. Components are clamped to
/// [0, 1] (NaN to 0). The base colour is left as it is (marching cubes
/// meshes have white).
pub fn colorize(mesh: &mut TriMesh, color_fn: &mut ColorField<'_>) -> Result<(), MeshError> {
    let mut colors = Vec::with_capacity(mesh.positions.len());
    for chunk in mesh.positions.chunks(DEFAULT_BATCH_SIZE) {
        let c = color_fn(chunk);
        if c.len() != chunk.len() {
            return Err(MeshError::FieldLength { expected: chunk.len(), got: c.len() });
        }
        colors.extend(c.into_iter().map(|c| c.map(clamp01)));
    }
    mesh.colors = Some(colors);
    Ok(())
}

fn clamp01(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// Smallest atlas cell side, in texels (legs of 4 texels).
pub const MIN_ATLAS_CELL: u32 = 8;

/// Texels between a cell's border and its triangles.
const BORDER: f32 = 1.0;

/// The atlas for `triangles` triangles in a texture of (at least)
/// `texture_size`: (texture side, cells per side, cell side). The texture
/// grows past `texture_size` where cells would be smaller than
/// [`MIN_ATLAS_CELL`].
pub fn atlas_layout(triangles: usize, texture_size: u32) -> (u32, u32, u32) {
    let cells = triangles.div_ceil(2).max(1);
    let mut g = (cells as f64).sqrt().ceil() as u32;
    while (g as usize) * (g as usize) < cells {
        g += 1;
    }
    let cell = texture_size / g;
    if cell >= MIN_ATLAS_CELL {
        (texture_size, g, cell)
    } else {
        (g * MIN_ATLAS_CELL, g, MIN_ATLAS_CELL)
    }
}

/// The corners of the two triangles of a cell, in texel units from the
/// cell's top-left corner (x right, y down).
fn cell_corners(cell: f32, half: usize) -> [[f32; 2]; 3] {
    let (m, l) = (BORDER, cell - 4.0 * BORDER);
    if half == 0 {
        [[m, m], [m + l, m], [m, m + l]]
    } else {
        let f = cell - m;
        [[f, f], [f - l, f], [f, f - l]]
    }
}

/// Bakes the vertex colours (white where there are none) into a texture
/// atlas of side `texture_size` or more (see the module docs and
/// [`atlas_layout`]). The result has three vertices per triangle with UVs,
/// the texture, no vertex colours (the texture replaces them), and the same
/// base colour.
pub fn bake_texture(mesh: &TriMesh, texture_size: u32) -> TriMesh {
    let n = mesh.triangles.len();
    let nv = mesh.positions.len();
    let color = |i: u32| -> [f32; 3] {
        match &mesh.colors {
            Some(c) if c.len() == nv => c.get(i as usize).copied().unwrap_or([1.0; 3]),
            _ => [1.0; 3],
        }
    };
    let (size, g, cell) = atlas_layout(n, texture_size);
    let cellf = cell as f32;
    let mut out = TriMesh { base_color: mesh.base_color, ..Default::default() };
    let mut uvs = Vec::with_capacity(3 * n);
    let mut tri_colors: Vec<[[f32; 3]; 3]> = Vec::with_capacity(n);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let (q, half) = (t / 2, t % 2);
        let origin = [(q as u32 % g * cell) as f32, (q as u32 / g * cell) as f32];
        let base = out.positions.len() as u32;
        for (k, corner) in cell_corners(cellf, half).iter().enumerate() {
            let p = mesh.positions.get(tri[k] as usize).copied().unwrap_or([0.0; 3]);
            out.positions.push(p);
            let (x, y) = (origin[0] + corner[0], origin[1] + corner[1]);
            uvs.push([x / size as f32, 1.0 - y / size as f32]);
        }
        out.triangles.push([base, base + 1, base + 2]);
        tri_colors.push(tri.map(color));
    }
    out.uvs = Some(uvs);
    let mut rgb = vec![0u8; size as usize * size as usize * 3];
    let l = cellf - 4.0 * BORDER;
    rgb.par_chunks_mut(size as usize * 3).enumerate().for_each(|(y, row)| {
        let (gy, iy) = (y as u32 / cell, y as u32 % cell);
        if gy >= g {
            return;
        }
        for x in 0..size {
            let (gx, ix) = (x / cell, x % cell);
            if gx >= g {
                break;
            }
            let half = usize::from(ix + iy + 1 >= cell);
            let t = 2 * (gy * g + gx) as usize + half;
            let Some(c) = tri_colors.get(t) else {
                continue;
            };
            let (cx, cy) = (ix as f32 + 0.5, iy as f32 + 0.5);
            let (b1, b2) = if half == 0 {
                ((cx - BORDER) / l, (cy - BORDER) / l)
            } else {
                ((cellf - BORDER - cx) / l, (cellf - BORDER - cy) / l)
            };
            let b0 = 1.0 - b1 - b2;
            for ch in 0..3 {
                let v = b0 * c[0][ch] + b1 * c[1][ch] + b2 * c[2][ch];
                row[x as usize * 3 + ch] = (clamp01(v) * 255.0).round() as u8;
            }
        }
    });
    out.texture = Some(Texture { width: size, height: size, rgb });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_fits_all_triangles() {
        for (n, size) in [(0, 64), (1, 64), (2, 64), (3, 64), (100, 64), (50_000, 1024), (7, 4096)]
        {
            let (s, g, c) = atlas_layout(n, size);
            assert!((g as usize).pow(2) * 2 >= n, "{n}");
            assert!(g * c <= s && c >= MIN_ATLAS_CELL && s >= size);
        }
        assert_eq!(atlas_layout(100, 64), (64, 8, 8));
        assert_eq!(atlas_layout(129, 64), (72, 9, 8));
    }

    #[test]
    fn corners_keep_clear_of_the_diagonal_and_border() {
        let c = 12.0;
        for half in 0..2 {
            for p in cell_corners(c, half) {
                assert!(p[0] >= 1.0 && p[1] >= 1.0 && p[0] <= c - 1.0 && p[1] <= c - 1.0);
                let s = p[0] + p[1];
                assert!(if half == 0 { s <= c - 2.0 } else { s >= c + 2.0 });
            }
        }
    }
}
