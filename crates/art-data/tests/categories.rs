//! Every category produces valid objects: 200 seeds each, checked for the
//! structural invariants, the conventions (part order, limits, values in
//! range), no overlapping movable parts at rest, and the P ≤ 8 part budget.

use art_core::conventions::convention_violations;
use art_data::trajectory::draw_states;
use art_data::{build_object, Category};
use rand::SeedableRng;

fn check(category: Category, seed: u64) -> Result<(), String> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let spec = build_object(category, &mut rng, 1.0);
    let mut obj = spec.object.clone();
    let values = draw_states(&spec, 2, &mut rng);
    for (p, v) in obj.parts.iter_mut().zip(values) {
        p.values = v;
    }
    obj.validate()?;
    let v = convention_violations(&obj);
    if !v.is_empty() {
        return Err(v.join("; "));
    }
    let (centre, r) = art_core::conventions::bounding_sphere(&obj);
    if centre.norm() > 1e-6 || (r - 1.0).abs() > 1e-6 {
        return Err(format!("not normalised: centre {centre:?}, radius {r}"));
    }
    if !(2..=8).contains(&obj.parts.len()) {
        return Err(format!("{} parts", obj.parts.len()));
    }
    let movable: Vec<_> = obj.movable().collect();
    if category != Category::Static && movable.is_empty() {
        return Err("no movable part".into());
    }
    for (a, pa, _) in &movable {
        for (b, pb, _) in &movable {
            if a < b {
                let overlap = pa.bbox.intersection_volume(&pb.bbox);
                let smaller = pa.bbox.volume().min(pb.bbox.volume());
                if overlap > 1e-3 * smaller {
                    return Err(format!("parts {a} and {b} overlap at rest ({overlap:.2e})"));
                }
            }
        }
    }
    if category != Category::Static {
        let moved = obj
            .movable()
            .any(|(_, p, j)| (p.values[1] - p.values[0]).abs() >= 0.3 * j.limits[1] - 1e-12);
        if !moved {
            return Err("no part visibly moves".into());
        }
    }
    Ok(())
}

#[test]
fn every_category_is_valid_for_200_seeds() {
    let mut failures = vec![];
    for category in Category::ARTICULATED.into_iter().chain([Category::Static]) {
        for seed in 0..200 {
            if let Err(e) = check(category, seed) {
                failures.push(format!("{} seed {seed}: {e}", category.name()));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures, first: {:#?}",
        failures.len(),
        &failures[..failures.len().min(10)]
    );
}

#[test]
fn same_seed_gives_the_same_object() {
    for category in Category::ARTICULATED {
        let a = build_object(category, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7), 1.0);
        let b = build_object(category, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7), 1.0);
        assert_eq!(a.object, b.object);
    }
}
