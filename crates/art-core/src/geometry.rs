//! Axis-aligned boxes and rays in the object frame, and the similarity that
//! relates the object frame to another (a capture's world, an asset's source).

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box given by its centre and side lengths (the paper's
/// `B = (B_center, B_size)`; `bbox` in parts.json).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub center: Vec3,
    pub size: Vec3,
}

impl Aabb {
    /// The box spanning `min..max`.
    pub fn from_min_max(min: Vec3, max: Vec3) -> Self {
        Aabb { center: (min + max) * 0.5, size: max - min }
    }

    /// The smallest box holding every point; `None` for no points.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Option<Self> {
        let mut it = points.into_iter();
        let first = it.next()?;
        let (mut lo, mut hi) = (first, first);
        for p in it {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        Some(Aabb::from_min_max(lo, hi))
    }

    pub fn min(&self) -> Vec3 {
        self.center - self.size * 0.5
    }

    pub fn max(&self) -> Vec3 {
        self.center + self.size * 0.5
    }

    pub fn volume(&self) -> f64 {
        self.size.x * self.size.y * self.size.z
    }

    /// The eight corners, x varying fastest.
    pub fn corners(&self) -> [Vec3; 8] {
        let (lo, hi) = (self.min(), self.max());
        std::array::from_fn(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
    }

    pub fn contains(&self, p: &Vec3) -> bool {
        let d = (p - self.center).abs();
        let h = self.size * 0.5;
        d.x <= h.x && d.y <= h.y && d.z <= h.z
    }

    /// The union of two boxes.
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb::from_min_max(self.min().inf(&other.min()), self.max().sup(&other.max()))
    }

    /// Volume of the intersection of two boxes (0 when they are disjoint).
    pub fn intersection_volume(&self, other: &Aabb) -> f64 {
        let lo = self.min().sup(&other.min());
        let hi = self.max().inf(&other.max());
        let d = (hi - lo).map(|v| v.max(0.0));
        d.x * d.y * d.z
    }

    /// Maps a point into the box's normalised coordinates `x̂ ∈ [-1, 1]³`
    /// (supp. "Rendering Articulated Object": the part's local coordinates).
    pub fn normalised_from_object(&self, p: &Vec3) -> Vec3 {
        (p - self.center).component_div(&(self.size * 0.5))
    }

    /// Slab test: the parameter interval `[t_near, t_far]` (with `t_far ≥
    /// max(t_near, 0)`) where `ray` is inside the box, or `None` if it misses.
    /// `t` is in units of the ray direction's length.
    pub fn intersect_ray(&self, ray: &Ray) -> Option<(f64, f64)> {
        let (lo, hi) = (self.min(), self.max());
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        for k in 0..3 {
            let o = ray.origin[k];
            let d = ray.direction[k];
            if d.abs() < 1e-300 {
                if o < lo[k] || o > hi[k] {
                    return None;
                }
                continue;
            }
            let (mut a, mut b) = ((lo[k] - o) / d, (hi[k] - o) / d);
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            t0 = t0.max(a);
            t1 = t1.min(b);
        }
        (t1 >= t0 && t1 >= 0.0).then_some((t0, t1))
    }
}

