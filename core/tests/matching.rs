//! Dual softmax, mutual top-k, Sinkhorn and node matching.

mod common;

use common::*;
use proptest::prelude::*;
use sgreg_core::graph::{ClassNames, Edges, LabelClasses, Node, SceneGraph, Triplets};
use sgreg_core::matching::{
    DescriptorScoreConfig, Descriptors, Match, MatrixError, NodeMatchConfig, ScoreMatrix,
    SinkhornConfig, TopKError, dual_softmax, log_sinkhorn, match_nodes, mutual_top_k,
    sinkhorn_assignment,
};

fn matrix<const R: usize, const C: usize>(rows: &[&[f32]]) -> ScoreMatrix<R, C> {
    let mut m = ScoreMatrix::zeros(rows.len(), rows[0].len()).unwrap();
    m.fill_with(|r, c| rows[r][c]);
    m
}

#[test]
fn dual_softmax_is_the_product_of_row_and_column_softmax() {
    let mut m: ScoreMatrix<4, 4> = matrix(&[&[1.0, 0.0, -1.0], &[0.5, 2.0, 0.0]]);
    let original = m.clone();
    dual_softmax(&mut m).unwrap();
    for r in 0..2 {
        for c in 0..3 {
            let s = original.get(r, c).unwrap();
            let row: f32 = original.row(r).iter().map(|v| v.exp()).sum();
            let col: f32 = (0..2).map(|i| original.get(i, c).unwrap().exp()).sum();
            let expected = s.exp() / row * s.exp() / col;
            assert!((m.get(r, c).unwrap() - expected).abs() < 1e-6);
        }
    }
}

#[test]
fn dual_softmax_is_stable_for_large_scores() {
    let mut m: ScoreMatrix<2, 2> = matrix(&[&[1000.0, -1000.0], &[-1000.0, 1000.0]]);
    dual_softmax(&mut m).unwrap();
    assert!((m.get(0, 0).unwrap() - 1.0).abs() < 1e-6 && m.get(0, 1).unwrap() == 0.0);
}

#[test]
fn mutual_top_k_keeps_only_mutual_pairs_above_threshold() {
    // Row 0 and row 1 both prefer column 0; column 0 prefers row 1.
    let m: ScoreMatrix<3, 3> = matrix(&[&[0.6, 0.3, 0.05], &[0.7, 0.1, 0.2], &[0.0, 0.0, 0.09]]);
    let top1: heapless::Vec<Match, 8> = mutual_top_k(&m, 1, 0.1).unwrap();
    let pairs: Vec<_> = top1.iter().map(|m| (m.src, m.reference)).collect();
    assert_eq!(pairs, vec![(1, 0)], "(2, 2) is mutual but below the threshold");
    let top2: heapless::Vec<Match, 8> = mutual_top_k(&m, 2, 0.1).unwrap();
    let pairs: Vec<_> = top2.iter().map(|m| (m.src, m.reference)).collect();
    assert_eq!(pairs, vec![(0, 0), (0, 1), (1, 0), (1, 2)]);
    assert_eq!(mutual_top_k::<3, 3, 8>(&m, 0, 0.1), Err(TopKError::InvalidK { k: 0 }));
    assert_eq!(
        mutual_top_k::<3, 3, 1>(&m, 2, 0.1),
        Err(TopKError::CapacityExceeded { capacity: 1 })
    );
    let mut nan = m.clone();
    nan.set(1, 1, f32::NAN);
    assert_eq!(
        mutual_top_k::<3, 3, 8>(&nan, 1, 0.1),
        Err(TopKError::Matrix(MatrixError::NonFinite { row: 1, col: 1 }))
    );
}

#[test]
fn sinkhorn_refuses_what_does_not_fit() {
    let mut full: ScoreMatrix<2, 2> = matrix(&[&[1.0, 0.0], &[0.0, 1.0]]);
    assert_eq!(
        log_sinkhorn(&mut full, &SinkhornConfig::default()),
        Err(MatrixError::TooLarge { rows: 3, cols: 3 })
    );
    let mut empty: ScoreMatrix<4, 4> = ScoreMatrix::new();
    assert_eq!(log_sinkhorn(&mut empty, &SinkhornConfig::default()), Err(MatrixError::Empty));
}

#[test]
fn sinkhorn_assignment_takes_the_log_domain_beyond_the_linear_span() {
    // Scores 40 apart: exp(S − max) would underflow towards e^−40; the log domain decides.
    let mut m: ScoreMatrix<4, 4> =
        matrix(&[&[-20.0, 20.0, -20.0], &[20.0, -20.0, -20.0], &[-20.0, -20.0, -20.0]]);
    let mut log = m.clone();
    sinkhorn_assignment(&mut m, &SinkhornConfig { dustbin_score: 0.0, iterations: 50 }).unwrap();
    log_sinkhorn(&mut log, &SinkhornConfig { dustbin_score: 0.0, iterations: 50 }).unwrap();
    for r in 0..3 {
        for c in 0..3 {
            assert_eq!(m.get(r, c).unwrap(), sgreg_core::math::exp(log.get(r, c).unwrap()));
        }
    }
    assert!(m.get(0, 1).unwrap() > 0.98 && m.get(1, 0).unwrap() > 0.98, "{m:?}");
}

