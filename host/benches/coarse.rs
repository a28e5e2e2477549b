//! Coarse registration with the learned encoder on a 40-node pair, single thread: the device
//! stages (edges + triplets, int8 encode of both graphs, dual softmax + mutual top-3, the pose
//! from the matched boxes), the pose alone (boxes, and GNC on centers) and the whole host call.

use criterion::{Criterion, criterion_group, criterion_main};
use sgreg_core::coarse::CoarseConfig;
use sgreg_host::learned::LearnedModel;
use sgreg_host::pipeline::{NODES, Workspace, register_learned};
use sgreg_host::synth::{SynthConfig, generate};

fn coarse(c: &mut Criterion) {
    let learned = LearnedModel::shipped().expect("shipped weights");
    // The seeded pair whose two views are closest to 40 nodes each.
    let pairs = generate(&SynthConfig { seed: 9, pairs: 200, ..Default::default() });
    let distance = |n: usize| n.abs_diff(40);
    let pair = pairs
        .iter()
        .min_by_key(|p| distance(p.src.nodes.len()) + distance(p.reference.nodes.len()))
        .expect("pairs");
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
    workspace.prepare(&src, &reference, &learned.classes).expect("prepare");
    let found = workspace.match_nodes_learned(&learned.model, &config).expect("match");
    let name = format!("pose_only/boxes_{}_matches", found.len());
    c.bench_function(&name, |b| b.iter(|| workspace.solve(found.clone(), &config).expect("pose")));
    let centers = CoarseConfig { box_pose: None, ..config };
    c.bench_function("pose_only/gnc_on_centers", |b| {
        b.iter(|| workspace.solve(found.clone(), &centers).expect("pose"))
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
