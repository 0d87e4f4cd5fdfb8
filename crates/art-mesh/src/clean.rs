//! Mesh clean-up and checks: small components, zero-area triangles, unused
//! vertices; edge manifoldness; flatness (MuJoCo rejects coplanar meshes)
//! and a box fallback.

use crate::table::FACES;
use art_core::{Aabb, TriMesh, Vec3};
use std::collections::HashMap;

/// What a component's size is measured by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ComponentMeasure {
    Triangles,
    Area,
}

/// Settings of [`clean_mesh`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanOptions {
    /// Components smaller than this fraction of the largest are removed
    /// (0 keeps all). Default 0.05.
    pub min_component_fraction: f64,
    /// Default [`ComponentMeasure::Area`].
    pub measure: ComponentMeasure,
}

impl Default for CleanOptions {
    fn default() -> Self {
        CleanOptions { min_component_fraction: 0.05, measure: ComponentMeasure::Area }
    }
}

/// What [`clean_mesh`] removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanReport {
    pub degenerate_triangles: usize,
    pub removed_components: usize,
    /// Triangles in the removed components.
    pub removed_component_triangles: usize,
    pub unused_vertices: usize,
    /// Components left.
    pub components: usize,
}

/// Removes zero-area triangles, then components below
/// `min_component_fraction` of the largest, then unused vertices.
pub fn clean_mesh(mesh: &mut TriMesh, opts: &CleanOptions) -> CleanReport {
    let degenerate_triangles = remove_degenerate_triangles(mesh);
    let before = mesh.triangles.len();
    let removed_components =
        remove_small_components(mesh, opts.min_component_fraction, opts.measure);
    let removed_component_triangles = before - mesh.triangles.len();
    let unused_vertices = remove_unused_vertices(mesh);
    CleanReport {
        degenerate_triangles,
        removed_components,
        removed_component_triangles,
        unused_vertices,
        components: triangle_components(mesh).1,
    }
}

/// A triangle counts as zero-area when twice its area is at most this times
/// its longest edge squared (its height is ~10⁻¹⁰ of its length: rounding).
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-10;

fn vertex(mesh: &TriMesh, i: u32) -> Option<Vec3> {
    let p = mesh.positions.get(i as usize)?;
    p.iter().all(|v| v.is_finite()).then(|| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
}

fn is_degenerate_triangle(mesh: &TriMesh, t: &[u32; 3]) -> bool {
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return true;
    }
    let (Some(a), Some(b), Some(c)) = (vertex(mesh, t[0]), vertex(mesh, t[1]), vertex(mesh, t[2]))
    else {
        return true;
    };
    let area2 = (b - a).cross(&(c - a)).norm();
    let longest = (b - a).norm_squared().max((c - a).norm_squared()).max((c - b).norm_squared());
    area2 <= DEGENERATE_RELATIVE_AREA * longest
}

/// Removes triangles with a repeated or out-of-range vertex, a non-finite
/// position or zero area (see [`DEGENERATE_RELATIVE_AREA`]). Returns how
/// many went. Vertices are kept ([`remove_unused_vertices`]).
pub fn remove_degenerate_triangles(mesh: &mut TriMesh) -> usize {
    let before = mesh.triangles.len();
    let keep: Vec<bool> = mesh.triangles.iter().map(|t| !is_degenerate_triangle(mesh, t)).collect();
    let mut it = keep.iter();
    mesh.triangles.retain(|_| *it.next().unwrap_or(&true));
    before - mesh.triangles.len()
}

