//! Scene graph validation, the published edge rule and the triplets.

mod common;

use common::*;
use proptest::prelude::*;
use sgreg_core::graph::{
    ClassNames, Edges, GraphError, LabelClasses, Node, NodeError, SceneGraph, Triplets,
};
use sgreg_core::{Matrix3, Point3, Vector3};

const VOCAB: [&str; 6] = ["floor", "wall", "ceiling", "chair", "floor lamp", "Carpet"];

fn classes() -> LabelClasses {
    LabelClasses::from_vocabulary(&VOCAB, &ClassNames::DEFAULT)
}

fn node(id: u16, label: u16, c: [f32; 3], e: [f32; 3]) -> Node {
    Node::new(id, label, Point3::from(c), Vector3::from(e))
}

#[test]
fn classes_use_exact_names() {
    let c = classes();
    assert_eq!(c.floor.as_slice(), &[0, 5], "'floor lamp' must not be a floor; case is ignored");
    assert_eq!(c.wall.as_slice(), &[1]);
    assert_eq!(c.ceiling.as_slice(), &[2]);
}

#[test]
fn invalid_nodes_are_typed_errors() {
    let good = node(1, 3, [0.0; 3], [1.0; 3]);
    let cases = [
        (Node { center: Point3::new(f32::NAN, 0.0, 0.0), ..good }, NodeError::NonFiniteCenter),
        (
            Node { extent: Vector3::new(1.0, f32::INFINITY, 0.0), ..good },
            NodeError::NonFiniteExtent,
        ),
        (Node { extent: Vector3::new(1.0, -0.1, 0.0), ..good }, NodeError::NegativeExtent),
        (
            Node { covariance: Some(Matrix3::from_element(f32::NAN)), ..good },
            NodeError::NonFiniteCovariance,
        ),
        (
            Node {
                covariance: Some(Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)),
                ..good
            },
            NodeError::InvalidCovariance,
        ),
        (
            Node {
                covariance: Some(Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0))),
                ..good
            },
            NodeError::InvalidCovariance,
        ),
    ];
    for (bad, reason) in cases {
        let result = SceneGraph::<4>::from_nodes(&[good, Node { id: 2, ..bad }]);
        assert_eq!(result, Err(GraphError::InvalidNode { index: 1, reason }));
    }
    assert_eq!(SceneGraph::<4>::from_nodes(&[good, good]), Err(GraphError::DuplicateId { id: 1 }));
    let three: Vec<_> = (0..3).map(|i| Node { id: i, ..good }).collect();
    assert_eq!(
        SceneGraph::<2>::from_nodes(&three),
        Err(GraphError::CapacityExceeded { capacity: 2 })
    );
    assert!(SceneGraph::<3>::from_nodes(&three).is_ok());
}

#[test]
fn edges_follow_the_published_rule() {
    let nodes = [
        node(10, 0, [0.0, 0.0, 0.0], [10.0, 10.0, 0.1]), // 0 floor
        node(11, 5, [9.0, 9.0, 0.0], [1.0, 1.0, 0.1]),   // 1 carpet (a floor)
        node(12, 3, [1.0, 1.0, 0.5], [0.6, 0.6, 0.8]),   // 2 chair, r ≈ 0.58
        node(13, 3, [1.9, 1.0, 0.5], [0.6, 0.6, 0.8]),   // 3 chair, 0.9 m away: < 2·0.58
        node(14, 3, [3.1, 1.0, 0.5], [0.6, 0.6, 0.8]),   // 4 chair, 1.2 m from 3: no edge
        node(15, 1, [1.0, 1.15, 1.0], [8.0, 0.1, 2.8]), // 5 wall: r = 0.1, reached via the chairs' radii
        node(16, 2, [1.0, 1.0, 2.8], [10.0, 10.0, 0.1]), // 6 ceiling: no edges
        node(17, 4, [8.5, 8.5, 0.5], [0.4, 0.4, 1.6]), // 7 floor lamp: an object, nearest floor is 1
    ];
    let graph: SceneGraph<8> = graph(&nodes);
    let edges = Edges::<32>::build(&graph, &classes()).unwrap();
    let pairs: Vec<_> = edges.as_slice().iter().map(|e| (e.a, e.b)).collect();
    assert_eq!(
        pairs,
        vec![(0, 2), (0, 3), (0, 4), (0, 5), (1, 7), (2, 3), (2, 5), (3, 5)],
        "wall 5, 1.04 m from chair 3, connects through the chair's radius, not its own"
    );
    assert_eq!(edges.degree(6), 0);
    let e = edges.as_slice()[5];
    assert!((e.length - 0.9).abs() < 1e-6);
    assert_eq!(
        Edges::<4>::build(&graph, &classes()),
        Err(sgreg_core::graph::EdgeError::CapacityExceeded { capacity: 4 })
    );
}

