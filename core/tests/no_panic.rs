//! Untrusted input never panics the core: arbitrary bytes as floats (NaN, ∞, subnormals,
//! huge values) through every entry point give a value or a typed error.

mod common;

use common::config;
use proptest::prelude::*;
use sgreg_core::graph::{ClassNames, Edges, LabelClasses, Node, SceneGraph, Triplets};
use sgreg_core::matching::{
    DescriptorScoreConfig, Descriptors, Match, NodeMatchConfig, ScoreMatrix, SinkhornConfig,
    match_nodes, mutual_top_k, sinkhorn_assignment,
};
use sgreg_core::pose::{
    BoxMatch, BoxPoseConfig, Correspondences, GncConfig, LabelledBox, Model, OrientedBox, gnc_tls,
    register_boxes, register_boxes_in_maps, solve_weighted,
};
use sgreg_core::{Matrix3, Point3, Vector3};

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![any::<u32>().prop_map(f32::from_bits), -20f32..20.0]
}

fn any_node() -> impl Strategy<Value = Node> {
    (
        any::<u16>(),
        0u16..4,
        [any_f32(), any_f32(), any_f32()],
        [any_f32(), any_f32(), any_f32()],
        any::<bool>(),
        any_f32(),
    )
        .prop_map(|(id, label, c, e, cov, s)| Node {
            id,
            label,
            center: Point3::from(c),
            extent: Vector3::from(e),
            covariance: cov.then(|| Matrix3::from_diagonal_element(s)),
            yaw: cov.then_some(s),
        })
}

fn any_box() -> impl Strategy<Value = OrientedBox> {
    ([any_f32(), any_f32(), any_f32()], [any_f32(), any_f32(), any_f32()], any_f32()).prop_map(
        |(c, e, yaw)| OrientedBox { center: Point3::from(c), extent: Vector3::from(e), yaw },
    )
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn box_pose_takes_any_boxes(pairs in prop::collection::vec((any_box(), any_box()), 0..24)) {
        let config = BoxPoseConfig::default();
        let matches: Vec<BoxMatch> =
            pairs.iter().filter_map(|(a, b)| BoxMatch::new(a, b, &config)).collect();
        if let Some(pose) = register_boxes(&matches, &config) {
            prop_assert!(pose.yaw.is_finite() && pose.translation.iter().all(|v| v.is_finite()));
            for m in &matches {
                let _ = m.residual2(&pose, &config);
            }
        }
    }

    #[test]
    fn box_pose_in_maps_takes_any_boxes_and_settings(
        pairs in prop::collection::vec((any_box(), any_box()), 0..24),
        src in prop::collection::vec((0u16..3, any_box()), 0..48),
        reference in prop::collection::vec((0u16..3, any_box()), 0..48),
        full_weight_bound_m in prop_oneof![any_f32(), Just(0.0), Just(f32::NAN), Just(f32::INFINITY)],
        switches in any::<(bool, bool)>(),
    ) {
        let (yaw_and_position, label_support) = switches;
        let config = BoxPoseConfig {
            full_weight_bound_m,
            yaw_and_position,
            label_support,
            ..BoxPoseConfig::default()
        };
        let matches: Vec<BoxMatch> =
            pairs.iter().filter_map(|(a, b)| BoxMatch::new(a, b, &config)).collect();
        let labelled = |boxes: &[(u16, OrientedBox)]| -> Vec<LabelledBox> {
            boxes.iter().map(|&(label, oriented)| LabelledBox { label, oriented }).collect()
        };
        let (src, reference) = (labelled(&src), labelled(&reference));
        let pose = register_boxes_in_maps(&matches, src.clone(), reference.clone(), &config);
        if let Some(pose) = pose {
            prop_assert!(pose.yaw.is_finite() && pose.translation.iter().all(|v| v.is_finite()));
            prop_assert!(pose.score.is_finite() && pose.score >= 0.0);
        }
        // The same bits again; without label support, the maps change nothing.
        prop_assert_eq!(register_boxes_in_maps(&matches, src.clone(), reference.clone(), &config), pose);
        let scored = BoxPoseConfig { label_support: false, ..config };
        prop_assert_eq!(
            register_boxes_in_maps(&matches, src, reference, &scored),
            register_boxes(&matches, &scored)
        );
    }

    #[test]
    fn graph_edges_triplets_descriptors(nodes in prop::collection::vec(any_node(), 0..40)) {
        let classes = LabelClasses::from_vocabulary(&["floor", "wall", "ceiling"], &ClassNames::DEFAULT);
        let mut graph = SceneGraph::<32>::new();
        for n in nodes {
            let _ = graph.push(n);
        }
        if let Ok(edges) = Edges::<128>::build(&graph, &classes) {
            let triplets = Triplets::<32>::build(&graph, &edges);
            let d = Descriptors::compute(&graph, &edges, &triplets);
            let mut scores = ScoreMatrix::<32, 32>::new();
            if d.scores_against(&d, &DescriptorScoreConfig::default(), &mut scores).is_ok() {
                let _ = match_nodes::<32, 32, 96>(&mut scores, &NodeMatchConfig::default());
            }
        }
    }

    #[test]
    fn edges_of_another_graph(n in 0usize..10) {
        // Triplets built from edges that name nodes the graph does not have.
        let big: Vec<Node> = (0..10).map(|i| Node::new(i, 3, Point3::new(f32::from(i) * 0.3, 0.0, 0.0), Vector3::new(1.0, 1.0, 1.0))).collect();
        let small = SceneGraph::<16>::from_nodes(&big[..n]).unwrap();
        let edges = Edges::<64>::build(&SceneGraph::<16>::from_nodes(&big).unwrap(), &LabelClasses::default()).unwrap();
        let triplets = Triplets::<16>::build(&small, &edges);
        let _ = Descriptors::compute(&small, &edges, &triplets);
    }

    #[test]
    fn matrices(values in prop::collection::vec(any_f32(), 1..100), cols in 1usize..10, dustbin in any_f32(), k in 0usize..20) {
        let rows = values.len().div_ceil(cols);
        let mut m = ScoreMatrix::<12, 12>::new();
        if m.resize(rows, cols).is_ok() {
            m.fill_with(|r, c| values.get(r * cols + c).copied().unwrap_or(0.0));
            let _ = mutual_top_k::<12, 12, 8>(&m, k, 0.1);
            let _ = sinkhorn_assignment(&mut m, &SinkhornConfig { dustbin_score: dustbin, iterations: 5 });
            let _: Result<heapless::Vec<Match, 64>, _> = mutual_top_k(&m, k, 0.05);
        }
    }

    #[test]
    fn pose(points in prop::collection::vec([any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32()], 0..30), bound in any_f32(), se3 in any::<bool>()) {
        let src: Vec<_> = points.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect();
        let reference: Vec<_> = points.iter().map(|p| Point3::new(p[3], p[4], p[5])).collect();
        let weights: Vec<_> = points.iter().map(|p| p[6]).collect();
        let model = if se3 { Model::Se3 } else { Model::FourDof };
        let pairs = Correspondences::new(&src, &reference);
        let _ = solve_weighted(model, &pairs, &weights);
        let (mut w, mut inl) = ([0.0; 30], [false; 30]);
        let _ = gnc_tls(&pairs, &GncConfig { noise_bound: bound, model, ..GncConfig::default() }, &mut w, &mut inl);
    }
}
