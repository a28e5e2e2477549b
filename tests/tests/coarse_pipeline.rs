//! The coarse pipeline across crates: the host's demo and the core at another capacity compute
//! the same registration with the shipped weights, bit for bit.

use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses, SceneGraph};
use sgreg_core::sample::{office_reference, office_source, relabel};

fn core_estimate<const N: usize, const M: usize>() -> sgreg_core::pose::Transform {
    let model = sgreg_weights::shipped().unwrap();
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let src: SceneGraph<N> = relabel(&office_source().unwrap(), &model.names).unwrap();
    let reference: SceneGraph<N> = relabel(&office_reference().unwrap(), &model.names).unwrap();
    let mut workspace = Box::new(CoarseWorkspace::<N, M>::new());
    let config = CoarseConfig::default();
    workspace.register_learned(&src, &reference, &classes, &model, &config).unwrap().pose.transform
}

#[test]
fn capacity_does_not_change_the_answer() {
    let small = core_estimate::<32, 96>();
    let large = core_estimate::<128, 384>();
    assert_eq!(small, large);
}

#[test]
fn the_host_demo_reports_what_the_core_computes() {
    let report = sgreg_host::demo::run().unwrap();
    assert_eq!(report.estimate, core_estimate::<32, 96>());
    assert!(report.success(), "RRE {} RTE {}", report.rre_deg, report.rte_m);
    let json = report.to_json();
    assert_eq!(json["success"], true);
    assert_eq!(json["matches"].as_array().unwrap().len(), report.matches.len());
}
