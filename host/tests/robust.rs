//! The robust back-end: exact maximum clique against brute force, the hybrid solve on inlier,
//! outlier and decoy sets, and determinism across thread counts.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_core::pose::{Model, Transform};
use sgreg_host::robust::synthetic::corr_set;
use sgreg_host::robust::{
    BitGraph, HybridConfig, SolvePath, compatibility_graph, is_clique, max_clique, solve,
};

fn brute_force_clique_size(g: &BitGraph) -> usize {
    let n = g.len();
    let mut best = 0;
    for mask in 0u32..(1 << n) {
        let members: Vec<usize> = (0..n).filter(|&v| mask & (1 << v) != 0).collect();
        if members.len() > best && is_clique(g, &members) {
            best = members.len();
        }
    }
    best
}

/// Maximum clique size by Bron–Kerbosch with Tomita pivoting over plain adjacency lists: an
/// independent reference for graphs too large for brute force.
fn bron_kerbosch_clique_size(g: &BitGraph) -> usize {
    fn recurse(g: &BitGraph, size: usize, p: Vec<usize>, x: Vec<usize>, best: &mut usize) {
        if p.is_empty() {
            *best = (*best).max(size);
            return;
        }
        if size + p.len() <= *best {
            return;
        }
        let pivot = p
            .iter()
            .chain(&x)
            .copied()
            .max_by_key(|&u| p.iter().filter(|&&v| g.has_edge(u, v)).count())
            .expect("p is not empty");
        let (mut p, mut x) = (p, x);
        for v in p.clone().into_iter().filter(|&v| !g.has_edge(pivot, v)) {
            let next_p = p.iter().copied().filter(|&u| g.has_edge(u, v)).collect();
            let next_x = x.iter().copied().filter(|&u| g.has_edge(u, v)).collect();
            recurse(g, size + 1, next_p, next_x, best);
            p.retain(|&u| u != v);
            x.push(v);
        }
    }
    let mut best = 0;
    recurse(g, 0, (0..g.len()).collect(), Vec::new(), &mut best);
    best
}

fn random_graph(n: usize, density: f64, seed: u64) -> BitGraph {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = BitGraph::new(n);
    for a in 0..n {
        for b in a + 1..n {
            if rng.random_bool(density) {
                g.add_edge(a, b);
            }
        }
    }
    g
}

proptest! {
    #![proptest_config(Config { cases: 60, rng_seed: RngSeed::Fixed(7), failure_persistence: None, ..Config::default() })]

    /// Medium graphs, where the greedy bound is often short and the per-vertex search must
    /// find the rest; a planted clique on a random subset makes the bound sometimes right.
    #[test]
    fn the_clique_is_maximum_on_medium_graphs(n in 20usize..90, density in 0.1f64..0.9, planted in 0usize..20, seed in any::<u64>()) {
        let mut g = random_graph(n, density, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let members: Vec<usize> = (0..n).filter(|_| rng.random_bool(planted as f64 / n as f64)).collect();
        for (i, &a) in members.iter().enumerate() {
            for &b in &members[i + 1..] {
                g.add_edge(a, b);
            }
        }
        let found = max_clique(&g, &[], u64::MAX);
        prop_assert!(found.exact);
        prop_assert!(is_clique(&g, &found.vertices));
        prop_assert_eq!(found.vertices.len(), bron_kerbosch_clique_size(&g));
    }
}

proptest! {
    #![proptest_config(Config { cases: 300, rng_seed: RngSeed::Fixed(42), failure_persistence: None, ..Config::default() })]

    #[test]
    fn the_clique_is_maximum_on_small_graphs(n in 1usize..15, density in 0.05f64..0.95, seed in any::<u64>()) {
        let g = random_graph(n, density, seed);
        let found = max_clique(&g, &[], u64::MAX);
        prop_assert!(found.exact);
        prop_assert!(is_clique(&g, &found.vertices));
        prop_assert_eq!(found.vertices.len(), brute_force_clique_size(&g));
    }
}

/// Correspondences whose points crowd into a few small blobs, as FPFH matches crowd into
/// feature-rich regions: every pair inside a blob is compatible, so the graph holds many large
/// overlapping near-cliques, and spans several bitset words.
fn blob_graph(n: usize, blobs: usize, seed: u64) -> BitGraph {
    use nalgebra::Point3;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut point = |centre: [f32; 3], spread: f32| {
        Point3::new(
            centre[0] + rng.random_range(-spread..spread),
            centre[1] + rng.random_range(-spread..spread),
            centre[2] + rng.random_range(-spread..spread),
        )
    };
    let (mut src, mut reference) = (Vec::new(), Vec::new());
    for i in 0..n {
        let b = (i % blobs) as f32;
        src.push(point([b, 0.5 * b, 0.0], 0.25));
        reference.push(point([2.0 - b, b, 1.0], 0.25));
    }
    compatibility_graph(&src, &reference, 0.2, false)
}

proptest! {
    #![proptest_config(Config { cases: 12, rng_seed: RngSeed::Fixed(11), failure_persistence: None, ..Config::default() })]

    #[test]
    fn the_clique_is_maximum_on_blob_graphs(n in 130usize..230, blobs in 2usize..6, seed in any::<u64>()) {
        let g = blob_graph(n, blobs, seed);
        let found = max_clique(&g, &[], u64::MAX);
        prop_assert!(found.exact);
        prop_assert!(is_clique(&g, &found.vertices));
        prop_assert_eq!(found.vertices.len(), bron_kerbosch_clique_size(&g));
    }
}

#[test]
fn a_planted_clique_is_found_in_a_random_graph_and_a_wrong_hint_is_ignored() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 400;
    let mut g = BitGraph::new(n);
    for a in 0..n {
        for b in a + 1..n {
            if rng.random_bool(0.1) {
                g.add_edge(a, b);
            }
        }
    }
    let planted: Vec<usize> = (0..n).filter(|v| v % 13 == 0).collect(); // 31 vertices
    for (i, &a) in planted.iter().enumerate() {
        for &b in &planted[i + 1..] {
            g.add_edge(a, b);
        }
    }
    let not_a_clique: Vec<usize> = (0..40).collect();
    let found = max_clique(&g, &not_a_clique, u64::MAX);
    assert!(found.exact);
    assert_eq!(found.vertices, planted);
    // A correct hint is used as the lower bound.
    assert_eq!(max_clique(&g, &planted, u64::MAX).lower_bound, planted.len());
}

