//! Triangle meshes with optional UVs, vertex colours and a texture: the
//! geometry of one part, in the rest-state object frame.

use crate::{Aabb, Isometry, Vec3};

/// An 8-bit RGB texture, row 0 at the top (as PNG stores it).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// `width · height · 3` bytes, row-major.
    pub rgb: Vec<u8>,
}

impl Texture {
    /// Bilinear lookup at UV (OBJ/glTF convention differs: here `v = 0` is the
    /// bottom row, as in OBJ; the glTF writer flips `v`). Wraps around.
    pub fn sample(&self, u: f32, v: f32) -> [f32; 3] {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = u.rem_euclid(1.0) * w - 0.5;
        let y = (1.0 - v.rem_euclid(1.0)) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let px = |xi: f32, yi: f32| -> [f32; 3] {
            let xi = (xi as i64).rem_euclid(self.width as i64) as usize;
            let yi = (yi as i64).rem_euclid(self.height as i64) as usize;
            let i = (yi * self.width as usize + xi) * 3;
            [
                self.rgb[i] as f32 / 255.0,
                self.rgb[i + 1] as f32 / 255.0,
                self.rgb[i + 2] as f32 / 255.0,
            ]
        };
        let (a, b, c, d) = (px(x0, y0), px(x0 + 1.0, y0), px(x0, y0 + 1.0), px(x0 + 1.0, y0 + 1.0));
        std::array::from_fn(|k| {
            (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy
        })
    }
}

/// A triangle mesh. Triangles are counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex texture coordinates (OBJ convention, `v = 0` at the bottom).
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Per-vertex linear RGB in [0, 1] (used where there is no texture).
    pub colors: Option<Vec<[f32; 3]>>,
    /// Base colour, multiplied with the texture or the vertex colours.
    pub base_color: [f32; 3],
    pub texture: Option<Texture>,
}

