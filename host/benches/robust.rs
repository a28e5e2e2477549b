//! Benchmarks of the robust back-end, single thread, on seeded synthetic sets shaped like
//! ../shared/data/corr-sets (noise bound 0.06 m, threshold 0.12 m): the compatibility graph,
//! the exact maximum clique, and the whole hybrid solve; and, with `$SGREG_DATA`, the graph and
//! maximum clique of the real 3DMatch FPFH set.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sgreg_core::pose::Model;
use sgreg_host::io::read_corr_set;
use sgreg_host::robust::synthetic::corr_set;
use sgreg_host::robust::{HybridConfig, compatibility_graph, max_clique, solve};

fn bench(c: &mut Criterion) {
    for (n, ratio) in [(1000, 0.9), (2000, 0.9), (2000, 0.3), (2000, 0.05)] {
        let inliers = (n as f64 * ratio) as usize;
        let (src, reference, _) = corr_set(1, n, inliers, 0, false);
        let tag = format!("N{n}_r{:02}", (ratio * 100.0) as u32);
        c.bench_function(&format!("compat_graph/{tag}"), |b| {
            b.iter(|| compatibility_graph(black_box(&src), &reference, 0.12, false))
        });
        let graph = compatibility_graph(&src, &reference, 0.12, false);
        c.bench_function(&format!("max_clique/{tag}"), |b| {
            b.iter(|| max_clique(black_box(&graph), &[], u64::MAX))
        });
        let config = HybridConfig {
            noise_bound: 0.06,
            model: Model::FourDof,
            deltas: vec![0.06],
            parallel: false,
            ..HybridConfig::default()
        };
        c.bench_function(&format!("hybrid_solve/{tag}"), |b| {
            b.iter(|| solve(black_box(&src), &reference, &config).unwrap())
        });
    }
}

/// The real 3DMatch FPFH set of `$SGREG_DATA/corr-sets` (5,678 correspondences, 3.7 %
/// inliers, threshold 2 × 0.1 m): graph and proven maximum clique. Skipped without the data.
fn bench_real(c: &mut Criterion) {
    let Some(root) = std::env::var_os("SGREG_DATA") else {
        eprintln!("SGREG_DATA is not set: the real 3DMatch set is not benchmarked");
        return;
    };
    let path = std::path::Path::new(&root).join("corr-sets/real_3dmatch_redkitchen_fpfh.txt");
    let set = read_corr_set(&path).expect("the real 3DMatch set reads");
    c.bench_function("compat_graph/real_3dmatch", |b| {
        b.iter(|| compatibility_graph(black_box(&set.src), &set.reference, 0.2, false))
    });
    let graph = compatibility_graph(&set.src, &set.reference, 0.2, false);
    let mut group = c.benchmark_group("max_clique");
    group.sample_size(10);
    group.bench_function("real_3dmatch", |b| {
        b.iter(|| {
            let clique = max_clique(black_box(&graph), &[], u64::MAX);
            assert!(clique.exact);
            clique
        })
    });
    group.finish();
}

criterion_group!(benches, bench, bench_real);
criterion_main!(benches);