/// Removes vertices no triangle uses, keeping UVs and colours aligned
/// (dropped if their length does not match). Returns how many went.
pub fn remove_unused_vertices(mesh: &mut TriMesh) -> usize {
    let n = mesh.positions.len();
    let mut used = vec![false; n];
    for t in &mesh.triangles {
        for &i in t {
            if let Some(u) = used.get_mut(i as usize) {
                *u = true;
            }
        }
    }
    let mut new_index = vec![u32::MAX; n];
    let mut count = 0u32;
    for (i, &u) in used.iter().enumerate() {
        if u {
            new_index[i] = count;
            count += 1;
        }
    }
    fn compact<T: Copy>(v: &[T], used: &[bool]) -> Vec<T> {
        v.iter().zip(used).filter(|(_, &u)| u).map(|(x, _)| *x).collect()
    }
    mesh.positions = compact(&mesh.positions, &used);
    mesh.uvs = mesh.uvs.take().filter(|u| u.len() == n).map(|u| compact(&u, &used));
    mesh.colors = mesh.colors.take().filter(|c| c.len() == n).map(|c| compact(&c, &used));
    for t in &mut mesh.triangles {
        *t = t.map(|i| new_index.get(i as usize).copied().unwrap_or(u32::MAX));
    }
    mesh.triangles.retain(|t| t.iter().all(|&i| i != u32::MAX));
    n - count as usize
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

/// Connected components (triangles sharing a vertex index): a label per
/// triangle, numbered in order of first triangle, and the count. Triangles
/// with an out-of-range index get their own component.
pub fn triangle_components(mesh: &TriMesh) -> (Vec<u32>, usize) {
    let n = mesh.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for t in &mesh.triangles {
        if t.iter().any(|&i| i as usize >= n) {
            continue;
        }
        for &v in &t[1..] {
            let (ra, rb) = (find(&mut parent, t[0]), find(&mut parent, v));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
    }
    let mut label_of_root: HashMap<u32, u32> = HashMap::new();
    let mut labels = Vec::with_capacity(mesh.triangles.len());
    let mut count = 0u32;
    for t in &mesh.triangles {
        let key = if t.iter().any(|&i| i as usize >= n) {
            u32::MAX - count
        } else {
            find(&mut parent, t[0])
        };
        let label = *label_of_root.entry(key).or_insert_with(|| {
            count += 1;
            count - 1
        });
        labels.push(label);
    }
    (labels, count as usize)
}

/// Removes the components whose size (triangle count or area) is below
/// `min_fraction` of the largest's. Returns how many components went.
/// Vertices are kept ([`remove_unused_vertices`]). Components are found by
/// shared vertex indices: run it on an indexed mesh (before
/// [`crate::bake_texture`]).
pub fn remove_small_components(
    mesh: &mut TriMesh,
    min_fraction: f64,
    measure: ComponentMeasure,
) -> usize {
    let (labels, count) = triangle_components(mesh);
    if count < 2 {
        return 0;
    }
    let mut size = vec![0.0f64; count];
    for (t, &l) in mesh.triangles.iter().zip(&labels) {
        size[l as usize] += match measure {
            ComponentMeasure::Triangles => 1.0,
            ComponentMeasure::Area => {
                match (vertex(mesh, t[0]), vertex(mesh, t[1]), vertex(mesh, t[2])) {
                    (Some(a), Some(b), Some(c)) => 0.5 * (b - a).cross(&(c - a)).norm(),
                    _ => 0.0,
                }
            }
        };
    }
    let largest = size.iter().copied().fold(0.0, f64::max);
    let keep: Vec<bool> = size.iter().map(|&s| s >= min_fraction * largest).collect();
    let mut it = labels.iter();
    mesh.triangles.retain(|_| it.next().is_some_and(|&l| keep[l as usize]));
    keep.iter().filter(|&&k| !k).count()
}

/// Edge statistics of a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EdgeReport {
    /// Vertices used by triangles, undirected edges, triangles.
    pub vertices: usize,
    pub edges: usize,
    pub triangles: usize,
    /// Edges of one triangle (holes, open borders).
    pub boundary_edges: usize,
    /// Edges of more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges of two triangles that traverse it the same way.
    pub inconsistent_edges: usize,
}

impl EdgeReport {
    /// Every edge belongs to exactly two triangles.
    pub fn is_watertight(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0
    }

    /// Watertight, and neighbouring triangles agree on orientation.
    pub fn is_closed_oriented(&self) -> bool {
        self.is_watertight() && self.inconsistent_edges == 0
    }

    /// `V − E + F` (2 for a sphere, 0 for a torus, summed over components).
    pub fn euler_characteristic(&self) -> i64 {
        self.vertices as i64 - self.edges as i64 + self.triangles as i64
    }
}

/// Counts edge uses by vertex index (a closed but unindexed mesh, as
/// [`crate::bake_texture`] makes, has only boundary edges).
pub fn edge_report(mesh: &TriMesh) -> EdgeReport {
    // (lo, hi) → (uses lo→hi, uses hi→lo).
    let mut uses: HashMap<(u32, u32), (u32, u32)> =
        HashMap::with_capacity(mesh.triangles.len() * 2);
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if let Some(u) = used.get_mut(a as usize) {
                *u = true;
            }
            let e = uses.entry((a.min(b), a.max(b))).or_default();
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    let mut r = EdgeReport {
        vertices: used.iter().filter(|&&u| u).count(),
        edges: uses.len(),
        triangles: mesh.triangles.len(),
        ..Default::default()
    };
    for &(f, b) in uses.values() {
        match f + b {
            1 => r.boundary_edges += 1,
            2 => r.inconsistent_edges += usize::from(f != 1),
            _ => r.non_manifold_edges += 1,
        }
    }
    r
}

/// Meshes thinner than this fraction of their extent count as flat.
pub const FLAT_TOLERANCE: f64 = 1e-5;

/// The thickness of the vertices used by triangles across their plane,
/// relative to their extent; `None` for no triangles or a non-finite
/// position. The plane is through three extreme vertices (`a`, the vertex
/// `b` farthest from `a`, the vertex farthest from line `ab`), so this may
/// overestimate the thinnest width by a small factor, but is 0 for coplanar
/// vertices.
pub fn flatness(mesh: &TriMesh) -> Option<f64> {
    let mut pts = Vec::new();
    let mut seen = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for &i in t {
            let s = seen.get_mut(i as usize)?;
            if !*s {
                *s = true;
                pts.push(vertex(mesh, i)?);
            }
        }
    }
    let a = *pts.first()?;
    let farthest = |f: &dyn Fn(&Vec3) -> f64| {
        pts.iter().map(|p| (f(p), *p)).fold((0.0, a), |m, x| if x.0 > m.0 { x } else { m })
    };
    let (_, b) = farthest(&|p| (p - a).norm_squared());
    let ab = b - a;
    let extent = ab.norm();
    if extent == 0.0 {
        return Some(0.0);
    }
    let dir = ab / extent;
    let (_, c) = farthest(&|p| {
        let d = p - a;
        (d - dir * d.dot(&dir)).norm_squared()
    });
    let normal = ab.cross(&(c - a));
    let nn = normal.norm();
    if nn <= 1e-300 {
        return Some(0.0);
    }
    let normal = normal / nn;
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for p in &pts {
        let h = normal.dot(&(p - a));
        lo = lo.min(h);
        hi = hi.max(h);
    }
    Some((hi - lo) / extent)
}

