//! A scene graph as read from disk: nodes with their text labels and points, in one agent's map
//! frame (metres). Converted into the core's fixed-capacity [`SceneGraph`] for registration.

use nalgebra::{Matrix3, Point3, Vector3};
use sgreg_core::graph::{GraphError, Node, SceneGraph};

use crate::labels::{LabelVocabulary, VocabularyFull};

/// One object instance.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneNode {
    /// Instance id of the mapping system.
    pub id: u16,
    /// Text label (normalised by the readers).
    pub label: String,
    /// Label confidence in [0, 1] (1 when the source has none).
    pub score: f32,
    /// Box center, metres.
    pub center: Point3<f32>,
    /// Yaw-aligned box size, metres.
    pub extent: Vector3<f32>,
    /// Yaw of the box axis, radians, when given.
    pub yaw: Option<f32>,
}

/// A scene: nodes plus the points of every node.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Name (the folder name).
    pub name: String,
    /// Nodes in file order.
    pub nodes: Vec<SceneNode>,
    /// Points, metres, map frame.
    pub points: Vec<Point3<f32>>,
    /// Instance id of each point (`points[i]` belongs to node `instances[i]`).
    pub instances: Vec<u16>,
}

/// Why a scene could not become a core graph.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ToGraphError {
    /// A node failed the core's validation.
    #[error("scene {scene}: {source}")]
    Graph {
        /// Scene name.
        scene: String,
        /// The core's error.
        source: GraphError,
    },
    /// Too many distinct labels.
    #[error(transparent)]
    Vocabulary(#[from] VocabularyFull),
}

impl Scene {
    /// Nodes `(id, center)` (the graph's centers, which is what the coarse message sends) with
    /// their points voxelised at 5 cm, as the dense message carries them, in the given order.
    pub fn dense_points(
        &self,
        nodes: &[(u16, Point3<f32>)],
    ) -> Vec<crate::dense_message::NodePoints> {
        let ids: Vec<u16> = nodes.iter().map(|&(id, _)| id).collect();
        let mut by_node = self.points_of_nodes(&ids);
        nodes
            .iter()
            .map(|&(id, center)| {
                let points = by_node.remove(&id).unwrap_or_default();
                let points =
                    crate::voxel::voxel_downsample(&points, crate::dense_message::DENSE_VOXEL_M);
                crate::dense_message::NodePoints { id, center, points }
            })
            .collect()
    }

    /// Points of node `id`.
    pub fn points_of(&self, id: u16) -> impl Iterator<Item = &Point3<f32>> {
        self.points.iter().zip(&self.instances).filter(move |(_, i)| **i == id).map(|(p, _)| p)
    }

    /// The points of each node in `ids`, in cloud order (as [`Self::points_of`] gives them),
    /// from one pass over the cloud; a node without points maps to an empty list.
    pub fn points_of_nodes(&self, ids: &[u16]) -> std::collections::HashMap<u16, Vec<Point3<f32>>> {
        // Instance id → list, by a table over all u16 ids: one hash per point was a
        // millisecond of every dense registration.
        let mut slot = vec![u32::MAX; usize::from(u16::MAX) + 1];
        let mut lists: Vec<Vec<Point3<f32>>> = Vec::new();
        for &id in ids {
            if slot[usize::from(id)] == u32::MAX {
                slot[usize::from(id)] = lists.len() as u32;
                lists.push(Vec::new());
            }
        }
        for (p, &id) in self.points.iter().zip(&self.instances) {
            if let Some(points) = lists.get_mut(slot[usize::from(id)] as usize) {
                points.push(*p);
            }
        }
        ids.iter()
            .filter_map(|&id| {
                let k = std::mem::replace(&mut slot[usize::from(id)], u32::MAX);
                lists.get_mut(k as usize).map(|points| (id, std::mem::take(points)))
            })
            .collect()
    }

