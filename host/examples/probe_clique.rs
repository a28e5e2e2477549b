//! Probe: maximum clique on one correspondence set — size, exactness, time, true inliers.
use sgreg_host::robust::*;
fn main() {
    let path =
        std::env::args().nth(1).expect("usage: probe_clique SET.txt [THRESHOLD] [NODE_LIMIT]");
    let threshold: f32 = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(0.12);
    let limit: u64 = std::env::args().nth(3).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let set = sgreg_host::io::read_corr_set(std::path::Path::new(&path)).unwrap();
    let inl: std::collections::HashSet<usize> =
        set.inliers.clone().unwrap_or_default().into_iter().collect();
    let t = std::time::Instant::now();
    let g = compatibility_graph(&set.src, &set.reference, threshold, false);
    let graph_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = std::time::Instant::now();
    let c = max_clique(&g, &[], limit);
    let true_in = c.vertices.iter().filter(|v| inl.contains(v)).count();
    println!(
        "graph {graph_ms:.1} ms; clique {} ({true_in} true inliers) lower bound {} exact {} nodes {} in {:.1} ms",
        c.vertices.len(),
        c.lower_bound,
        c.exact,
        c.nodes,
        t.elapsed().as_secs_f64() * 1e3
    );
}
