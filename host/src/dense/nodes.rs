//! Points of a few nodes of a scene in one pass over its cloud: `Scene::points_of` walks the
//! whole cloud per node, which for the ≈ 20 matched nodes of a pair read every point 20 times.

use std::collections::HashMap;

use nalgebra::Point3;

use crate::scene::Scene;

/// The points of each node in `ids`, in cloud order (as `Scene::points_of` gives them), metres,
/// scene frame; a node without points maps to an empty list.
pub fn points_of_nodes(scene: &Scene, ids: &[u16]) -> HashMap<u16, Vec<Point3<f32>>> {
    let mut by_node: HashMap<u16, Vec<Point3<f32>>> =
        ids.iter().map(|&id| (id, Vec::new())).collect();
    for (p, id) in scene.points.iter().zip(&scene.instances) {
        if let Some(points) = by_node.get_mut(id) {
            points.push(*p);
        }
    }
    by_node
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equals_the_per_node_walk() {
        let scene = Scene {
            points: (0..12).map(|i| Point3::new(i as f32, 0.0, 0.0)).collect(),
            instances: vec![3, 1, 3, 2, 1, 1, 3, 7, 2, 3, 1, 2],
            ..Scene::default()
        };
        let ids = [1, 3, 9, 2];
        let grouped = points_of_nodes(&scene, &ids);
        for id in ids {
            let walked: Vec<Point3<f32>> = scene.points_of(id).copied().collect();
            assert_eq!(grouped[&id], walked);
        }
    }
}
