//! Coarse registration of the sample office, end to end inside the core.

mod common;

use common::*;
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses, SceneGraph};
use sgreg_core::sample::{
    OFFICE_LABELS, SOURCE_ID_OFFSET, office_reference, office_source, office_t_ref_src,
};

fn run() -> (sgreg_core::coarse::CoarseResult<192>, CoarseWorkspace<64, 192>) {
    let classes = LabelClasses::from_vocabulary(&OFFICE_LABELS, &ClassNames::DEFAULT);
    let (src, reference): (SceneGraph<64>, SceneGraph<64>) =
        (office_source().unwrap(), office_reference().unwrap());
    let mut workspace = Box::new(CoarseWorkspace::<64, 192>::new());
    let result = workspace.register(&src, &reference, &classes, &CoarseConfig::default()).unwrap();
    (result, *workspace)
}

#[test]
fn the_sample_office_registers() {
    let (result, workspace) = run();
    let truth = office_t_ref_src();
    assert!(rotation_error_deg(&result.pose.transform, &truth) < 2.0);
    assert!(translation_error_m(&result.pose.transform, &truth) < 0.1);
    let [src, reference] = workspace.graphs();
    let correct = result
        .matches
        .iter()
        .zip(&result.inliers)
        .filter(|(m, inlier)| {
            let a = src.nodes()[usize::from(m.src)].id;
            let b = reference.nodes()[usize::from(m.reference)].id;
            **inlier && a == b + SOURCE_ID_OFFSET
        })
        .count();
    assert!(correct >= 8, "only {correct} correct inlier matches");
    assert!(src.nodes().iter().all(|n| n.label != 2), "ceilings are dropped before matching");
}

#[test]
fn registration_is_bit_for_bit_repeatable() {
    let (a, _) = run();
    let (b, _) = run();
    assert_eq!(a, b);
}

#[test]
fn center_bounds_grow_with_the_footprint_disagreement_and_ignore_a_yaw_swap() {
    use sgreg_core::coarse::{CenterBounds, LOOSEST_BOUND_M};
    let rule = CenterBounds::default();
    // Same box, or the same box with length and width swapped: the base bound.
    assert_eq!(rule.bound([0.8, 0.5], [0.8, 0.5]), rule.base_m);
    assert_eq!(rule.bound([0.8, 0.5], [0.5, 0.8]), rule.base_m);
    // A table cut by one map's edge: 1.8 m long in one map, 1.2 m in the other.
    let cut = rule.bound([1.8, 1.0], [1.2, 1.0]);
    assert!((cut - (rule.base_m + rule.per_extent_gap * 0.6)).abs() < 1e-5, "{cut}");
    // Sides are sorted before they are compared: 0.88 × 1.0 is 1.0 × 0.88.
    let sorted = rule.bound([1.8, 1.0], [0.88, 1.0]);
    let gap = (0.8f32 * 0.8 + 0.12 * 0.12).sqrt();
    assert!((sorted - (rule.base_m + rule.per_extent_gap * gap)).abs() < 1e-5, "{sorted}");
    // Compared at the message's 4 cm: 0.81 m and 0.80 m are the same side.
    assert_eq!(rule.bound([0.81, 0.5], [0.80, 0.5]), rule.base_m);
    assert_eq!(rule.bound([f32::NAN, 1.0], [1.0, 1.0]), LOOSEST_BOUND_M);
    // Sides beyond 10.2 m saturate, as on the wire.
    let huge = rule.bound([1e30, 1.0], [1.0, 1.0]);
    assert!((huge - (rule.base_m + rule.per_extent_gap * 9.2)).abs() < 1e-4, "{huge}");
}

#[test]
fn without_center_bounds_the_published_single_bound_is_used() {
    let classes = LabelClasses::from_vocabulary(&OFFICE_LABELS, &ClassNames::DEFAULT);
    let (src, reference): (SceneGraph<64>, SceneGraph<64>) =
        (office_source().unwrap(), office_reference().unwrap());
    let mut workspace = Box::new(CoarseWorkspace::<64, 192>::new());
    let published = CoarseConfig { center_bounds: None, ..CoarseConfig::default() };
    let result = workspace.register(&src, &reference, &classes, &published).unwrap();
    let truth = office_t_ref_src();
    assert!(rotation_error_deg(&result.pose.transform, &truth) < 2.0);
    assert!(translation_error_m(&result.pose.transform, &truth) < 0.2);
}
