//! Both graphs in one workspace: the host's registrations, the benchmarks and the tests.

use super::prepared::{Encoder, PoseBuffers, PreparedGraph};
use super::{CoarseConfig, CoarseError, CoarseResult};
use crate::encode::{Feature, NEIGHBOUR_CACHE, feature_scores};
use crate::graph::{Edges, LabelClasses, Node, SceneGraph, Triplets};
use crate::matching::{Descriptors, Match, match_nodes};
use crate::pose::{
    BoxMatch, BoxPoseConfig, GncResult, LabelledBox, OrientedBox, box_inliers,
    register_boxes_in_maps,
};

/// Buffers of one coarse registration of graphs of up to `N` nodes with up to `M` matches,
/// the encoder keeping `C` neighbour terms (more entries: fewer recomputed terms, the same
/// results; 0.8 KB each).
#[derive(Debug, Clone)]
pub struct CoarseWorkspace<const N: usize, const M: usize, const C: usize = NEIGHBOUR_CACHE> {
    /// `[source, reference]`.
    sides: [PreparedGraph<N>; 2],
    buffers: PoseBuffers<N, M>,
    encoder: Encoder<N, C>,
    /// The matches as boxes, for the box pose.
    boxes: heapless::Vec<BoxMatch, M>,
}

impl<const N: usize, const M: usize, const C: usize> Default for CoarseWorkspace<N, M, C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize, const C: usize> CoarseWorkspace<N, M, C> {
    /// Empty buffers.
    pub const fn new() -> Self {
        Self {
            sides: [PreparedGraph::new(), PreparedGraph::new()],
            buffers: PoseBuffers::new(),
            encoder: Encoder::new(),
            boxes: heapless::Vec::new(),
        }
    }

    /// The graphs as matched (ceilings dropped): `[source, reference]`.
    pub fn graphs(&self) -> [&SceneGraph<N>; 2] {
        self.sides.each_ref().map(PreparedGraph::graph)
    }

    /// Registers `src` onto `reference`: estimates `T_ref_src`. Runs [`Self::prepare`],
    /// [`Self::match_nodes`] and [`Self::solve`] in turn.
    pub fn register(
        &mut self,
        src: &SceneGraph<N>,
        reference: &SceneGraph<N>,
        classes: &LabelClasses,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.prepare(src, reference, classes)?;
        let matches = self.match_nodes(config)?;
        self.solve(matches, config)
    }

    /// Registers `src` onto `reference` with the learned encoder: [`Self::prepare`],
    /// [`Self::match_nodes_learned`] and [`Self::solve`]. Label ids index `model`'s table.
    pub fn register_learned(
        &mut self,
        src: &SceneGraph<N>,
        reference: &SceneGraph<N>,
        classes: &LabelClasses,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.prepare(src, reference, classes)?;
        let matches = self.match_nodes_learned(model, config)?;
        self.solve(matches, config)
    }

    /// Stage 1: copies both graphs (ceilings dropped) and builds their edges and triplets.
    pub fn prepare(
        &mut self,
        src: &SceneGraph<N>,
        reference: &SceneGraph<N>,
        classes: &LabelClasses,
    ) -> Result<(), CoarseError> {
        let [src_side, ref_side] = &mut self.sides;
        src_side.prepare(src, classes)?;
        ref_side.prepare(reference, classes)
    }

    /// Stage 2: node descriptors, scores, dual softmax and mutual top-k.
    pub fn match_nodes(
        &mut self,
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        let [src, reference] = self
            .sides
            .each_ref()
            .map(|side| Descriptors::compute(side.graph(), side.edges(), side.triplets()));
        src.scores_against(&reference, &config.descriptor, &mut self.buffers.scores)?;
        Ok(match_nodes(&mut self.buffers.scores, &config.matching)?)
    }

    /// Stage 2 with the learned encoder: int8 node features of both graphs, `S = ⟨y_i, y_j⟩/√d`,
    /// dual softmax and mutual top-k.
    pub fn match_nodes_learned(
        &mut self,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        self.encode(model)?;
        let [src, reference] = &self.sides;
        feature_scores(src.features(), reference.features(), &mut self.buffers.scores)?;
        Ok(match_nodes(&mut self.buffers.scores, &config.matching)?)
    }