#[test]
fn sinkhorn_finds_a_clear_assignment_and_sends_the_rest_to_the_dustbin() {
    // Rows 0 and 1 match columns 1 and 0; row 2 has no partner.
    let mut m: ScoreMatrix<4, 4> =
        matrix(&[&[-5.0, 5.0, -5.0], &[5.0, -5.0, -5.0], &[-5.0, -5.0, -5.0]]);
    sinkhorn_assignment(&mut m, &SinkhornConfig { dustbin_score: 0.0, iterations: 100 }).unwrap();
    let found: heapless::Vec<Match, 9> = mutual_top_k(&m, 3, 0.05).unwrap();
    let pairs: Vec<_> = found.iter().map(|m| (m.src, m.reference)).collect();
    assert_eq!(pairs, vec![(0, 1), (1, 0)]);
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn sinkhorn_rows_and_columns_sum_to_their_marginals(
        m in 1usize..40, n in 1usize..40, seed in any::<u32>(), dustbin in -2f32..2.0,
    ) {
        let mut scores: ScoreMatrix<41, 41> = ScoreMatrix::zeros(m, n).unwrap();
        scores.fill_with(|r, c| {
            let h = (r as u32).wrapping_mul(2654435761) ^ (c as u32).wrapping_mul(40503) ^ seed;
            (h % 1000) as f32 / 250.0 - 2.0
        });
        log_sinkhorn(&mut scores, &SinkhornConfig { dustbin_score: dustbin, iterations: 100 }).unwrap();
        prop_assert_eq!((scores.rows(), scores.cols()), (m + 1, n + 1));
        for r in 0..=m {
            let sum: f32 = scores.row(r).iter().map(|v| v.exp()).sum();
            let target = if r < m { 1.0 } else { n as f32 };
            prop_assert!((sum - target).abs() < 2e-3 * target, "row {} sums to {} not {}", r, sum, target);
        }
        for c in 0..=n {
            let sum: f32 = (0..=m).map(|r| scores.get(r, c).unwrap().exp()).sum();
            let target = if c < n { 1.0 } else { m as f32 };
            prop_assert!((sum - target).abs() < 2e-3 * target, "column {} sums to {} not {}", c, sum, target);
        }
    }

    /// The scaling on exp(S) (spans up to LINEAR_SPAN) and the log domain (wider spans, or
    /// forced here by a dustbin far outside the scores' range) agree to rounding.
    #[test]
    fn sinkhorn_assignment_agrees_with_the_log_domain(
        m in 1usize..40, n in 1usize..40, seed in any::<u32>(), scale in 0.5f32..5.0,
        iterations in 1usize..12,
    ) {
        let mut scores: ScoreMatrix<41, 41> = ScoreMatrix::zeros(m, n).unwrap();
        scores.fill_with(|r, c| {
            let h = (r as u32).wrapping_mul(2654435761) ^ (c as u32).wrapping_mul(40503) ^ seed;
            ((h % 1000) as f32 / 500.0 - 1.0) * scale
        });
        let config = SinkhornConfig { dustbin_score: 1.0, iterations };
        let mut linear = scores.clone();
        sinkhorn_assignment(&mut linear, &config).unwrap();
        let mut log = scores.clone();
        log_sinkhorn(&mut log, &config).unwrap();
        prop_assert_eq!((linear.rows(), linear.cols()), (m, n));
        for r in 0..m {
            for c in 0..n {
                let (a, b) = (linear.get(r, c).unwrap(), log.get(r, c).unwrap().exp());
                prop_assert!((a - b).abs() <= 1e-5 + 1e-4 * b, "({}, {}): {} vs {}", r, c, a, b);
            }
        }
    }

    #[test]
    fn matching_a_permuted_moved_copy_returns_the_permutation(
        nodes in room_graph(40),
        t in any_four_dof(),
        order in Just((0..41usize).collect::<Vec<_>>()).prop_shuffle(),
    ) {
        let classes = LabelClasses::from_vocabulary(&["floor"], &ClassNames::DEFAULT);
        let moved_nodes = moved(&nodes, &t);
        let permuted: Vec<Node> = order.iter().map(|&i| moved_nodes[i]).collect();
        let (a, b): (SceneGraph<48>, SceneGraph<48>) = (graph(&nodes), graph(&permuted));
        let describe = |g: &SceneGraph<48>| {
            let edges = Edges::<512>::build(g, &classes).unwrap();
            let triplets = Triplets::<48>::build(g, &edges);
            Descriptors::compute(g, &edges, &triplets)
        };
        let (da, db) = (describe(&a), describe(&b));
        // Nodes whose surroundings are identical cannot be told apart by any descriptor.
        let distinct = (0..da.len()).all(|i| (0..da.len()).all(|j| i == j || da.get(i) != da.get(j)));
        prop_assume!(distinct);
        let mut scores: ScoreMatrix<48, 48> = ScoreMatrix::new();
        da.scores_against(&db, &DescriptorScoreConfig::default(), &mut scores).unwrap();
        let config = NodeMatchConfig { k: 1, threshold: 0.1 };
        let matches: heapless::Vec<Match, 48> = match_nodes(&mut scores, &config).unwrap();
        prop_assert_eq!(matches.len(), 41);
        for m in &matches {
            prop_assert_eq!(order[usize::from(m.reference)], usize::from(m.src));
        }
    }
}
