//! Coarse registration on the device: both graphs → edges → triplets → descriptors → node
//! matches → GNC-TLS on the matched centers → `T_ref_src`.
//!
//! Everything lives in a caller-owned [`CoarseWorkspace`] (put it in a `static` on firmware),
//! so a run needs a few hundred bytes of stack and no heap.

use nalgebra::Point3;

use crate::encode::{
    EncodeError, EncoderScratch, Feature, NodeFeatures, encode_into, feature_scores,
};
use crate::graph::{EdgeError, Edges, GraphError, LabelClasses, SceneGraph, Triplets};
use crate::matching::{
    DescriptorScoreConfig, Descriptors, Match, MatrixError, NodeMatchConfig, ScoreMatrix,
    TopKError, match_nodes,
};
use crate::message::RemoteNode;
use crate::pose::{Correspondences, GncConfig, GncResult, PoseError, gnc_tls};

/// Settings of every stage, defaults as published.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CoarseConfig {
    /// Dual softmax + mutual top-k.
    pub matching: NodeMatchConfig,
    /// Descriptor distance → score.
    pub descriptor: DescriptorScoreConfig,
    /// Robust pose from matched centers (noise bound 0.5 m).
    pub gnc: GncConfig,
}

/// Why a coarse registration failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CoarseError {
    /// A graph could not be copied into the workspace.
    Graph(GraphError),
    /// Too many edges for the workspace.
    Edges(EdgeError),
    /// The score matrix was refused.
    Matrix(MatrixError),
    /// Match extraction failed.
    TopK(TopKError),
    /// No pose from the matches.
    Pose(PoseError),
    /// The learned encoder refused a graph.
    Encode(EncodeError),
}

impl core::fmt::Display for CoarseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Graph(e) => write!(f, "graph: {e}"),
            Self::Edges(e) => write!(f, "edges: {e}"),
            Self::Matrix(e) => write!(f, "scores: {e}"),
            Self::TopK(e) => write!(f, "matching: {e}"),
            Self::Pose(e) => write!(f, "pose: {e}"),
            Self::Encode(e) => write!(f, "encoder: {e}"),
        }
    }
}

impl core::error::Error for CoarseError {}

macro_rules! from_error {
    ($($source:ident => $variant:ident),*) => {$(
        impl From<$source> for CoarseError {
            fn from(e: $source) -> Self {
                Self::$variant(e)
            }
        }
    )*};
}
from_error!(GraphError => Graph, EdgeError => Edges, MatrixError => Matrix, TopKError => TopK,
    PoseError => Pose, EncodeError => Encode);

/// Buffers of one coarse registration of graphs of up to `N` nodes with up to `M` matches.
#[derive(Debug, Clone)]
pub struct CoarseWorkspace<const N: usize, const M: usize> {
    graphs: [SceneGraph<N>; 2],
    edges: [Edges; 2],
    triplets: [Triplets<N>; 2],
    scores: ScoreMatrix<N, N>,
    src_centers: [Point3<f32>; M],
    ref_centers: [Point3<f32>; M],
    weights: [f32; M],
    inliers: [bool; M],
    encoder: EncoderScratch<N, { crate::graph::triplets::DEFAULT_TRIPLETS_PER_NODE }>,
    features: [NodeFeatures<N>; 2],
    /// Centers of the received remote nodes (reference frame), in match-index order.
    remote_centers: heapless::Vec<Point3<f32>, N>,
}

impl<const N: usize, const M: usize> Default for CoarseWorkspace<N, M> {
    fn default() -> Self {
        Self::new()
    }
}

/// What a coarse registration found.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseResult<const M: usize> {
    /// Node matches, as node indices of the source and reference graphs (ceilings dropped).
    pub matches: heapless::Vec<Match, M>,
    /// Whether each match is a GNC inlier.
    pub inliers: heapless::Vec<bool, M>,
    /// The pose and its inlier statistics.
    pub pose: GncResult,
}

impl<const N: usize, const M: usize> CoarseWorkspace<N, M> {
    /// Empty buffers.
    pub const fn new() -> Self {
        Self {
            graphs: [SceneGraph::new(), SceneGraph::new()],
            edges: [Edges::new(), Edges::new()],
            triplets: [Triplets::new(), Triplets::new()],
            scores: ScoreMatrix::new(),
            src_centers: [Point3::new(0.0, 0.0, 0.0); M],
            ref_centers: [Point3::new(0.0, 0.0, 0.0); M],
            weights: [0.0; M],
            inliers: [false; M],
            encoder: EncoderScratch::new(),
            features: [NodeFeatures::new(), NodeFeatures::new()],
            remote_centers: heapless::Vec::new(),
        }
    }

    /// The graphs as matched (ceilings dropped): `[source, reference]`.
    pub fn graphs(&self) -> &[SceneGraph<N>; 2] {
        &self.graphs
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
        self.prepare_side(0, src, classes)?;
        self.prepare_side(1, reference, classes)
    }

    /// Copies `graph` into `side` (ceilings dropped) and builds its edges and triplets.
    fn prepare_side(
        &mut self,
        side: usize,
        graph: &SceneGraph<N>,
        classes: &LabelClasses,
    ) -> Result<(), CoarseError> {
        self.graphs[side].clone_from(graph);
        self.graphs[side].drop_labels(&classes.ceiling);
        self.edges[side].rebuild(&self.graphs[side], classes)?;
        self.triplets[side].fill(&self.graphs[side], &self.edges[side]);
        Ok(())
    }

