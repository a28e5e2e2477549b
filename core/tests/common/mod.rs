//! Helpers shared by the core's integration tests.
#![allow(dead_code)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use sgreg_core::graph::{Node, SceneGraph};
use sgreg_core::pose::{Transform, yaw_rotation};
use sgreg_core::{Point3, Vector3};

/// Seeded, so every run checks the same cases (DESIGN: no randomness without a seed).
pub fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x5e_67e9),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Rotation angle between two transforms in degrees, evaluated in f64.
pub fn rotation_error_deg(a: &Transform, b: &Transform) -> f64 {
    let f: f64 = a
        .rotation
        .matrix()
        .iter()
        .zip(b.rotation.matrix().iter())
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    (2.0 * (f / 8f64.sqrt()).min(1.0).asin()).to_degrees()
}

/// Translation distance between two transforms in metres.
pub fn translation_error_m(a: &Transform, b: &Transform) -> f64 {
    f64::from((a.translation.vector - b.translation.vector).norm())
}

/// A 4-DoF transform: yaw in radians, translation in metres.
pub fn four_dof(yaw: f32, t: [f32; 3]) -> Transform {
    Transform::from_parts(t.into(), yaw_rotation(yaw))
}

pub fn any_four_dof() -> impl Strategy<Value = Transform> {
    (-std::f32::consts::PI..std::f32::consts::PI, -10f32..10.0, -10f32..10.0, -1f32..1.0)
        .prop_map(|(yaw, x, y, z)| four_dof(yaw, [x, y, z]))
}

pub fn any_se3() -> impl Strategy<Value = Transform> {
    (-1f32..1.0, -1f32..1.0, -1f32..1.0, 0.01f32..3.1, -10f32..10.0, -10f32..10.0, -10f32..10.0)
        .prop_filter("axis must be non-zero", |v| v.0 * v.0 + v.1 * v.1 + v.2 * v.2 > 0.01)
        .prop_map(|(ax, ay, az, angle, x, y, z)| {
            let axis = nalgebra::Unit::new_normalize(Vector3::new(ax, ay, az));
            let rotation = nalgebra::Rotation3::from_axis_angle(&axis, angle);
            Transform::from_parts(nalgebra::Translation3::new(x, y, z), rotation)
        })
}

/// Points spread through a 10 × 10 × 3 m room.
pub fn room_points(n: usize) -> impl Strategy<Value = Vec<Point3<f32>>> {
    prop::collection::vec((0f32..10.0, 0f32..10.0, 0f32..3.0), n)
        .prop_map(|v| v.into_iter().map(|(x, y, z)| Point3::new(x, y, z)).collect())
}

/// A random indoor graph: `n` objects of labels 3.. in a 10 × 10 m room plus one floor node
/// (label 0). Extents 0.3–1.5 m so neighbourhoods are non-trivial.
pub fn room_graph(n: usize) -> impl Strategy<Value = Vec<Node>> {
    prop::collection::vec(
        (0f32..10.0, 0f32..10.0, 0f32..2.0, 0.3f32..1.5, 0.3f32..1.5, 0.3f32..1.5, 3u16..12),
        n,
    )
    .prop_map(|objects| {
        let mut nodes =
            vec![Node::new(0, 0, Point3::new(5.0, 5.0, 0.0), Vector3::new(10.0, 10.0, 0.05))];
        for (i, (x, y, z, a, b, c, label)) in objects.into_iter().enumerate() {
            nodes.push(Node::new(i as u16 + 1, label, Point3::new(x, y, z), Vector3::new(a, b, c)));
        }
        nodes
    })
}

/// `nodes` moved by `t` (centers only: extents are yaw-aligned per object).
pub fn moved(nodes: &[Node], t: &Transform) -> Vec<Node> {
    nodes.iter().map(|n| Node { center: t * n.center, ..*n }).collect()
}

pub fn graph<const N: usize>(nodes: &[Node]) -> SceneGraph<N> {
    SceneGraph::from_nodes(nodes).expect("test graph is valid")
}