    /// Encodes both prepared graphs with the learned encoder (see [`Self::features`]).
    pub fn encode(&mut self, model: &sgreg_weights::Model<'_>) -> Result<(), CoarseError> {
        for side in &mut self.sides {
            side.encode(model, &mut self.encoder)?;
        }
        Ok(())
    }

    /// Node features of `[source, reference]` after [`Self::encode`].
    pub fn features(&self) -> [&[Feature]; 2] {
        self.sides.each_ref().map(PreparedGraph::features)
    }

    /// Stage 3: the pose from the matched boxes ([`register_boxes_in_maps`], with every node
    /// of both graphs that has a box yaw for the label support) when
    /// [`CoarseConfig::box_pose`] is set and every matched node has a box yaw; otherwise (or
    /// when the boxes give no hypothesis) GNC-TLS on the centers of the matched nodes (bounded
    /// per match by their boxes when [`CoarseConfig::center_bounds`] is set).
    pub fn solve(
        &mut self,
        matches: heapless::Vec<Match, M>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        if let Some(rule) = &config.box_pose
            && let Some((pose, inliers)) = self.solve_boxes(&matches, rule)
        {
            return Ok(CoarseResult { matches, inliers, pose });
        }
        let [src, reference] = self.sides.each_ref().map(|side| side.graph().nodes());
        let node = |nodes: &[Node], i: usize| nodes.get(i).map(|n| (n.center, n.footprint()));
        self.buffers.solve_owned(matches, |i| node(src, i), |j| node(reference, j), config)
    }

    /// True when [`Self::solve`] takes `matches` to the box pose: the config asks for it and
    /// every matched node has a box yaw (it still falls back to GNC if the boxes give no
    /// hypothesis). The host skips its center clique then.
    pub fn solves_on_boxes(&self, matches: &[Match], config: &CoarseConfig) -> bool {
        let [src, reference] = self.sides.each_ref().map(|side| side.graph().nodes());
        let has_yaw =
            |nodes: &[Node], i: u16| nodes.get(usize::from(i)).is_some_and(|n| n.yaw.is_some());
        config.box_pose.is_some()
            && matches.iter().all(|m| has_yaw(src, m.src) && has_yaw(reference, m.reference))
    }

    /// The box pose of `matches` with each match's inlier flag; `None` when a matched node has
    /// no yaw or the boxes give no hypothesis.
    fn solve_boxes(
        &mut self,
        matches: &[Match],
        rule: &BoxPoseConfig,
    ) -> Option<(GncResult, heapless::Vec<bool, M>)> {
        let [src, reference] = self.sides.each_ref().map(|side| side.graph().nodes());
        self.boxes.clear();
        for m in matches {
            let a = oriented(src.get(usize::from(m.src))?)?;
            let b = oriented(reference.get(usize::from(m.reference))?)?;
            self.boxes.push(BoxMatch::new(&a, &b, rule)?).ok()?;
        }
        let pose = register_boxes_in_maps(&self.boxes, labelled(src), labelled(reference), rule)?;
        let inliers: heapless::Vec<bool, M> = box_inliers(&self.boxes, &pose, rule).collect();
        let inlier_count = inliers.iter().filter(|&&i| i).count();
        let result = GncResult {
            transform: pose.transform(),
            inlier_count,
            inlier_ratio: inlier_count as f32 / matches.len().max(1) as f32,
            iterations: 0,
            converged: true,
        };
        Some((result, inliers))
    }

    /// Edges of `[source, reference]` as prepared.
    pub fn edges(&self) -> [&Edges; 2] {
        self.sides.each_ref().map(PreparedGraph::edges)
    }

    /// Triplets of `[source, reference]` as prepared.
    pub fn triplets(&self) -> [&Triplets<N>; 2] {
        self.sides.each_ref().map(PreparedGraph::triplets)
    }
}

/// The node's box as the box pose sees it; `None` without a box yaw.
fn oriented(node: &Node) -> Option<OrientedBox> {
    Some(OrientedBox { center: node.center, extent: node.extent, yaw: node.yaw? })
}

/// The nodes with a box yaw as labelled boxes, for the box pose's label support.
fn labelled(nodes: &[Node]) -> impl Iterator<Item = LabelledBox> + Clone + '_ {
    nodes
        .iter()
        .filter_map(|node| Some(LabelledBox { label: node.label, oriented: oriented(node)? }))
}
