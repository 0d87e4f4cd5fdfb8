//! Mesh building blocks for the procedural categories: boxes, open shells,
//! hinged panels, handles, surfaces of revolution and swept bars, assembled
//! per part by [`PartBuilder`] (one texture atlas per part, see
//! [`crate::materials`]).

use crate::materials::{Material, FLAT_BAND, FLAT_UV};
use art_core::nalgebra::{Rotation3, Translation3, UnitQuaternion};
use art_core::{Aabb, Isometry, TriMesh, Vec3};

/// Assembles one part's mesh from pieces sharing the part's material.
#[derive(Debug)]
pub struct PartBuilder {
    mesh: TriMesh,
    material: Material,
    /// World size of one texture tile (the pattern is not stretched over
    /// faces smaller than this).
    tile: f64,
}

impl PartBuilder {
    pub fn new(material: Material, tile: f64) -> Self {
        PartBuilder { mesh: TriMesh::default(), material, tile }
    }

    fn push(&mut self, m: TriMesh) {
        let mut m = m;
        m.texture = None;
        m.base_color = [1.0; 3];
        if self.mesh.positions.is_empty() {
            self.mesh = m;
        } else {
            self.mesh.append(&m);
        }
    }

    /// A box showing the part's texture (UVs from world position, so the
    /// pattern keeps its scale), multiplied by `tint`.
    pub fn textured_box(&mut self, b: &Aabb, tint: [f32; 3]) {
        let mut m = TriMesh::cuboid(b, [1.0; 3]);
        let mut uvs = Vec::with_capacity(m.positions.len());
        for face in m.positions.chunks(4) {
            // The face's normal axis is the coordinate shared by its 4 vertices.
            let axis = (0..3)
                .find(|&k| face.iter().all(|p| (p[k] - face[0][k]).abs() < 1e-9))
                .unwrap_or(2);
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            let (lo_u, lo_v) = (b.min()[ua], b.min()[va]);
            let span = self.tile.max(b.size[ua]).max(b.size[va]);
            for p in face {
                let u = (p[ua] as f64 - lo_u) / span;
                let v = (p[va] as f64 - lo_v) / span;
                uvs.push([
                    u as f32 * 0.98 + 0.01,
                    FLAT_BAND + 0.01 + v as f32 * (1.0 - FLAT_BAND - 0.02),
                ]);
            }
        }
        m.colors = Some(vec![tint; m.positions.len()]);
        m.uvs = Some(uvs);
        self.push(m);
    }

    /// A box of flat colour.
    pub fn flat_box(&mut self, b: &Aabb, color: [f32; 3]) {
        self.flat_mesh(TriMesh::cuboid(b, [1.0; 3]), color);
    }

    /// Any mesh in a flat colour.
    pub fn flat_mesh(&mut self, mut m: TriMesh, color: [f32; 3]) {
        m.uvs = Some(vec![FLAT_UV; m.positions.len()]);
        m.colors = Some(vec![color; m.positions.len()]);
        self.push(m);
    }

    /// A mesh whose UVs (in [0, 1]²) index the pattern area of the texture.
    pub fn textured_mesh(&mut self, mut m: TriMesh, tint: [f32; 3]) {
        let uvs: Vec<[f32; 2]> = m
            .uvs
            .take()
            .unwrap_or_else(|| vec![[0.5, 0.5]; m.positions.len()])
            .into_iter()
            .map(|[u, v]| {
                [
                    u.clamp(0.0, 1.0) * 0.98 + 0.01,
                    FLAT_BAND + 0.01 + v.clamp(0.0, 1.0) * (1.0 - FLAT_BAND - 0.02),
                ]
            })
            .collect();
        m.uvs = Some(uvs);
        m.colors = Some(vec![tint; m.positions.len()]);
        self.push(m);
    }

    /// The assembled mesh with the part's texture.
    pub fn finish(self) -> TriMesh {
        let mut m = self.mesh;
        m.texture = Some(self.material.texture);
        m.base_color = [1.0; 3];
        m
    }

    pub fn albedo(&self) -> [f32; 3] {
        self.material.albedo
    }
}

/// Which face of a box is left open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Open {
    Front,
    Top,
}

/// The five wall slabs of a box of outer size `outer` open on one side,
/// walls `wall` thick. Slabs overlap at the edges (no cracks).
pub fn shell_slabs(outer: &Aabb, wall: f64, open: Open) -> Vec<Aabb> {
    let (lo, hi) = (outer.min(), outer.max());
    let slab = |a: Vec3, b: Vec3| Aabb::from_min_max(a, b);
    let mut out = vec![
        slab(lo, Vec3::new(lo.x + wall, hi.y, hi.z)), // left
        slab(Vec3::new(hi.x - wall, lo.y, lo.z), hi), // right
        slab(Vec3::new(lo.x, hi.y - wall, lo.z), hi), // back
        slab(lo, Vec3::new(hi.x, hi.y, lo.z + wall)), // bottom
    ];
    match open {
        Open::Front => out.push(slab(Vec3::new(lo.x, lo.y, hi.z - wall), hi)), // top
        Open::Top => out.push(slab(lo, Vec3::new(hi.x, lo.y + wall, hi.z))),   // front
    }
    out
}