impl TriMesh {
    /// An axis-aligned box with 4 vertices per face (24 in all) so that each
    /// face has its own UV square, and the given base colour.
    pub fn cuboid(b: &Aabb, base_color: [f32; 3]) -> TriMesh {
        let (lo, hi) = (b.min(), b.max());
        let mut m = TriMesh { base_color, ..Default::default() };
        let mut uvs = Vec::new();
        // Each face: outward axis, sign, and two in-face axes (u, v) with u × v = outward.
        let faces: [(usize, f64, usize, usize); 6] = [
            (0, 1.0, 1, 2),
            (0, -1.0, 2, 1),
            (1, 1.0, 2, 0),
            (1, -1.0, 0, 2),
            (2, 1.0, 0, 1),
            (2, -1.0, 1, 0),
        ];
        for (axis, sign, ua, va) in faces {
            let base = m.positions.len() as u32;
            for (cu, cv) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                let mut p = Vec3::zeros();
                p[axis] = if sign > 0.0 { hi[axis] } else { lo[axis] };
                p[ua] = lo[ua] + cu * (hi[ua] - lo[ua]);
                p[va] = lo[va] + cv * (hi[va] - lo[va]);
                m.positions.push([p.x as f32, p.y as f32, p.z as f32]);
                uvs.push([cu as f32, cv as f32]);
            }
            m.triangles.push([base, base + 1, base + 2]);
            m.triangles.push([base, base + 2, base + 3]);
        }
        m.uvs = Some(uvs);
        m
    }

    pub fn vertex(&self, i: usize) -> Vec3 {
        let p = self.positions[i];
        Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
    }

    /// The corners of triangle `t`.
    pub fn corners(&self, t: &[u32; 3]) -> [Vec3; 3] {
        t.map(|i| self.vertex(i as usize))
    }

    /// The bounding box of the vertices; `None` for an empty mesh.
    pub fn aabb(&self) -> Option<Aabb> {
        Aabb::from_points((0..self.positions.len()).map(|i| self.vertex(i)))
    }

    /// The mesh moved by a rigid transform (UVs, colours and texture kept).
    pub fn transformed(&self, t: &Isometry) -> TriMesh {
        let mut out = self.clone();
        for p in &mut out.positions {
            let q = t * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            *p = [q.x as f32, q.y as f32, q.z as f32];
        }
        out
    }

    /// The mesh carried by a similarity (`s·R·x + t`; UVs, colours and
    /// texture kept).
    pub fn mapped(&self, sim: &crate::Similarity) -> TriMesh {
        let mut out = self.clone();
        for p in &mut out.positions {
            let q = sim.apply_point(&Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            *p = [q.x as f32, q.y as f32, q.z as f32];
        }
        out
    }

    /// The mesh scaled about the origin, then translated.
    pub fn scaled_translated(&self, scale: f64, offset: Vec3) -> TriMesh {
        let mut out = self.clone();
        for p in &mut out.positions {
            for k in 0..3 {
                p[k] = (p[k] as f64 * scale + offset[k]) as f32;
            }
        }
        out
    }

    /// Appends another mesh's triangles (used to assemble a part from pieces).
    /// Where the pieces' base colours differ, they become vertex colours;
    /// UVs are kept only when every piece has them; the first texture wins.
    pub fn append(&mut self, other: &TriMesh) {
        if self.positions.is_empty() {
            *self = other.clone();
            return;
        }
        let offset = self.positions.len() as u32;
        if self.colors.is_some() || other.colors.is_some() || self.base_color != other.base_color {
            let mut c: Vec<[f32; 3]> =
                (0..self.positions.len()).map(|i| self.vertex_color(i)).collect();
            c.extend((0..other.positions.len()).map(|i| other.vertex_color(i)));
            self.colors = Some(c);
            self.base_color = [1.0; 3];
        }
        self.uvs = match (self.uvs.take(), &other.uvs) {
            (Some(mut a), Some(b)) => {
                a.extend_from_slice(b);
                Some(a)
            }
            _ => None,
        };
        if self.texture.is_none() {
            self.texture = other.texture.clone();
        }
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| [t[0] + offset, t[1] + offset, t[2] + offset]));
    }

    /// The same mesh with vertices renumbered in the order the triangles
    /// first use them (unused vertices dropped). OBJ readers such as `tobj`
    /// re-index vertices that way, so the OBJ writer stores this order to
    /// keep vertex order stable through a write and a read.
    pub fn in_first_use_order(&self) -> TriMesh {
        let mut new_index = vec![u32::MAX; self.positions.len()];
        let mut order: Vec<usize> = Vec::with_capacity(self.positions.len());
        let triangles = self
            .triangles
            .iter()
            .map(|t| {
                t.map(|i| {
                    let slot = &mut new_index[i as usize];
                    if *slot == u32::MAX {
                        *slot = order.len() as u32;
                        order.push(i as usize);
                    }
                    *slot
                })
            })
            .collect();
        TriMesh {
            positions: order.iter().map(|&i| self.positions[i]).collect(),
            triangles,
            uvs: self.uvs.as_ref().map(|u| order.iter().map(|&i| u[i]).collect()),
            colors: self.colors.as_ref().map(|c| order.iter().map(|&i| c[i]).collect()),
            base_color: self.base_color,
            texture: self.texture.clone(),
        }
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                (b - a).cross(&(c - a)).norm() * 0.5
            })
            .sum()
    }

    /// Signed enclosed volume (divergence theorem); positive for a closed,
    /// outward-oriented mesh.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// The colour of vertex `i` (texture ignored), base colour applied.
    pub fn vertex_color(&self, i: usize) -> [f32; 3] {
        let c = self.colors.as_ref().map_or([1.0; 3], |c| c[i]);
        std::array::from_fn(|k| c[k] * self.base_color[k])
    }

    /// The same mesh with its texture looked up at every vertex's UV and
    /// multiplied into the vertex colours (no texture, no UVs, base colour
    /// white): what a part assembled from pieces with textures of their own
    /// keeps of each ([`TriMesh::append`] keeps one texture). A mesh without
    /// a texture or UVs is returned as it is.
    pub fn with_texture_baked(&self) -> TriMesh {
        let (Some(tex), Some(uvs)) = (&self.texture, &self.uvs) else { return self.clone() };
        let colors = (0..self.positions.len())
            .map(|i| {
                let (c, t) = (self.vertex_color(i), tex.sample(uvs[i][0], uvs[i][1]));
                std::array::from_fn(|k| c[k] * t[k])
            })
            .collect();
        TriMesh {
            colors: Some(colors),
            uvs: None,
            texture: None,
            base_color: [1.0; 3],
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_baked_texture_becomes_the_vertex_colours() {
        // 2×1 texture: left texel red, right texel blue; base colour halves.
        let texture = Texture { width: 2, height: 1, rgb: vec![255, 0, 0, 0, 0, 255] };
        let mesh = TriMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            uvs: Some(vec![[0.25, 0.5], [0.75, 0.5], [0.25, 0.5]]),
            base_color: [0.5, 0.5, 0.5],
            texture: Some(texture),
            ..Default::default()
        };
        let baked = mesh.with_texture_baked();
        assert!(baked.texture.is_none() && baked.uvs.is_none());
        assert_eq!(baked.vertex_color(0), [0.5, 0.0, 0.0]);
        assert_eq!(baked.vertex_color(1), [0.0, 0.0, 0.5]);
        assert_eq!(baked.positions, mesh.positions);
        let plain =
            TriMesh::cuboid(&Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) }, [0.3; 3]);
        assert_eq!(plain.with_texture_baked(), plain);
    }

    #[test]
    fn cuboid_is_closed_and_outward() {
        let b = Aabb { center: Vec3::new(1.0, 2.0, 3.0), size: Vec3::new(1.0, 2.0, 3.0) };
        let m = TriMesh::cuboid(&b, [1.0; 3]);
        assert_eq!(m.positions.len(), 24);
        assert!((m.signed_volume() - 6.0).abs() < 1e-5);
        assert!((m.area() - 22.0).abs() < 1e-5);
        // Every face normal points away from the centre.
        for t in &m.triangles {
            let [a, bb, c] = m.corners(t);
            let n = (bb - a).cross(&(c - a));
            assert!(n.dot(&((a + bb + c) / 3.0 - b.center)) > 0.0);
        }
    }
}
