//! Kinematics of articulated parts, exactly as the supplementary's "Dynamic
//! parts rendering" writes them, in physical units (radians, object units),
//! plus the map between physical values and the network's normalised `S`.

use crate::{geometry::Ray, Isometry, Joint, JointKind, UnitVec3};
use nalgebra::{Rotation3, Translation3, UnitQuaternion};
use std::f64::consts::PI;

/// `R(d, θ)`: the rotation by `θ` radians about the unit axis `d`
/// (right-handed, Rodrigues).
pub fn rotation(axis: &UnitVec3, angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(axis, angle)
}

/// Physical motion value from the network's normalised `S ∈ [-1, 1]`
/// (supp. Eqs. for `T_{p,t}`): revolute `θ = 2π·S`, prismatic `d = 2r·S`.
pub fn physical_from_normalised(kind: JointKind, s: f64, radius: f64) -> f64 {
    match kind {
        JointKind::Revolute => 2.0 * PI * s,
        JointKind::Prismatic => 2.0 * radius * s,
    }
}

/// The inverse of [`physical_from_normalised`].
pub fn normalised_from_physical(kind: JointKind, value: f64, radius: f64) -> f64 {
    match kind {
        JointKind::Revolute => value / (2.0 * PI),
        JointKind::Prismatic => value / (2.0 * radius),
    }
}

/// The stage-t rigid transform `T_{p,t}` taking a point of the part's rest
/// state to where it is at motion `value` (supp. "Dynamic parts rendering"):
/// prismatic `T(x) = x + d·D` with `d = 2r·S`; revolute
/// `T(x) = O + R(D, θ)(x − O)` with `θ = 2π·S`.
pub fn world_from_rest(joint: &Joint, value: f64) -> Isometry {
    match joint.kind {
        JointKind::Prismatic => Isometry::from_parts(
            Translation3::from(joint.axis.into_inner() * value),
            UnitQuaternion::identity(),
        ),
        JointKind::Revolute => {
            let q = UnitQuaternion::from_axis_angle(&joint.axis, value);
            // x ↦ O + R(x − O) = R x + (O − R O)
            let t = joint.pivot - q * joint.pivot;
            Isometry::from_parts(Translation3::from(t), q)
        }
    }
}

