//! Axis-aligned boxes and rays in the object frame.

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