    /// Number of points of every node, by node position.
    pub fn point_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.nodes.len()];
        for i in self.owners() {
            if let Some(count) = counts.get_mut(i) {
                *count += 1;
            }
        }
        counts
    }

    /// The position in `nodes` of each point's node (`usize::MAX` for a point of no node), by
    /// a table over all u16 ids (a hash lookup per point cost about a millisecond per scene).
    /// When two nodes share an id, the later one owns the points.
    fn owners(&self) -> impl Iterator<Item = usize> + '_ {
        let mut position = vec![u32::MAX; usize::from(u16::MAX) + 1];
        for (i, n) in self.nodes.iter().enumerate() {
            position[usize::from(n.id)] = i as u32;
        }
        self.instances.iter().map(move |&id| match position[usize::from(id)] {
            u32::MAX => usize::MAX,
            i => i as usize,
        })
    }

    /// The core graph of this scene with at most `N` nodes, labels mapped through `vocabulary`.
    ///
    /// Selection rule when the scene has more than `N` nodes: the `N` nodes with the most points
    /// are kept (ties by lower id), in file order — small fragments carry the least evidence.
    /// Each node's covariance is that of its points when it has at least 4.
    /// Returns the graph and, per graph node, its position in `self.nodes`.
    pub fn to_graph<const N: usize>(
        &self,
        vocabulary: &mut LabelVocabulary,
    ) -> Result<(SceneGraph<N>, Vec<usize>), ToGraphError> {
        self.to_graph_by(|label| Ok(vocabulary.id_or_insert(label)?))
    }

    /// [`Self::to_graph`] with labels mapped to ids by `label_id`.
    pub fn to_graph_by<const N: usize>(
        &self,
        mut label_id: impl FnMut(&str) -> Result<u16, ToGraphError>,
    ) -> Result<(SceneGraph<N>, Vec<usize>), ToGraphError> {
        let counts = self.point_counts();
        let mut keep: Vec<usize> = (0..self.nodes.len()).collect();
        if keep.len() > N {
            keep.sort_by_key(|&i| (std::cmp::Reverse(counts[i]), self.nodes[i].id));
            keep.truncate(N);
            keep.sort_unstable();
        }
        let covariances = self.covariances();
        let mut graph = SceneGraph::new();
        for &i in &keep {
            let n = &self.nodes[i];
            let node = Node {
                id: n.id,
                label: label_id(&n.label)?,
                center: n.center,
                extent: n.extent,
                covariance: covariances[i],
                yaw: n.yaw,
            };
            graph
                .push(node)
                .map_err(|source| ToGraphError::Graph { scene: self.name.clone(), source })?;
        }
        Ok((graph, keep))
    }

    /// Covariance of each node's points about their mean (`None` under 4 points). Two passes
    /// (mean, then centred outer products) so the diagonal never goes negative by cancellation.
    pub fn covariances(&self) -> Vec<Option<Matrix3<f32>>> {
        let owners: Vec<Option<usize>> =
            self.owners().map(|i| (i != usize::MAX).then_some(i)).collect();
        let mut counts = vec![0usize; self.nodes.len()];
        let mut means = vec![Vector3::<f64>::zeros(); self.nodes.len()];
        for (p, owner) in self.points.iter().zip(&owners) {
            if let Some(i) = *owner {
                counts[i] += 1;
                means[i] += p.coords.cast::<f64>();
            }
        }
        for (mean, &n) in means.iter_mut().zip(&counts) {
            *mean /= n.max(1) as f64;
        }
        let mut outer = vec![Matrix3::<f64>::zeros(); self.nodes.len()];
        for (p, owner) in self.points.iter().zip(&owners) {
            if let Some(i) = *owner {
                let d = p.coords.cast::<f64>() - means[i];
                outer[i] += d * d.transpose();
            }
        }
        outer
            .into_iter()
            .zip(counts)
            .map(|(sum, n)| (n >= 4).then(|| (sum / n as f64).cast::<f32>()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_of_nodes_equals_the_per_node_walk() {
        let scene = Scene {
            points: (0..12).map(|i| Point3::new(i as f32, 0.0, 0.0)).collect(),
            instances: vec![3, 1, 3, 2, 1, 1, 3, 7, 2, 3, 1, 2],
            ..Scene::default()
        };
        let ids = [1, 3, 9, 2];
        let grouped = scene.points_of_nodes(&ids);
        for id in ids {
            let walked: Vec<Point3<f32>> = scene.points_of(id).copied().collect();
            assert_eq!(grouped[&id], walked);
        }
    }
}