/// A ray `origin + t · direction`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Ray { origin, direction }
    }

    pub fn at(&self, t: f64) -> Vec3 {
        self.origin + self.direction * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_unit_box_at_analytic_distances() {
        let b = Aabb { center: Vec3::zeros(), size: Vec3::new(2.0, 2.0, 2.0) };
        let r = Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(b.intersect_ray(&r), Some((4.0, 6.0)));
        let miss = Ray::new(Vec3::new(-5.0, 2.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(b.intersect_ray(&miss), None);
        let behind = Ray::new(Vec3::new(5.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(b.intersect_ray(&behind), None);
    }

    #[test]
    fn intersection_volume_of_overlapping_boxes() {
        let a = Aabb::from_min_max(Vec3::zeros(), Vec3::new(2.0, 2.0, 2.0));
        let b = Aabb::from_min_max(Vec3::new(1.0, 1.0, 1.0), Vec3::new(3.0, 3.0, 3.0));
        assert!((a.intersection_volume(&b) - 1.0).abs() < 1e-12);
        assert!((a.union(&b).volume() - 27.0).abs() < 1e-12);
    }
}

/// A similarity `x ↦ s·R·x + t` (FORMATS.md's `capture_from_object`: a
/// point `x` of the object frame is `s·R·x + t` in the other frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub rotation: nalgebra::Rotation3<f64>,
    pub translation: Vec3,
    pub scale: f64,
}

impl Similarity {
    pub fn identity() -> Self {
        Similarity {
            rotation: nalgebra::Rotation3::identity(),
            translation: Vec3::zeros(),
            scale: 1.0,
        }
    }

    /// `s·R·x + t`.
    pub fn apply_point(&self, x: &Vec3) -> Vec3 {
        self.rotation * x * self.scale + self.translation
    }

    /// `R·v` (a direction; no scale).
    pub fn apply_direction(&self, v: &Vec3) -> Vec3 {
        self.rotation * v
    }

    /// The inverse map `y ↦ Rᵀ(y − t)/s`.
    pub fn inverse(&self) -> Similarity {
        let r = self.rotation.inverse();
        Similarity {
            rotation: r,
            translation: -(r * self.translation) / self.scale,
            scale: 1.0 / self.scale,
        }
    }

    /// `self ∘ other` (first `other`, then `self`).
    pub fn compose(&self, other: &Similarity) -> Similarity {
        Similarity {
            rotation: self.rotation * other.rotation,
            translation: self.apply_point(&other.translation),
            scale: self.scale * other.scale,
        }
    }

    /// A rigid pose `frame_from_local` carried through the map: the same
    /// rotation composed, its origin mapped (a camera keeps its intrinsics).
    pub fn apply_isometry(&self, pose: &crate::Isometry) -> crate::Isometry {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&self.rotation) * pose.rotation;
        let t = self.apply_point(&pose.translation.vector);
        crate::Isometry::from_parts(nalgebra::Translation3::from(t), q)
    }

    /// Whether the map is the identity within `tol`.
    pub fn is_identity(&self, tol: f64) -> bool {
        (self.scale - 1.0).abs() <= tol
            && self.translation.norm() <= tol
            && (self.rotation.matrix() - nalgebra::Matrix3::identity()).abs().max() <= tol
    }
}

/// FORMATS.md's JSON form: `{"rotation": [[3×3]], "translation": [x, y, z],
/// "scale": s}` (rows of `R`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimilarityEntry {
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub scale: f64,
}

impl From<&Similarity> for SimilarityEntry {
    fn from(s: &Similarity) -> Self {
        let m = s.rotation.matrix();
        SimilarityEntry {
            rotation: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])),
            translation: s.translation.into(),
            scale: s.scale,
        }
    }
}

impl SimilarityEntry {
    /// The similarity, or why the entry is not one (a rotation that is not
    /// orthonormal with determinant 1, a scale that is not finite and
    /// positive, a translation that is not finite).
    pub fn to_similarity(&self) -> std::result::Result<Similarity, String> {
        let m = nalgebra::Matrix3::from_fn(|i, j| self.rotation[i][j]);
        let off = (m.transpose() * m - nalgebra::Matrix3::identity()).abs().max();
        if !m.iter().all(|v| v.is_finite()) || off > 1e-6 || (m.determinant() - 1.0).abs() > 1e-6 {
            return Err(
                "rotation is not a rotation matrix (orthonormal rows, determinant 1)".into()
            );
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(format!("scale {} is not a finite value > 0", self.scale));
        }
        if !self.translation.iter().all(|v| v.is_finite()) {
            return Err("translation is not finite".into());
        }
        Ok(Similarity {
            rotation: nalgebra::Rotation3::from_matrix_unchecked(m),
            translation: Vec3::from(self.translation),
            scale: self.scale,
        })
    }
}

#[cfg(test)]
mod similarity_tests {
    use super::*;

    #[test]
    fn a_similarity_and_its_inverse_undo_each_other() {
        let s = Similarity {
            rotation: nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1),
            translation: Vec3::new(5.0, -2.0, 100.0),
            scale: 7.5,
        };
        let x = Vec3::new(0.2, -0.7, 0.4);
        let y = s.apply_point(&x);
        assert!((y - (s.rotation * x * 7.5 + s.translation)).norm() < 1e-12);
        assert!((s.inverse().apply_point(&y) - x).norm() < 1e-12);
        assert!(s.compose(&s.inverse()).is_identity(1e-12));
        let pose = crate::Isometry::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.1, 0.2, -0.3));
        let moved = s.apply_isometry(&pose);
        // A camera carried by the map: its centre mapped, its directions rotated.
        assert!(
            (moved.translation.vector - s.apply_point(&pose.translation.vector)).norm() < 1e-12
        );
        let dir = moved.rotation * Vec3::z();
        assert!((dir - s.rotation * (pose.rotation * Vec3::z())).norm() < 1e-12);
        let entry = SimilarityEntry::from(&s);
        assert_eq!(entry.to_similarity().map(|b| (b.apply_point(&x) - y).norm() < 1e-12), Ok(true));
        let bad = SimilarityEntry { scale: -1.0, ..entry };
        assert!(bad.to_similarity().is_err());
    }
}