fn errors(a: &Transform, b: &Transform) -> (f64, f64) {
    let f: f64 = (a.rotation.matrix() - b.rotation.matrix())
        .iter()
        .map(|v| f64::from(*v).powi(2))
        .sum::<f64>()
        .sqrt();
    (
        (2.0 * (f / 8f64.sqrt()).min(1.0).asin()).to_degrees(),
        f64::from((a.translation.vector - b.translation.vector).norm()),
    )
}

fn config(se3: bool, parallel: bool) -> HybridConfig {
    HybridConfig {
        noise_bound: 0.06,
        model: if se3 { Model::Se3 } else { Model::FourDof },
        deltas: vec![0.06],
        parallel,
        ..HybridConfig::default()
    }
}

#[test]
fn hybrid_takes_gnc_with_many_inliers_and_the_clique_with_few() {
    for (ratio, expected) in [(0.9, SolvePath::Gnc), (0.05, SolvePath::Clique)] {
        for se3 in [false, true] {
            let (src, reference, t) = corr_set(11, 600, (600.0 * ratio) as usize, 0, se3);
            let r = solve(&src, &reference, &config(se3, false)).unwrap();
            let (rre, rte) = errors(&r.transform, &t);
            assert_eq!(r.path, expected);
            assert!(rre < 5.0 && rte < 0.2, "ratio {ratio} se3 {se3}: RRE {rre} RTE {rte}");
        }
    }
}

#[test]
fn repeated_structure_decoys_do_not_win() {
    for decoy_share in [0.6, 0.9] {
        for se3 in [false, true] {
            let inliers = 60;
            let (src, reference, t) =
                corr_set(5, 800, inliers, (inliers as f64 * decoy_share) as usize, se3);
            let r = solve(&src, &reference, &config(se3, false)).unwrap();
            let (rre, rte) = errors(&r.transform, &t);
            assert!(rre < 5.0 && rte < 0.2, "decoys {decoy_share} se3 {se3}: RRE {rre} RTE {rte}");
            assert_eq!(r.path, SolvePath::Clique);
            assert!(r.clique.iter().filter(|&&i| i < inliers).count() >= inliers - 2);
        }
    }
}

#[test]
fn the_answer_is_the_same_on_any_thread_count() {
    let (src, reference, _) = corr_set(9, 1500, 150, 60, false);
    let single = solve(&src, &reference, &config(false, false)).unwrap();
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let again = pool.install(|| solve(&src, &reference, &config(false, true))).unwrap();
        assert_eq!(again.transform, single.transform);
        assert_eq!(again.inliers, single.inliers);
        assert_eq!(again.clique, single.clique);
    }
    let g1 = compatibility_graph(&src, &reference, 0.12, false);
    let g2 = compatibility_graph(&src, &reference, 0.12, true);
    assert_eq!(g1, g2);
}