#[test]
fn triplets_keep_the_k_shortest_pairs_anticlockwise() {
    // A star: anchor 0 at the origin, 8 neighbours on a circle at growing radii.
    let mut nodes = vec![node(0, 3, [0.0; 3], [6.0, 6.0, 1.0])];
    for i in 0..8u16 {
        let a = f32::from(i) * 0.7;
        let r = 1.0 + f32::from(i) * 0.1;
        nodes.push(node(i + 1, 3, [r * libm::cosf(a), r * libm::sinf(a), 0.0], [0.1; 3]));
    }
    let graph: SceneGraph<16> = graph(&nodes);
    let edges = Edges::<64>::build(&graph, &classes()).unwrap();
    let triplets = Triplets::<16, 5>::build(&graph, &edges);
    let anchor = triplets.of(0);
    assert_eq!(anchor.len(), 5, "28 candidate pairs, K = 5 kept");
    let shape = |t: &sgreg_core::graph::Triplet| t.geometry(&graph, 0).expect("nodes of graph");
    let costs: Vec<f32> = anchor.iter().map(|t| shape(t).d_ij + shape(t).d_ik).collect();
    assert!(costs.windows(2).all(|w| w[0] <= w[1]));
    assert!((costs[0] - 2.1).abs() < 1e-5, "nodes 1 and 2 are the closest pair");
    for t in anchor {
        let (o, j, k) =
            (nodes[0].center, nodes[usize::from(t.j)].center, nodes[usize::from(t.k)].center);
        let cross = (j - o).x * (k - o).y - (j - o).y * (k - o).x;
        assert!(cross >= 0.0, "pair must turn anti-clockwise from j to k");
    }
    // Leaves have one neighbour: no triplet, so the encoder gives them a zero message.
    assert!(triplets.of(3).is_empty());
    assert!(triplets.of(99).is_empty());
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn triplet_geometry_is_invariant_to_yaw_and_translation(nodes in room_graph(30), t in any_four_dof()) {
        let a: SceneGraph<32> = graph(&nodes);
        let b: SceneGraph<32> = graph(&moved(&nodes, &t));
        let (ea, eb) = (Edges::<512>::build(&a, &classes()).unwrap(), Edges::<512>::build(&b, &classes()).unwrap());
        let pa: Vec<_> = ea.as_slice().iter().map(|e| (e.a, e.b)).collect();
        let pb: Vec<_> = eb.as_slice().iter().map(|e| (e.a, e.b)).collect();
        // Distances change by float rounding only; an edge exactly at the threshold could flip.
        prop_assume!(pa == pb);
        let (ta, tb) = (Triplets::<32>::build(&a, &ea), Triplets::<32>::build(&b, &eb));
        for i in 0..a.len() {
            let (x, y) = (ta.of(i), tb.of(i));
            prop_assert_eq!(x.len(), y.len());
            for (p, q) in x.iter().zip(y) {
                prop_assert_eq!((p.j, p.k), (q.j, q.k));
                let (p, q) = (p.geometry(&a, i).unwrap(), q.geometry(&b, i).unwrap());
                prop_assert!((p.d_ij - q.d_ij).abs() < 1e-4);
                prop_assert!((p.d_ik - q.d_ik).abs() < 1e-4);
                prop_assert!((p.cos_xy - q.cos_xy).abs() < 1e-3);
            }
        }
    }
}