    /// Stage 2: node descriptors, scores, dual softmax and mutual top-k.
    pub fn match_nodes(
        &mut self,
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        let describe = |side: usize| {
            Descriptors::compute(&self.graphs[side], &self.edges[side], &self.triplets[side])
        };
        let (src_descriptors, ref_descriptors) = (describe(0), describe(1));
        src_descriptors.scores_against(&ref_descriptors, &config.descriptor, &mut self.scores)?;
        Ok(match_nodes(&mut self.scores, &config.matching)?)
    }

    /// Stage 2 with the learned encoder: int8 node features of both graphs, `S = ⟨y_i, y_j⟩/√d`,
    /// dual softmax and mutual top-k.
    pub fn match_nodes_learned(
        &mut self,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        self.encode(model)?;
        let [src, reference] = &self.features;
        feature_scores(src, reference, &mut self.scores)?;
        Ok(match_nodes(&mut self.scores, &config.matching)?)
    }

    /// Encodes both prepared graphs with the learned encoder (see [`Self::features`]).
    pub fn encode(&mut self, model: &sgreg_weights::Model<'_>) -> Result<(), CoarseError> {
        for side in 0..2 {
            let (graph, triplets) = (&self.graphs[side], &self.triplets[side]);
            encode_into(graph, triplets, model, &mut self.encoder, &mut self.features[side])?;
        }
        Ok(())
    }

    /// Node features of `[source, reference]` after [`Self::encode`].
    pub fn features(&self) -> [&[Feature]; 2] {
        [&self.features[0], &self.features[1]]
    }

    /// Stage 3: GNC-TLS on the centers of the matched nodes.
    pub fn solve(
        &mut self,
        matches: heapless::Vec<Match, M>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.solve_centers(matches, false, config)
    }

    /// GNC-TLS on matched centers: the source graph's, and the reference graph's or (with
    /// `received`) the received remote nodes'.
    fn solve_centers(
        &mut self,
        matches: heapless::Vec<Match, M>,
        received: bool,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        let count = matches.len();
        let (src_nodes, ref_nodes) = (self.graphs[0].nodes(), self.graphs[1].nodes());
        for ((m, p), q) in matches.iter().zip(&mut self.src_centers).zip(&mut self.ref_centers) {
            // Match indices come from score rows/columns sized by these same node sets.
            let (i, j) = (usize::from(m.src), usize::from(m.reference));
            *p = src_nodes.get(i).map_or(*p, |n| n.center);
            let reference = if received {
                self.remote_centers.get(j).copied()
            } else {
                ref_nodes.get(j).map(|n| n.center)
            };
            *q = reference.unwrap_or(*q);
        }
        let pairs = Correspondences::new(&self.src_centers[..count], &self.ref_centers[..count]);
        let pose = gnc_tls(&pairs, &config.gnc, &mut self.weights, &mut self.inliers)?;
        let inliers = self.inliers[..count].iter().copied().collect();
        Ok(CoarseResult { matches, inliers, pose })
    }

    /// Registers this agent's graph `own` (the source) onto a remote agent's nodes as its coarse
    /// message delivered them (the reference): [`encode_own`](Self::encode_own),
    /// [`receive`](Self::receive), [`match_received`](Self::match_received) and
    /// [`solve_received`](Self::solve_received). Only `own` is encoded: the remote features
    /// arrive in the message.
    pub fn register_remote<'r>(
        &mut self,
        own: &SceneGraph<N>,
        remote: impl IntoIterator<Item = &'r RemoteNode>,
        classes: &LabelClasses,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.encode_own(own, classes, model)?;
        self.receive(remote)?;
        let matches = self.match_received(config)?;
        self.solve_received(matches, config)
    }

    /// Edges, triplets and int8 features of this agent's own graph (the source side).
    pub fn encode_own(
        &mut self,
        own: &SceneGraph<N>,
        classes: &LabelClasses,
        model: &sgreg_weights::Model<'_>,
    ) -> Result<(), CoarseError> {
        self.prepare_side(0, own, classes)?;
        let [own_features, _] = &mut self.features;
        encode_into(&self.graphs[0], &self.triplets[0], model, &mut self.encoder, own_features)?;
        Ok(())
    }

    /// Takes the complete nodes of a remote map as the reference side; match indices then refer
    /// to their order here.
    pub fn receive<'r>(
        &mut self,
        remote: impl IntoIterator<Item = &'r RemoteNode>,
    ) -> Result<(), CoarseError> {
        self.graphs[1] = SceneGraph::new();
        self.features[1].clear();
        self.remote_centers.clear();
        for node in remote.into_iter().filter(|n| n.is_complete()) {
            let [x, y, z] = node.center;
            let full = self.features[1].push(node.feature).is_err()
                || self.remote_centers.push(Point3::new(x, y, z)).is_err();
            if full {
                return Err(CoarseError::Graph(GraphError::CapacityExceeded { capacity: N }));
            }
        }
        Ok(())
    }

    /// Dual softmax and mutual top-k between the own features and the received ones.
    pub fn match_received(
        &mut self,
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        let [src, reference] = &self.features;
        feature_scores(src, reference, &mut self.scores)?;
        Ok(match_nodes(&mut self.scores, &config.matching)?)
    }

    /// GNC-TLS on the own and received centers of `matches`.
    pub fn solve_received(
        &mut self,
        matches: heapless::Vec<Match, M>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.solve_centers(matches, true, config)
    }

    /// Edges of `[source, reference]` as prepared.
    pub fn edges(&self) -> &[Edges; 2] {
        &self.edges
    }

    /// Triplets of `[source, reference]` as prepared.
    pub fn triplets(&self) -> &[Triplets<N>; 2] {
        &self.triplets
    }
}
