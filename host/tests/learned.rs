//! The learned encoder end to end on the host: training a small model, quantizing it, the
//! int8 model agreeing with the float one, label resolution, and registration with the
//! shipped weights.

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_host::labels::LabelVocabulary;
use sgreg_host::learned::{LearnedModel, Resolution};
use sgreg_host::metrics::{rmse, to_f64};
use sgreg_host::model::compare::compare;
use sgreg_host::model::dataset::{
    Augmentation, CROP_KEEP, GraphExample, PairExample, pair_example,
};
use sgreg_host::model::quantize::quantize;
use sgreg_host::model::train::{TrainConfig, train};
use sgreg_host::model::vocab::Vocabulary;
use sgreg_host::pipeline::{Workspace, register_learned};
use sgreg_host::synth::{SynthConfig, generate, labels};

/// The synthetic labels with seeded random 32-d "embeddings" (the quantizer and trainer do not
/// care where embeddings come from; the MiniLM test covers the real ones).
fn toy_vocabulary() -> (Vocabulary, LabelVocabulary) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut names: Vec<String> = labels().iter().map(|s| s.to_string()).collect();
    names.push("otherprop".into());
    let embeddings =
        names.iter().map(|_| (0..32).map(|_| rng.random_range(-1.0f32..1.0)).collect()).collect();
    let mut ids = LabelVocabulary::new();
    for n in &names {
        ids.id_or_insert(n).unwrap();
    }
    (Vocabulary { names, embeddings }, ids)
}

#[test]
fn a_trained_model_quantizes_to_int8_that_agrees_with_float() {
    let (vocabulary, ids) = toy_vocabulary();
    let pairs = generate(&SynthConfig { seed: 77, pairs: 12, ..Default::default() });
    let examples: Vec<_> = pairs
        .iter()
        .enumerate()
        .map(|(i, p)| pair_example(format!("p{i}"), &p.src, &p.reference, &p.t_ref_src, &ids))
        .collect::<anyhow::Result<_>>()
        .unwrap();
    let flat: Vec<f32> = vocabulary.embeddings.iter().flatten().copied().collect();
    let embeddings = Tensor::from_vec(flat, (vocabulary.names.len(), 32), &Device::Cpu).unwrap();
    let config = TrainConfig { steps: 60, batch: 4, eval_every: 30, ..Default::default() };
    let (encoder, curve) =
        train(&config, &[], &examples[..8], &examples[8..], &embeddings, |_, _| {}).unwrap();
    assert_eq!(curve.len(), 2);
    assert!(curve[1].train < curve[0].train * 1.05, "loss did not fall: {curve:?}");

    let calibration: Vec<_> = examples.iter().collect();
    let bytes = quantize(&encoder, &vocabulary, &embeddings, &calibration, &config).unwrap();
    let model = sgreg_weights::Model::parse(&bytes).unwrap();
    assert_eq!(model.labels.len(), vocabulary.names.len());
    let scenes: Vec<_> = pairs[8..].iter().map(|p| (p.src.clone(), p.reference.clone())).collect();
    let report = compare(&encoder, &embeddings, &model, &ids, &scenes).unwrap();
    assert!(report.nodes > 50);
    assert!(report.mean_cosine >= 0.99, "{report:?}");
    assert!(report.match_f1() >= 90.0, "{report:?}");
}