/// `ray_in_part`: the world ray moved inversely into the part's rest frame,
/// so that intersecting it with the rest-state box equals intersecting the
/// world ray with the moved part (supp. "Dynamic parts rendering").
///
/// Prismatic: `ô = o − d·D`, `v̂ = v`. Revolute: `ô = O + R(D, −θ)(o − O)`,
/// `v̂ = R(D, −θ) v`. The paper prints the revolute origin as
/// `ô = o + R(D, −θ)(o − O) + O`, which is a typo (it is not the inverse of
/// `T_{p,t}`: for θ = 0 it gives `2o`); we use the correct inverse.
/// The ray parameter `t` is preserved: `world(t)` corresponds to `part(t)`.
pub fn ray_in_part(ray_in_world: &Ray, joint: &Joint, value: f64) -> Ray {
    match joint.kind {
        JointKind::Prismatic => {
            Ray::new(ray_in_world.origin - joint.axis.into_inner() * value, ray_in_world.direction)
        }
        JointKind::Revolute => {
            let r_inv = rotation(&joint.axis, -value);
            Ray::new(
                joint.pivot + r_inv * (ray_in_world.origin - joint.pivot),
                r_inv * ray_in_world.direction,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Aabb, Vec3};
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn unit(v: [f64; 3]) -> Option<UnitVec3> {
        let v = Vec3::from(v);
        (v.norm() > 1e-3).then(|| UnitVec3::new_normalize(v))
    }

    /// Intersection of a ray with a box moved by `world_from_rest`, computed
    /// independently as a convex polytope clip against its six moved planes
    /// (Cyrus–Beck), not by moving the ray.
    fn intersect_moved_box(b: &Aabb, pose: &Isometry, ray: &Ray) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut n_rest = Vec3::zeros();
                n_rest[k] = sign;
                let mut p_rest = b.center;
                p_rest[k] += sign * b.size[k] * 0.5;
                let n = pose.rotation * n_rest;
                let p = pose * Point3::from(p_rest);
                // inside where n·(x − p) ≤ 0
                let denom = n.dot(&ray.direction);
                let num = n.dot(&(p.coords - ray.origin));
                if denom.abs() < 1e-12 {
                    if num < 0.0 {
                        return None;
                    }
                } else if denom > 0.0 {
                    t1 = t1.min(num / denom);
                } else {
                    t0 = t0.max(num / denom);
                }
            }
        }
        (t1 >= t0 && t1 >= 0.0).then_some((t0, t1))
    }

    fn arb_joint() -> impl Strategy<Value = Joint> {
        (prop::array::uniform3(-1.0f64..1.0), prop::array::uniform3(-1.0f64..1.0), prop::bool::ANY)
            .prop_filter_map("degenerate axis", |(a, o, rev)| {
                Some(Joint {
                    kind: if rev { JointKind::Revolute } else { JointKind::Prismatic },
                    axis: unit(a)?,
                    pivot: Vec3::from(o),
                    limits: [0.0, 1.0],
                })
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// The inverse-transformed ray meets the rest-state box exactly where
        /// the original ray meets the moved box.
        #[test]
        fn inverse_ray_against_rest_box_equals_ray_against_moved_box(
            joint in arb_joint(),
            value in -3.0f64..3.0,
            c in prop::array::uniform3(-0.5f64..0.5),
            s in prop::array::uniform3(0.05f64..1.0),
            target in prop::array::uniform3(-0.5f64..0.5),
            dir in prop::array::uniform3(-1.0f64..1.0),
        ) {
            let b = Aabb { center: Vec3::from(c), size: Vec3::from(s) };
            let pose = world_from_rest(&joint, value);
            let d = unit(dir).map(|u| u.into_inner()).unwrap_or(Vec3::x());
            let ray = Ray::new(Vec3::from(target) - d * 4.0, d);
            let expected = intersect_moved_box(&b, &pose, &ray);
            let got = b.intersect_ray(&ray_in_part(&ray, &joint, value));
            match (expected, got) {
                (None, None) => {}
                (Some(e), Some(g)) => {
                    prop_assert!((e.0 - g.0).abs() < 1e-9 && (e.1 - g.1).abs() < 1e-9, "{e:?} vs {g:?}");
                }
                // grazing rays may go either way within rounding
                (Some(e), None) | (None, Some(e)) => prop_assert!((e.1 - e.0).abs() < 1e-9, "{expected:?} vs {got:?}"),
            }
        }

        /// Moving a rest point and moving the ray inversely agree point-wise.
        #[test]
        fn ray_points_map_through_the_stage_transform(
            joint in arb_joint(), value in -3.0f64..3.0,
            o in prop::array::uniform3(-2.0f64..2.0), dir in prop::array::uniform3(-1.0f64..1.0), t in 0.0f64..5.0,
        ) {
            let ray = Ray::new(Vec3::from(o), Vec3::from(dir));
            let in_part = ray_in_part(&ray, &joint, value);
            let back = world_from_rest(&joint, value) * Point3::from(in_part.at(t));
            prop_assert!((back.coords - ray.at(t)).norm() < 1e-9);
        }

        #[test]
        fn normalised_round_trip(s in -1.0f64..1.0, r in 0.1f64..3.0) {
            for kind in [JointKind::Prismatic, JointKind::Revolute] {
                let v = physical_from_normalised(kind, s, r);
                prop_assert!((normalised_from_physical(kind, v, r) - s).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn revolute_quarter_turn_about_z_through_pivot() {
        let j = Joint {
            kind: JointKind::Revolute,
            axis: UnitVec3::new_normalize(Vec3::z()),
            pivot: Vec3::new(1.0, 0.0, 0.0),
            limits: [0.0, 2.0],
        };
        let p = world_from_rest(&j, PI / 2.0) * Point3::new(2.0, 0.0, 0.5);
        assert!((p.coords - Vec3::new(1.0, 1.0, 0.5)).norm() < 1e-12);
        // S = 0.25 is a quarter turn; prismatic S = 0.5 is one radius r… times 2r·S
        assert!(
            (physical_from_normalised(JointKind::Revolute, 0.25, 1.0) - PI / 2.0).abs() < 1e-12
        );
        assert!((physical_from_normalised(JointKind::Prismatic, 0.25, 2.0) - 1.0).abs() < 1e-12);
    }
}
