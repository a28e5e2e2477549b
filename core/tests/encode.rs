//! The int8 encoder: its fixed-point primitives against exact arithmetic, its sinusoid against
//! libm, its invariance to the map frame, determinism, and typed errors on bad input.

mod common;

use common::config;
use proptest::prelude::*;
use sgreg_core::encode::quant::{multiply_by_quantized_multiplier, rounding_divide_by_pot};
use sgreg_core::encode::sinusoid::{cos, sin};
use sgreg_core::encode::{
    EncodeError, EncoderScratch, Feature, NEIGHBOUR_CACHE, encode, feature_scores,
};
use sgreg_core::graph::{ClassNames, Edges, LabelClasses, Node, SceneGraph, Triplets};
use sgreg_core::matching::{NodeMatchConfig, ScoreMatrix, match_nodes};
use sgreg_core::{Point3, Vector3};

fn model() -> sgreg_weights::Model<'static> {
    sgreg_weights::shipped().expect("shipped weights")
}

fn classes(model: &sgreg_weights::Model<'_>) -> LabelClasses {
    LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT)
}

/// A room of 24 objects with table labels, moved by `yaw` and `shift`.
fn room(yaw: f32, shift: [f32; 3]) -> SceneGraph<32> {
    let m = model();
    let labels = ["floor", "wall", "chair", "table", "cabinet", "door", "window", "bed", "sofa"];
    let (s, c) = (yaw.sin(), yaw.cos());
    let mut graph = SceneGraph::new();
    for i in 0..24u16 {
        let f = f32::from(i);
        let p = [(f * 1.37) % 6.0, (f * 2.11) % 5.0, (f * 0.29) % 1.5];
        let p = [c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1], p[2] + shift[2]];
        let label = m.names.id_of(labels[usize::from(i) % labels.len()]).expect("label in table");
        let extent =
            Vector3::new(0.4 + (f * 0.17) % 1.2, 0.3 + (f * 0.07) % 0.6, 0.5 + (f * 0.13) % 1.0);
        graph.push(Node::new(100 + i, label, Point3::from(p), extent)).expect("capacity");
    }
    graph
}

fn features_of(graph: &SceneGraph<32>) -> Result<heapless::Vec<Feature, 32>, EncodeError> {
    let m = model();
    let edges: Edges = Edges::build(graph, &classes(&m)).expect("edges");
    let triplets = Triplets::<32>::build(graph, &edges);
    let mut scratch = Box::new(EncoderScratch::<32, 20>::new());
    encode(graph, &triplets, &m, &mut scratch)
}

fn cosine(a: &Feature, b: &Feature) -> f64 {
    let dot: f64 = a.values.iter().zip(&b.values).map(|(&x, &y)| f64::from(x) * f64::from(y)).sum();
    let norm = |f: &Feature| f.values.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt();
    dot / (norm(a) * norm(b)).max(1e-12)
}

#[test]
fn features_do_not_depend_on_the_map_frame() {
    let a = features_of(&room(0.0, [0.0; 3])).expect("encodes");
    let b = features_of(&room(2.1, [7.5, -3.0, 0.4])).expect("encodes");
    assert_eq!(a.len(), 24);
    // Not bit-identical: the moved coordinates round differently, which can reorder near-tied
    // triplets and move an i16 geometric input by one unit.
    let cosines: Vec<f64> = a.iter().zip(&b).map(|(fa, fb)| cosine(fa, fb)).collect();
    let mean = cosines.iter().sum::<f64>() / cosines.len() as f64;
    assert!(cosines.iter().all(|&c| c > 0.98) && mean > 0.998, "cosines {cosines:?}");
    // And a moved copy matches itself node for node.
    let mut scores = ScoreMatrix::<32, 32>::new();
    feature_scores(&a, &b, &mut scores).expect("scores");
    let matches: heapless::Vec<_, 96> =
        match_nodes(&mut scores, &NodeMatchConfig { k: 1, threshold: 0.0 }).expect("matches");
    let right = matches.iter().filter(|m| m.src == m.reference).count();
    assert!(right * 10 >= matches.len() * 9, "{right} of {} matches right", matches.len());
}

#[test]
fn encoding_is_deterministic() {
    let graph = room(0.7, [1.0, 2.0, 0.0]);
    assert_eq!(features_of(&graph), features_of(&graph));
}