#[test]
fn a_crop_cuts_one_view_by_a_plane_and_keeps_its_floors_and_true_positives() {
    let (_, ids) = toy_vocabulary();
    let pairs = generate(&SynthConfig { seed: 91, pairs: 6, ..Default::default() });
    let still = Augmentation { drop: 0.0, center_sigma_m: 0.0, extent_jitter: 0.0, crop: 0.0 };
    let cut = Augmentation { crop: 1.0, ..still };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (i, p) in pairs.iter().enumerate() {
        let example =
            pair_example(format!("p{i}"), &p.src, &p.reference, &p.t_ref_src, &ids).unwrap();
        let views = |e: &PairExample| [e.src.clone(), e.reference.clone()];
        // Without a crop or drops every node stays, with its label and extent (the centers'
        // jitter keeps a spread of 1e-6 m).
        let same = example.augmented(&still, &mut rng).unwrap();
        for (a, b) in views(&same).iter().zip(views(&example).iter()) {
            assert_eq!(
                (&a.ids, &a.labels, &a.extents),
                (&b.ids, &b.labels, &b.extents),
                "pair {i}"
            );
        }
        assert_eq!(same.positives, example.positives);

        for bad in [-0.1, 1.5, f64::NAN] {
            assert!(example.augmented(&Augmentation { crop: bad, ..still }, &mut rng).is_err());
            assert!(example.augmented(&Augmentation { drop: bad, ..still }, &mut rng).is_err());
        }
        let cropped = example.augmented(&cut, &mut rng).unwrap();
        let (before, after) = (views(&example), views(&cropped));
        let shrunk: Vec<usize> =
            (0..2).filter(|&s| after[s].ids.len() < before[s].ids.len()).collect();
        assert_eq!(shrunk.len(), 1, "pair {i}: one view is cut");
        for side in 0..2 {
            let (b, a) = (&before[side], &after[side]);
            // The kept nodes are the view's own, unchanged and in order.
            let kept: Vec<usize> =
                a.ids.iter().map(|id| b.ids.iter().position(|x| x == id).unwrap()).collect();
            assert!(kept.windows(2).all(|w| w[0] < w[1]), "pair {i}: order kept");
            for (k, &j) in kept.iter().enumerate() {
                assert_eq!((a.labels[k], a.extents[k]), (b.labels[j], b.extents[j]));
            }
            if shrunk.contains(&side) {
                // The plane keeps 40–80 % of the view (up to one node more, as the plane
                // passes through a node), and every floor beyond it.
                let floors = |v: &GraphExample| {
                    v.labels.iter().filter(|l| example.classes.floor.contains(l)).count()
                };
                assert_eq!(floors(a), floors(b), "pair {i}: floors kept");
                let n = b.ids.len() as f64;
                let kept = a.ids.len() as f64;
                assert!(
                    kept >= CROP_KEEP.start() * n
                        && kept <= CROP_KEEP.end() * n + 1.0 + floors(b) as f64,
                    "pair {i}: kept {kept} of {n} nodes"
                );
            }
        }
        // The dropped nodes (floors aside) all lie beyond one vertical plane from the kept
        // ones: some horizontal direction (tried every 0.01°) orders every kept node before
        // every dropped one.
        let side = shrunk[0];
        let kept_ids = &after[side].ids;
        let floor = |label: u16| example.classes.floor.contains(&label);
        let (mut kept, mut dropped) = (Vec::new(), Vec::new());
        for n in example.graphs[side].nodes().iter().filter(|n| !floor(n.label)) {
            let xy = (n.center.x as f64, n.center.y as f64);
            if kept_ids.contains(&n.id) { kept.push(xy) } else { dropped.push(xy) }
        }
        assert!(!dropped.is_empty(), "pair {i}");
        let separates = |step: usize| {
            let angle = step as f64 * std::f64::consts::TAU / 36_000.0;
            let along = |&(x, y): &(f64, f64)| x * angle.cos() + y * angle.sin();
            let last_kept = kept.iter().map(along).fold(f64::NEG_INFINITY, f64::max);
            dropped.iter().map(along).all(|d| d > last_kept - 1e-9)
        };
        assert!((0..36_000).any(separates), "pair {i}: no plane parts the kept from the dropped");
        // Every positive left is one of the pair's, between the same nodes.
        let id_pair =
            |e: &PairExample, (s, r, _): (usize, usize, f32)| (e.src.ids[s], e.reference.ids[r]);
        let true_pairs: Vec<_> = example.positives.iter().map(|&q| id_pair(&example, q)).collect();
        for &q in &cropped.positives {
            assert!(true_pairs.contains(&id_pair(&cropped, q)), "pair {i}");
        }
    }
}

/// The default augmentation (no crop) draws exactly the random numbers it drew when the
/// shipped weights were trained: any change to its draws changes what `sgreg train` writes, and
/// the shipped weights would no longer be reproduced.
#[test]
fn the_default_augmentation_draws_what_the_shipped_weights_were_trained_with() {
    let (_, ids) = toy_vocabulary();
    let p = &generate(&SynthConfig { seed: 91, pairs: 1, ..Default::default() })[0];
    let example = pair_example("p".into(), &p.src, &p.reference, &p.t_ref_src, &ids).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    example.augmented(&Augmentation::default(), &mut rng).unwrap();
    assert_eq!(rng.random::<u64>(), GOLDEN_NEXT_DRAW);
}
const GOLDEN_NEXT_DRAW: u64 = 14_360_425_940_179_841_068;

