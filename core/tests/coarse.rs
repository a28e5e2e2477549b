//! Coarse registration of the sample office, end to end inside the core.

mod common;

use common::*;
use sgreg_core::coarse::{CoarseConfig, CoarseResult, CoarseWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses, Node, SceneGraph};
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

/// The sample pair with box yaws: the reference boxes are axis-aligned (yaw 0), the source
/// ones turned by the inverse of the true yaw.
fn with_yaws() -> (SceneGraph<64>, SceneGraph<64>) {
    let truth = office_t_ref_src();
    let m = truth.rotation.matrix();
    let yaw = m[(1, 0)].atan2(m[(0, 0)]);
    let turn = |graph: SceneGraph<64>, yaw: f32| {
        let nodes: Vec<Node> = graph.nodes().iter().map(|n| n.with_yaw(yaw)).collect();
        SceneGraph::from_nodes(&nodes).unwrap()
    };
    (turn(office_source().unwrap(), -yaw), turn(office_reference().unwrap(), 0.0))
}

fn register(
    src: &SceneGraph<64>,
    reference: &SceneGraph<64>,
    config: &CoarseConfig,
) -> CoarseResult<192> {
    let classes = LabelClasses::from_vocabulary(&OFFICE_LABELS, &ClassNames::DEFAULT);
    let mut workspace = Box::new(CoarseWorkspace::<64, 192>::new());
    workspace.register(src, reference, &classes, config).unwrap()
}

#[test]
fn with_box_yaws_the_pose_comes_from_the_boxes_and_registers() {
    let (src, reference) = with_yaws();
    let boxes = register(&src, &reference, &CoarseConfig::default());
    let centers =
        register(&src, &reference, &CoarseConfig { box_pose: None, ..CoarseConfig::default() });
    assert_ne!(boxes.pose, centers.pose, "the box pose is not GNC's");
    assert_eq!(boxes.matches, centers.matches, "matching does not depend on the pose");
    let truth = office_t_ref_src();
    assert!(rotation_error_deg(&boxes.pose.transform, &truth) < 2.0);
    assert!(translation_error_m(&boxes.pose.transform, &truth) < 0.1);
    assert!(boxes.pose.inlier_count >= 8, "{} inliers", boxes.pose.inlier_count);
    assert_eq!(boxes, register(&src, &reference, &CoarseConfig::default()), "repeatable");
}

#[test]
fn without_box_yaws_the_box_pose_falls_back_to_gnc_on_centers() {
    let (src, reference): (SceneGraph<64>, SceneGraph<64>) =
        (office_source().unwrap(), office_reference().unwrap());
    let config = CoarseConfig { box_pose: None, ..CoarseConfig::default() };
    assert_eq!(
        register(&src, &reference, &CoarseConfig::default()),
        register(&src, &reference, &config)
    );
}
