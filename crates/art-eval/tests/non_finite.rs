//! No metric scores an invalid input better than a valid one: random
//! non-finite values fed into the metrics make their worst scores, or an
//! error that names what is wrong (issue "bad inputs never score well").

use art_core::example::example_object;
use art_eval::{chamfer_and_fscore, evaluate_objects, psnr, EvalOptions};
use proptest::prelude::*;
use std::path::Path;

fn non_finite() -> impl Strategy<Value = f64> {
    prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]
}

fn cheap() -> EvalOptions {
    EvalOptions { surface_points: 500, box_points: 500, box_poses: 2, ..Default::default() }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    /// PSNR with non-finite pixels is at most the PSNR with any valid values
    /// in their place.
    #[test]
    fn psnr_of_non_finite_pixels_is_never_better(
        reference in prop::collection::vec(0.0f32..=1.0, 12..48),
        valid in prop::collection::vec(0.0f32..=1.0, 48),
        bad_at in prop::collection::vec(0usize..48, 1..6),
        bad in non_finite(),
    ) {
        let n = reference.len();
        let good: Vec<f32> = valid[..n].to_vec();
        let mut broken = good.clone();
        for &i in &bad_at {
            broken[i % n] = bad as f32;
        }
        let p = psnr(&broken, &reference);
        prop_assert!(!p.is_nan());
        prop_assert!(p <= psnr(&good, &reference));
        prop_assert!(psnr(&reference, &broken) <= psnr(&reference, &good));
    }

    /// Chamfer and F-score with a non-finite point are the worst there are.
    #[test]
    fn surface_scores_of_non_finite_points_are_the_worst(
        pts in prop::collection::vec(prop::array::uniform3(-1.0f64..1.0), 2..40),
        at in 0usize..40,
        axis in 0usize..3,
        bad in non_finite(),
        in_pred in any::<bool>(),
    ) {
        let (mut pred, mut gt) = (pts.clone(), pts.clone());
        let target = if in_pred { &mut pred } else { &mut gt };
        let i = at % target.len();
        target[i][axis] = bad;
        let s = chamfer_and_fscore(&pred, &gt, 0.05).expect("scores");
        prop_assert_eq!(s.chamfer, f64::INFINITY);
        prop_assert_eq!(s.fscore, 0.0);
    }

    /// Every metric of `art eval` at once: a predicted object with a
    /// non-finite box, joint, value, vertex, texture coordinate or colour
    /// is an error that names it, never a score.
    #[test]
    fn a_prediction_with_a_non_finite_number_is_an_error(
        part in 0usize..3,
        field in 0usize..7,
        index in 0usize..1000,
        bad in non_finite(),
    ) {
        let gt = example_object();
        let mut pred = gt.clone();
        let p = &mut pred.parts[part];
        let what = match field {
            0 => { p.bbox.center.y = bad; "bbox" }
            1 => { p.bbox.size.x = bad; "bbox" }
            2 => { let n = p.values.len(); p.values[index % n] = bad; "values" }
            3 => match &mut p.joint {
                Some(j) => { j.pivot.z = bad; "joint" }
                None => { p.bbox.size.z = bad; "bbox" }
            },
            4 => {
                let m = p.mesh.as_mut().expect("mesh");
                let n = m.positions.len();
                m.positions[index % n][index % 3] = bad as f32;
                "vertex"
            }
            5 => {
                let m = p.mesh.as_mut().expect("mesh");
                let n = m.positions.len();
                let uvs = m.uvs.get_or_insert_with(|| vec![[0.5, 0.5]; n]);
                uvs[index % n][index % 2] = bad as f32;
                "texture coordinate"
            }
            _ => {
                let m = p.mesh.as_mut().expect("mesh");
                let n = m.positions.len();
                let colors = m.colors.get_or_insert_with(|| vec![[0.5; 3]; n]);
                colors[index % n][index % 3] = bad as f32;
                "colour"
            }
        };
        let e = evaluate_objects(&pred, &gt, None, &cheap(), Path::new("pred"))
            .expect_err("a non-finite prediction is refused");
        let text = e.to_string();
        prop_assert!(text.contains(&format!("parts[{part}]")) && text.contains(what), "{}", text);
    }
}

#[test]
fn the_example_scores_against_itself() {
    let gt = example_object();
    let m = evaluate_objects(&gt, &gt, None, &cheap(), Path::new("pred")).expect("scores");
    assert!(m.chamfer.expect("chamfer") < 1e-3);
}
