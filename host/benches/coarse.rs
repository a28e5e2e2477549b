//! Coarse registration with the learned encoder on a 40-node pair, single thread: the device
//! stages (edges + triplets, int8 encode of both graphs, dual softmax + mutual top-3, GNC on
//! centers) and the whole host call including the center clique.

use criterion::{Criterion, criterion_group, criterion_main};
use sgreg_core::coarse::CoarseConfig;
use sgreg_host::learned::LearnedModel;
use sgreg_host::pipeline::{NODES, Workspace, register_learned};
use sgreg_host::synth::{SynthConfig, generate};

fn coarse(c: &mut Criterion) {
    let learned = LearnedModel::shipped().expect("shipped weights");
    // The first seeded pair whose views both have 36–44 nodes.
    let pairs = generate(&SynthConfig { seed: 9, pairs: 64, ..Default::default() });
    let pair = pairs
        .iter()
        .find(|p| {
            (36..=44).contains(&p.src.nodes.len()) && (36..=44).contains(&p.reference.nodes.len())
        })
        .expect("a 40-node pair");
    let resolve = |l: &str| Ok(learned.resolve(l).0);
    let (src, _) = pair.src.to_graph_by::<NODES>(resolve).expect("graph");
    let (reference, _) = pair.reference.to_graph_by::<NODES>(resolve).expect("graph");
    let mut workspace = Box::new(Workspace::new());
    let config = CoarseConfig::default();
    let name = format!("encode_match_pose/{}x{}_nodes", src.len(), reference.len());
    c.bench_function(&name, |b| {
        b.iter(|| {
            workspace.prepare(&src, &reference, &learned.classes).expect("prepare");
            let found = workspace.match_nodes_learned(&learned.model, &config).expect("match");
            workspace.solve(found, &config).expect("pose")
        })
    });
    c.bench_function("encode_only/both_graphs", |b| {
        workspace.prepare(&src, &reference, &learned.classes).expect("prepare");
        b.iter(|| workspace.encode(&learned.model).expect("encode"))
    });
    c.bench_function("register_learned/host_call", |b| {
        b.iter(|| {
            register_learned(&pair.src, &pair.reference, &mut workspace, &learned).expect("ok")
        })
    });
}

criterion_group!(benches, coarse);
criterion_main!(benches);