/// Whether the mesh is empty or (nearly) flat — coplanar vertices, which
/// MuJoCo rejects (its convex hull needs a volume). Callers then use
/// [`box_mesh`].
pub fn is_degenerate(mesh: &TriMesh) -> bool {
    flatness(mesh).is_none_or(|f| f <= FLAT_TOLERANCE)
}

/// A closed, indexed box (8 vertices, 12 triangles, outward, base colour
/// white): the fallback where extraction gives a degenerate mesh. Sides
/// below `10⁻³` of the longest (or 10⁻⁶) are widened to that, so the box is
/// never flat; a non-finite box gives the unit cube at the origin.
pub fn box_mesh(aabb: &Aabb) -> TriMesh {
    let finite = aabb.center.iter().chain(aabb.size.iter()).all(|v| v.is_finite());
    let (center, size) =
        if finite { (aabb.center, aabb.size.abs()) } else { (Vec3::zeros(), Vec3::repeat(1.0)) };
    let min_side = (size.max() * 1e-3).max(1e-6);
    let b = Aabb { center, size: size.map(|s| s.max(min_side)) };
    let positions = b.corners().map(|p| [p.x as f32, p.y as f32, p.z as f32]).to_vec();
    let mut triangles = Vec::with_capacity(12);
    for f in FACES {
        let [a, b, c, d] = f.map(u32::from);
        triangles.push([a, b, c]);
        triangles.push([a, c, d]);
    }
    TriMesh { positions, triangles, base_color: [1.0; 3], ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(z: impl Fn(f32, f32) -> f32) -> TriMesh {
        let positions =
            [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|(x, y)| [x, y, z(x, y)]).to_vec();
        TriMesh { positions, triangles: vec![[0, 1, 2], [0, 2, 3]], ..Default::default() }
    }

    #[test]
    fn flat_quad_is_degenerate_and_box_is_not() {
        assert!(is_degenerate(&quad(|_, _| 0.5)));
        // Tilted but still planar.
        assert!(is_degenerate(&quad(|x, y| 0.3 * x - 0.7 * y)));
        // A bent quad is not flat.
        assert!(!is_degenerate(&quad(|x, y| 0.2 * x * y)));
        assert!(is_degenerate(&TriMesh::default()));
        let b = Aabb { center: Vec3::new(1.0, 2.0, 3.0), size: Vec3::new(1.0, 0.0, 2.0) };
        let m = box_mesh(&b);
        assert!(!is_degenerate(&m));
        let r = edge_report(&m);
        assert!(r.is_closed_oriented());
        assert_eq!(r.euler_characteristic(), 2);
        assert!(m.signed_volume() > 0.0);
        let unit = box_mesh(&Aabb { center: Vec3::zeros(), size: Vec3::repeat(2.0) });
        assert!((unit.signed_volume() - 8.0).abs() < 1e-5);
        assert!((unit.area() - 24.0).abs() < 1e-5);
    }

    #[test]
    fn degenerate_and_unused_are_removed() {
        let mut m = quad(|_, _| 0.0);
        m.positions.push([0.5, 0.0, 0.0]); // 4: on edge 0–1
        m.positions.push([9.0, 9.0, 9.0]); // 5: unused
        m.colors = Some((0..6).map(|i| [i as f32; 3]).collect());
        m.triangles.push([0, 4, 1]); // colinear
        m.triangles.push([2, 2, 3]); // repeated
        m.triangles.push([0, 1, 7]); // out of range
        assert_eq!(remove_degenerate_triangles(&mut m), 3);
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(remove_unused_vertices(&mut m), 2);
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.colors.as_ref().map(|c| c[3]), Some([3.0; 3]));
    }

    #[test]
    fn small_components_are_removed_by_size() {
        let mut big = box_mesh(&Aabb { center: Vec3::zeros(), size: Vec3::repeat(1.0) });
        let small = box_mesh(&Aabb { center: Vec3::repeat(3.0), size: Vec3::repeat(0.1) });
        big.append(&small);
        assert_eq!(triangle_components(&big).1, 2);
        // Same triangle count: nothing goes by count.
        let mut by_count = big.clone();
        assert_eq!(remove_small_components(&mut by_count, 0.5, ComponentMeasure::Triangles), 0);
        let report = clean_mesh(&mut big, &CleanOptions::default());
        assert_eq!(report.removed_components, 1);
        assert_eq!(report.removed_component_triangles, 12);
        assert_eq!(report.unused_vertices, 8);
        assert_eq!(report.components, 1);
        assert_eq!(big.positions.len(), 8);
    }
}