#[test]
fn scene_labels_resolve_to_the_table_by_documented_rules() {
    let learned = LearnedModel::shipped().unwrap();
    let chair = learned.vocabulary.id("chair").unwrap();
    assert_eq!(learned.resolve("Chair"), (chair, Resolution::Exact));
    assert_eq!(learned.resolve("wobbly_blorf chair"), (chair, Resolution::Related));
    let table = learned.vocabulary.id("table").unwrap();
    assert_eq!(learned.resolve("blorf tables"), (table, Resolution::Related));
    let other = learned.vocabulary.id("otherprop").unwrap();
    assert_eq!(learned.resolve("qwxzv"), (other, Resolution::Fallback));
}

#[test]
fn the_shipped_encoder_registers_unseen_synthetic_pairs() {
    // Seeds the trainer never used (it draws synthetic pairs from seed + 1000).
    let learned = LearnedModel::shipped().unwrap();
    let pairs = generate(&SynthConfig { seed: 4242, pairs: 20, ..Default::default() });
    let mut workspace = Box::new(Workspace::new());
    let (mut successes, mut false_accepts) = (0, 0);
    for p in &pairs {
        let r = register_learned(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        if let Ok(pose) = &r.pose {
            let estimate = to_f64(&pose.transform);
            // The bench's success: RMSE of the source points under the estimate < 0.2 m.
            let success = rmse(&p.src.points, &estimate, &p.t_ref_src) < 0.2;
            successes += usize::from(success);
            false_accepts += usize::from(r.accepted() && !success);
        }
    }
    // 16 of these 20 register (82.5 % of the first 40); one 0.5 m bound for every match
    // registered 67.5 % of those 40.
    assert!(successes >= 15, "{successes} of 20 synthetic pairs registered");
    assert_eq!(false_accepts, 0, "accepted registrations that are wrong");
}

#[test]
fn the_geometric_table_gives_the_features_of_the_exact_term() {
    use sgreg_core::encode::{EncoderScratch, encode};
    use sgreg_host::model::dataset::{K, graph_of};
    use sgreg_host::pipeline::NODES;

    let mut learned = LearnedModel::shipped().unwrap();
    let tabulated = sgreg_weights::shipped().unwrap();
    assert!(tabulated.geometry.is_some(), "the shipped weights carry the table");
    let mut exact = tabulated;
    exact.geometry = None;
    let pairs = generate(&SynthConfig { seed: 515, pairs: 4, ..Default::default() });
    let mut scratch = Box::new(EncoderScratch::<NODES, K>::new());
    let (mut nodes, mut worst, mut differ) = (0, 1.0f64, 0);
    for scene in pairs.iter().flat_map(|p| [&p.src, &p.reference]) {
        let (graph, triplets) = graph_of(scene, &mut learned.vocabulary, &learned.classes).unwrap();
        let a = encode(&graph, &triplets, &tabulated, &mut scratch).unwrap();
        let b = encode(&graph, &triplets, &exact, &mut scratch).unwrap();
        for (x, y) in a.iter().zip(&b) {
            let dot: f64 =
                x.values.iter().zip(&y.values).map(|(&p, &q)| f64::from(p) * f64::from(q)).sum();
            let norm = |v: &[i8; 128]| v.iter().map(|&p| f64::from(p).powi(2)).sum::<f64>().sqrt();
            worst = worst.min(dot / (norm(&x.values) * norm(&y.values)));
            differ += usize::from(x.values != y.values);
            nodes += 1;
        }
    }
    assert!(nodes > 50, "{nodes} nodes");
    // Interpolation moves the term by ≤ 5.5e-4 of its range: a few int8 steps at most.
    assert!(worst >= 0.999, "worst feature cosine {worst} over {nodes} nodes");
    // … but it does move it: the table is really used.
    assert!(differ > 0, "the table and the exact term gave identical features");
}

#[test]
fn the_shipped_geometric_table_is_what_the_quantizer_computes() {
    // `quantize` ends with `with_geometry_table`; recomputing the shipped file's table with it
    // must give the shipped bytes back, so `sgreg train` still reproduces the file.
    let recomputed =
        sgreg_host::model::geometry_table::with_geometry_table(sgreg_weights::SHIPPED).unwrap();
    assert!(recomputed == sgreg_weights::SHIPPED, "the shipped GTAB differs from a fresh one");
}
