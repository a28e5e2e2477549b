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