/// Handle styles for doors and drawers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandleStyle {
    /// A bar on two posts.
    Bar,
    /// A small square knob.
    Knob,
    /// A thin long strip.
    Strip,
}

/// Boxes of a handle on the front face (`y = front_y`, protruding to −Y) of
/// a panel, centred at `(x, z)`; `vertical` orients the bar along Z; `len` is
/// the bar length.
pub fn handle_boxes(
    style: HandleStyle,
    x: f64,
    z: f64,
    front_y: f64,
    len: f64,
    vertical: bool,
    scale: f64,
) -> Vec<Aabb> {
    let t = 0.018 * scale; // bar thickness
    let depth = 0.035 * scale; // how far it stands out
    let along = |l: f64, w: f64| if vertical { Vec3::new(w, 0.0, l) } else { Vec3::new(l, 0.0, w) };
    let at = |dx: f64, dz: f64, size: Vec3, y0: f64, y1: f64| {
        let s = Vec3::new(size.x, y1 - y0, size.z);
        Aabb { center: Vec3::new(x + dx, 0.5 * (y0 + y1), z + dz), size: s }
    };
    match style {
        HandleStyle::Bar => {
            let bar = at(0.0, 0.0, along(len, t), front_y - depth, front_y - depth + t);
            let off = 0.5 * len - t;
            let (px, pz) = if vertical { (0.0, off) } else { (off, 0.0) };
            let post_size = Vec3::new(t, 0.0, t);
            vec![
                bar,
                at(px, pz, post_size, front_y - depth + t * 0.5, front_y + 0.002),
                at(-px, -pz, post_size, front_y - depth + t * 0.5, front_y + 0.002),
            ]
        }
        HandleStyle::Knob => {
            let k = 0.035 * scale;
            vec![at(0.0, 0.0, Vec3::new(k, 0.0, k), front_y - depth, front_y + 0.002)]
        }
        HandleStyle::Strip => {
            vec![at(0.0, 0.0, along(len, t * 0.8), front_y - 0.5 * depth, front_y + 0.002)]
        }
    }
}

/// A surface of revolution about +Z: the profile `(radius, z)` turned in
/// `segments` steps, translated by `centre`. UVs: u around, v along the
/// profile. Triangles are oriented so that a profile running
/// counter-clockwise in the (r, z) half-plane (outward on the bottom, up the
/// outside, inward on top) faces outward.
pub fn lathe(profile: &[(f64, f64)], segments: usize, centre: Vec3) -> TriMesh {
    let mut m = TriMesh { base_color: [1.0; 3], ..Default::default() };
    let mut uvs = Vec::new();
    let mut cum = vec![0.0];
    for w in profile.windows(2) {
        let d = ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt();
        cum.push(cum[cum.len() - 1] + d);
    }
    let total = cum[cum.len() - 1].max(1e-12);
    for s in 0..=segments {
        let a = std::f64::consts::TAU * s as f64 / segments as f64;
        for (k, &(r, z)) in profile.iter().enumerate() {
            let p = centre + Vec3::new(r * a.cos(), r * a.sin(), z);
            m.positions.push([p.x as f32, p.y as f32, p.z as f32]);
            uvs.push([s as f32 / segments as f32, (cum[k] / total) as f32]);
        }
    }
    let n = profile.len() as u32;
    for s in 0..segments as u32 {
        for k in 0..n - 1 {
            let (a, b) = (s * n + k, s * n + k + 1);
            let (c, d) = ((s + 1) * n + k, (s + 1) * n + k + 1);
            m.triangles.push([a, c, d]);
            m.triangles.push([a, d, b]);
        }
    }
    m.uvs = Some(uvs);
    m
}

/// A bar of square cross-section `t` from `a` to `b` (an oriented box).
pub fn bar_between(a: Vec3, b: Vec3, t: f64) -> TriMesh {
    let d = b - a;
    let len = d.norm().max(1e-9);
    let local = Aabb { center: Vec3::zeros(), size: Vec3::new(t, t, len + t) };
    let rot = Rotation3::rotation_between(&Vec3::z(), &d)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI));
    let pose = Isometry::from_parts(
        Translation3::from((a + b) * 0.5),
        UnitQuaternion::from_rotation_matrix(&rot),
    );
    TriMesh::cuboid(&local, [1.0; 3]).transformed(&pose)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lathe_of_a_closed_profile_is_an_outward_solid() {
        // A cylinder r = 1, h = 2: bottom centre → rim → top rim → top centre.
        let m = lathe(&[(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0)], 64, Vec3::zeros());
        let v = m.signed_volume();
        let exact = std::f64::consts::PI * 2.0;
        assert!(v > 0.0 && (v - exact).abs() / exact < 0.01, "{v}");
    }

    #[test]
    fn bar_between_spans_its_end_points() {
        let m = bar_between(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), 0.1);
        let b = m.aabb().expect("box");
        assert!(b.max().x > 1.0 && b.min().x < 0.0 && b.size.z < 0.15, "{b:?}");
        assert!(m.signed_volume() > 0.0);
    }
}