/// The neighbour terms are cached in fewer entries than this graph has node-side pairs (48), so
/// they are evicted and recomputed; how often must never change a bit of the features. Nor
/// must a cache with an entry for every pair (the host's), which indexes instead of searching.
#[test]
fn the_neighbour_cache_never_changes_the_features() {
    let m = model();
    let graph = room(0.3, [0.5, -1.0, 0.0]);
    let edges: Edges = Edges::build(&graph, &classes(&m)).expect("edges");
    let triplets = Triplets::<32>::build(&graph, &edges);
    let mut scratch = Box::new(EncoderScratch::<32, 20>::new());
    let full = encode(&graph, &triplets, &m, &mut scratch).expect("encodes");
    assert!(graph.len() * 2 > NEIGHBOUR_CACHE);
    for entries in [1, 2, 3, 5] {
        scratch.limit_neighbour_cache(entries);
        let limited = encode(&graph, &triplets, &m, &mut scratch).expect("encodes");
        assert_eq!(limited, full, "{entries} cache entries");
    }
    let mut roomy = Box::new(EncoderScratch::<32, 20, 64>::new());
    assert_eq!(encode(&graph, &triplets, &m, &mut roomy).expect("encodes"), full);
}

#[test]
fn unknown_labels_and_foreign_triplets_are_typed_errors() {
    let m = model();
    let mut graph = room(0.0, [0.0; 3]);
    let bad = Node::new(999, u16::MAX, Point3::new(1.0, 1.0, 0.5), Vector3::new(0.5, 0.5, 0.5));
    graph.push(bad).expect("capacity");
    assert_eq!(features_of(&graph), Err(EncodeError::UnknownLabel { node: 999, label: u16::MAX }));

    let other = room(0.0, [0.0; 3]);
    let edges: Edges = Edges::build(&other, &classes(&m)).expect("edges");
    let triplets = Triplets::<32>::build(&other, &edges);
    let mut small = SceneGraph::<32>::new();
    small.push(other.nodes()[0]).expect("capacity");
    let mut scratch = Box::new(EncoderScratch::<32, 20>::new());
    assert_eq!(encode(&small, &triplets, &m, &mut scratch), Err(EncodeError::TripletsMismatch));
}

#[test]
fn sinusoid_matches_libm() {
    let mut worst = 0.0f32;
    for i in -20_000..=20_000 {
        let x = i as f32 * 0.05;
        worst = worst.max((sin(x) - libm::sinf(x)).abs()).max((cos(x) - libm::cosf(x)).abs());
    }
    assert!(worst < 2e-6, "worst error {worst}");
}

proptest! {
    #![proptest_config(config(512))]

    /// Requantization equals round(x · m · 2^shift / 2³¹) within one unit.
    #[test]
    fn requantization_is_exact_to_one_unit(
        x in -1_000_000i32..1_000_000,
        m in (1i32 << 30)..i32::MAX,
        shift in -20i8..4,
    ) {
        let exact = f64::from(x) * f64::from(m) * 2f64.powi(i32::from(shift)) / 2f64.powi(31);
        let got = multiply_by_quantized_multiplier(x, m, shift);
        prop_assert!((f64::from(got) - exact).abs() <= 1.0, "{got} vs {exact}");
    }

    #[test]
    fn rounding_shift_rounds_to_nearest(x in any::<i32>(), e in 0u32..31) {
        let exact = f64::from(x) / 2f64.powi(e as i32);
        prop_assert!((f64::from(rounding_divide_by_pot(x, e)) - exact).abs() <= 0.5);
    }

    /// Arbitrary nodes (NaN, ∞, huge values, any label id) give features or a typed error.
    #[test]
    fn arbitrary_graphs_never_panic(
        raw in prop::collection::vec((any::<u16>(), [any::<u32>(); 6]), 0..30)
    ) {
        let mut graph = SceneGraph::<32>::new();
        for (label, bits) in raw {
            let v = bits.map(f32::from_bits);
            let node = Node::new(label, label % 1200, Point3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
            let _ = graph.push(node);
        }
        let m = model();
        if let Ok(edges) = Edges::<512>::build(&graph, &classes(&m)) {
            let triplets = Triplets::<32>::build(&graph, &edges);
            let mut scratch = Box::new(EncoderScratch::<32, 20>::new());
            if let Ok(features) = encode(&graph, &triplets, &m, &mut scratch) {
                let mut scores = ScoreMatrix::<32, 32>::new();
                if feature_scores(&features, &features, &mut scores).is_ok() {
                    let _ = match_nodes::<32, 32, 96>(&mut scores, &NodeMatchConfig::default());
                }
            }
        }
    }
}
