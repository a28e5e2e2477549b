//! Benchmarks of the core's hot stages on fixed, seeded inputs:
//! GNC-TLS on 100 and 1000 correspondences, Sinkhorn 64×64 and 256×256, edges + triplets for a
//! 64-node graph.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sgreg_core::graph::{Edges, LabelClasses, Node, SceneGraph, Triplets};
use sgreg_core::matching::{ScoreMatrix, SinkhornConfig, log_sinkhorn};
use sgreg_core::pose::{Correspondences, GncConfig, Model, Transform, gnc_tls, yaw_rotation};
use sgreg_core::{Point3, Vector3};

/// Numerical Recipes LCG → uniform [0, 1): deterministic inputs without a `rand` dependency.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn point(&mut self, scale: [f32; 3]) -> Point3<f32> {
        Point3::new(self.next() * scale[0], self.next() * scale[1], self.next() * scale[2])
    }
}

/// `n` correspondences in a 10 m room: 30 % inliers with 2 cm noise, the rest uniform.
fn correspondences(n: usize) -> (Vec<Point3<f32>>, Vec<Point3<f32>>) {
    let mut rng = Lcg(n as u64);
    let t = Transform::from_parts([1.0, -2.0, 0.3].into(), yaw_rotation(1.1));
    let src: Vec<_> = (0..n).map(|_| rng.point([10.0, 10.0, 3.0])).collect();
    let reference = src
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i * 10 < n * 3 {
                let noise = Vector3::new(rng.next(), rng.next(), rng.next()) * 0.04;
                t * p + noise - Vector3::repeat(0.02)
            } else {
                rng.point([10.0, 10.0, 3.0])
            }
        })
        .collect();
    (src, reference)
}

fn bench_gnc(c: &mut Criterion) {
    for n in [100, 1000] {
        let (src, reference) = correspondences(n);
        let pairs = Correspondences::new(&src, &reference);
        let (mut w, mut inliers) = (vec![0.0; n], vec![false; n]);
        for model in [Model::FourDof, Model::Se3] {
            let config = GncConfig { noise_bound: 0.1, model, ..GncConfig::default() };
            c.bench_function(&format!("gnc_tls/{model:?}/{n}"), |b| {
                b.iter(|| gnc_tls(black_box(&pairs), &config, &mut w, &mut inliers).unwrap())
            });
        }
    }
}

fn bench_sinkhorn(c: &mut Criterion) {
    fn run<const R: usize>(c: &mut Criterion, n: usize) {
        let mut rng = Lcg(7);
        let mut input: Box<ScoreMatrix<R, R>> = Box::new(ScoreMatrix::new());
        input.resize(n, n).unwrap();
        input.fill_with(|_, _| rng.next() * 4.0 - 2.0);
        let mut work = input.clone();
        let config = SinkhornConfig { dustbin_score: 1.0, iterations: 100 };
        c.bench_function(&format!("log_sinkhorn/{n}x{n}/100it"), |b| {
            b.iter(|| {
                work.clone_from(&input);
                log_sinkhorn(black_box(&mut *work), &config).unwrap()
            })
        });
    }
    run::<65>(c, 64);
    run::<257>(c, 256);
}

/// A 64-node room: a floor, 4 walls and 59 objects of 0.3–1.5 m in 10 × 10 m.
fn graph64() -> SceneGraph<64> {
    let mut rng = Lcg(64);
    let mut graph = SceneGraph::new();
    graph
        .push(Node::new(0, 0, Point3::new(5.0, 5.0, 0.0), Vector3::new(10.0, 10.0, 0.05)))
        .unwrap();
    for (i, (c, e)) in [
        ([5.0, 0.0], [10.0, 0.1]),
        ([5.0, 10.0], [10.0, 0.1]),
        ([0.0, 5.0], [0.1, 10.0]),
        ([10.0, 5.0], [0.1, 10.0]),
    ]
    .into_iter()
    .enumerate()
    {
        let node =
            Node::new(1 + i as u16, 1, Point3::new(c[0], c[1], 1.4), Vector3::new(e[0], e[1], 2.8));
        graph.push(node).unwrap();
    }
    for id in 5..64 {
        let extent =
            Vector3::new(0.3 + rng.next() * 1.2, 0.3 + rng.next() * 1.2, 0.3 + rng.next() * 1.2);
        graph.push(Node::new(id, 3 + id % 9, rng.point([10.0, 10.0, 2.0]), extent)).unwrap();
    }
    graph
}

fn bench_graph(c: &mut Criterion) {
    let graph = graph64();
    let classes = LabelClasses {
        floor: heapless::Vec::from_slice(&[0]).unwrap(),
        wall: heapless::Vec::from_slice(&[1]).unwrap(),
        ..LabelClasses::default()
    };
    let mut triplets: Box<Triplets<64>> = Box::default();
    c.bench_function("edges_triplets/64_nodes", |b| {
        b.iter(|| {
            let edges: Edges = Edges::build(black_box(&graph), &classes).unwrap();
            triplets.fill(&graph, &edges);
            triplets.len()
        })
    });
}

criterion_group!(benches, bench_gnc, bench_sinkhorn, bench_graph);
criterion_main!(benches);
