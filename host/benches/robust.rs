//! Benchmarks of the robust back-end, single thread, on seeded synthetic sets shaped like
//! ../shared/data/corr-sets (noise bound 0.06 m, threshold 0.12 m): the compatibility graph,
//! the exact maximum clique, and the whole hybrid solve.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sgreg_core::pose::Model;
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

criterion_group!(benches, bench);
criterion_main!(benches);
