//! Late shape fusion in node matching (host/src/shape): the fused path agrees with the core's
//! own matching when the shape term is zero, is deterministic, and the shape feature moves with
//! a node's points; on real data (SGREG_DATA), it is computed for real nodes and finds a
//! node's counterpart in the other view.

use nalgebra::{Rotation3, Vector3};
use sgreg_host::dense::PointFeature;
use sgreg_host::learned::LearnedModel;
use sgreg_host::pipeline::{Registration, Workspace, register_learned, register_learned_with};
use sgreg_host::shape::fusion::{ShapeFusion, ShapeMode};
use sgreg_host::shape::{node_shape, scene_shapes};
use sgreg_host::synth::{SynthConfig, generate};

/// A match as `(src id, ref id, confidence bits, inlier)`.
type MatchBits = (u16, u16, u32, bool);

/// Matches and pose as bits, for exact comparison.
fn bits(r: &Registration) -> (Vec<MatchBits>, Option<Vec<u32>>) {
    let matches =
        r.matches.iter().map(|m| (m.src_id, m.ref_id, m.confidence.to_bits(), m.inlier)).collect();
    let pose = r.pose.as_ref().ok().map(|p| {
        let t = p.transform.to_homogeneous();
        t.iter().map(|v| v.to_bits()).collect()
    });
    (matches, pose)
}

#[test]
fn zero_weight_fusion_and_fusion_off_give_todays_matches_bit_for_bit() {
    let learned = LearnedModel::shipped().unwrap();
    let pairs = generate(&SynthConfig { seed: 4244, pairs: 4, ..Default::default() });
    let mut workspace = Box::new(Workspace::new());
    for p in &pairs {
        let today = register_learned(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        let off = register_learned_with(
            &p.src,
            &p.reference,
            &mut workspace,
            &learned,
            &ShapeFusion::OFF,
        )
        .unwrap();
        // The fused path (host scores + core dual softmax / top-k) with no shape term.
        let zero = ShapeMode::Spin.fusion(0.0);
        let fused =
            register_learned_with(&p.src, &p.reference, &mut workspace, &learned, &zero).unwrap();
        assert!(!today.matches.is_empty());
        assert_eq!(bits(&off), bits(&today));
        assert_eq!(bits(&fused), bits(&today));
    }
}

#[test]
fn fused_matching_is_deterministic_and_changes_the_scores() {
    let learned = LearnedModel::shipped().unwrap();
    let pairs = generate(&SynthConfig { seed: 4245, pairs: 3, ..Default::default() });
    let mut workspace = Box::new(Workspace::new());
    let fusion = ShapeMode::Spin.fusion(4.0);
    let mut changed = 0;
    for p in &pairs {
        let run = |w: &mut Workspace| {
            register_learned_with(&p.src, &p.reference, w, &learned, &fusion).unwrap()
        };
        let (a, b) = (run(&mut workspace), run(&mut workspace));
        assert_eq!(bits(&a), bits(&b));
        let off = register_learned(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        changed += usize::from(bits(&a).0 != bits(&off).0);
    }
    assert!(changed > 0, "a weight-4 shape term changed no match confidence");
}

#[test]
fn a_synthetic_nodes_shape_moves_with_its_points() {
    let p = &generate(&SynthConfig { seed: 4246, pairs: 1, ..Default::default() })[0];
    let motion = Rotation3::from_axis_angle(&Vector3::z_axis(), -1.3);
    let mut checked = 0;
    for node in &p.src.nodes {
        let points: Vec<_> = p.src.points_of(node.id).copied().collect();
        let moved: Vec<_> =
            points.iter().map(|q| motion * q + Vector3::new(-2.0, 7.5, 0.3)).collect();
        let (Some(a), Some(b)) = (
            node_shape(node.id, &points, PointFeature::Spin).unwrap(),
            node_shape(node.id, &moved, PointFeature::Spin).unwrap(),
        ) else {
            continue;
        };
        let cosine: f32 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!(cosine > 0.95, "node {} ({}): cosine {cosine}", node.id, node.label);
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} nodes had a shape feature");
}

#[test]
fn real_nodes_find_their_counterpart_by_shape() {
    let Some(data) = std::env::var_os("SGREG_DATA") else {
        eprintln!("SGREG_DATA is not set: real-data shape test did not run");
        return;
    };
    let set = std::path::Path::new(&data).join("scannet-pairs");
    let set = sgreg_host::io::PairSet::open(&set).unwrap();
    // A training-scene pair: the shape feature's weight was chosen on these scenes.
    let pair = set.pairs.iter().find(|p| p.src.starts_with("scene0000")).unwrap();
    let src = sgreg_host::io::read_scene(&pair.src_dir).unwrap();
    let reference = sgreg_host::io::read_scene(&pair.ref_dir).unwrap();
    let gt = pair.matches.clone().expect("scannet-pairs ships instance-level matches");
    let ids = |s: &sgreg_host::scene::Scene| s.nodes.iter().map(|n| n.id).collect::<Vec<_>>();
    let fs = scene_shapes(&src, ids(&src), PointFeature::Spin).unwrap();
    let fr = scene_shapes(&reference, ids(&reference), PointFeature::Spin).unwrap();
    let index = |s: &sgreg_host::scene::Scene, id| s.nodes.iter().position(|n| n.id == id);
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>();
    // For each true match, its partner is more alike in shape than the median other node.
    let (mut above, mut total) = (0, 0);
    for &(a, b) in &gt {
        let (Some(i), Some(j)) = (index(&src, a), index(&reference, b)) else { continue };
        let (Some(fa), Some(fb)) = (&fs[i], &fr[j]) else { continue };
        let mut others: Vec<f32> = fr
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != j)
            .filter_map(|(_, f)| f.as_ref().map(|f| dot(fa, f)))
            .collect();
        others.sort_by(f32::total_cmp);
        let median = others[others.len() / 2];
        above += usize::from(dot(fa, fb) > median);
        total += 1;
    }
    assert!(total >= 10, "{total} true matches with shape features");
    assert!(above * 10 >= total * 8, "{above} of {total} true partners above the median");
}
