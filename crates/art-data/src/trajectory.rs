//! Trajectories: the motion values of every part in each of the T states of
//! a sequence. The rest state (all closed) is value 0 for every joint; each
//! state draws values inside the joint limits, states differ, and at least
//! one part visibly moves between them.

use crate::categories::ObjectSpec;
use rand::Rng;

/// Fraction of its range that at least one part must move between some two
/// states for the motion to count as visible.
pub const VISIBLE_FRACTION: f64 = 0.3;

/// Draws `states` states: `result[p][t]` is part `p`'s value in state `t`
/// (0 for the base and for static parts).
pub fn draw_states(spec: &ObjectSpec, states: usize, rng: &mut impl Rng) -> Vec<Vec<f64>> {
    let parts = &spec.object.parts;
    let mut values = vec![vec![0.0; states]; parts.len()];
    if spec.object.movable().next().is_none() || states == 0 {
        return values;
    }
    for _attempt in 0..100 {
        for (p, part) in parts.iter().enumerate() {
            if let Some(j) = part.joint {
                for t in 0..states {
                    // A quarter of the draws sit exactly at the rest state or
                    // fully open, as real sequences often do.
                    let u: f64 = rng.random();
                    values[p][t] = if u < 0.15 {
                        0.0
                    } else if u < 0.25 {
                        j.limits[1]
                    } else {
                        rng.random_range(j.limits[0]..=j.limits[1])
                    };
                }
            }
        }
        for &(part, gate, fraction) in &spec.requires {
            let max = parts[gate].joint.map_or(0.0, |j| j.limits[1]);
            for t in 0..states {
                if values[gate][t] < fraction * max {
                    values[part][t] = 0.0;
                }
            }
        }
        let visible = parts.iter().enumerate().any(|(p, part)| {
            part.joint.is_some_and(|j| {
                let v = &values[p];
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
                hi - lo >= VISIBLE_FRACTION * j.limits[1]
            })
        });
        let distinct = (0..states).all(|a| {
            (0..a).all(|b| parts.iter().enumerate().any(|(p, _)| values[p][a] != values[p][b]))
        });
        if (visible || states == 1) && distinct {
            return values;
        }
    }
    // Fall back to a plain closed → open sequence (always valid).
    for (p, part) in parts.iter().enumerate() {
        if let Some(j) = part.joint {
            for t in 0..states {
                values[p][t] = j.limits[1] * t as f64 / (states.max(2) - 1) as f64;
            }
        }
    }
    for &(part, gate, fraction) in &spec.requires {
        let max = parts[gate].joint.map_or(0.0, |j| j.limits[1]);
        for t in 0..states {
            if values[gate][t] < fraction * max {
                values[part][t] = 0.0;
            }
        }
    }
    values
}
