//! What both workspaces hold: a graph prepared for matching (its edges, triplets and features),
//! and the buffers of the match → pose stage.

use nalgebra::Point3;

use super::{CoarseConfig, CoarseError, CoarseResult};
use crate::encode::{
    EncoderScratch, EncoderState, Feature, NodeFeatures, TripletRow, encode_into, encode_with_rows,
};
use crate::graph::{Edges, LabelClasses, SceneGraph, Triplets};
use crate::matching::{Match, ScoreMatrix};
use crate::pose::{Correspondences, GncResult, gnc_tls};

/// The encoder scratch of a workspace (the published K triplets per node).
pub(crate) type Encoder<const N: usize, const C: usize> =
    EncoderScratch<N, { crate::graph::triplets::DEFAULT_TRIPLETS_PER_NODE }, C>;

/// One graph as a workspace holds it: ceilings dropped, with its edges, triplets and (after
/// encoding) its int8 node features.
#[derive(Debug, Clone)]
pub struct PreparedGraph<const N: usize> {
    graph: SceneGraph<N>,
    edges: Edges,
    triplets: Triplets<N>,
    features: NodeFeatures<N>,
}

impl<const N: usize> Default for PreparedGraph<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> PreparedGraph<N> {
    /// Empty.
    pub const fn new() -> Self {
        Self {
            graph: SceneGraph::new(),
            edges: Edges::new(),
            triplets: Triplets::new(),
            features: NodeFeatures::new(),
        }
    }

    /// Copies `graph` in and prepares it ([`Self::prepare_in_place`]).
    pub fn prepare(
        &mut self,
        graph: &SceneGraph<N>,
        classes: &LabelClasses,
    ) -> Result<(), CoarseError> {
        self.graph.clone_from(graph);
        self.prepare_in_place(classes)
    }

    /// Drops the ceilings of the graph held (as written through [`Self::graph_mut`]) and builds
    /// its edges and triplets; features are cleared until `Self::encode`.
    pub fn prepare_in_place(&mut self, classes: &LabelClasses) -> Result<(), CoarseError> {
        self.features.clear();
        self.graph.drop_labels(&classes.ceiling);
        self.edges.rebuild(&self.graph, classes)?;
        self.triplets.fill(&self.graph, &self.edges);
        Ok(())
    }

    /// The int8 features of the prepared graph.
    pub(crate) fn encode<const C: usize>(
        &mut self,
        model: &sgreg_weights::Model<'_>,
        encoder: &mut Encoder<N, C>,
    ) -> Result<(), CoarseError> {
        encode_into(&self.graph, &self.triplets, model, encoder, &mut self.features)?;
        Ok(())
    }

    /// [`Self::encode`] with a lent triplet buffer and a cache of `C` entries.
    pub(crate) fn encode_with_rows<const C: usize>(
        &mut self,
        model: &sgreg_weights::Model<'_>,
        encoder: &mut EncoderState<N, { crate::graph::triplets::DEFAULT_TRIPLETS_PER_NODE }, C>,
        rows: &mut [TripletRow],
    ) -> Result<(), CoarseError> {
        encode_with_rows(&self.graph, &self.triplets, model, encoder, rows, &mut self.features)?;
        Ok(())
    }

    /// The graph (ceilings dropped once prepared).
    pub fn graph(&self) -> &SceneGraph<N> {
        &self.graph
    }

    /// The graph, to be written in place (a 64-node graph is 4.3 KB: no copy on a device);
    /// call [`Self::prepare_in_place`] afterwards.
    pub fn graph_mut(&mut self) -> &mut SceneGraph<N> {
        &mut self.graph
    }

    /// Its edges.
    pub fn edges(&self) -> &Edges {
        &self.edges
    }

    /// Its triplets.
    pub fn triplets(&self) -> &Triplets<N> {
        &self.triplets
    }

    /// Its node features (empty until encoded).
    pub fn features(&self) -> &[Feature] {
        &self.features
    }
}

/// The scores of the node match and the buffers of the pose from matched centers.
#[derive(Debug, Clone)]
pub(crate) struct PoseBuffers<const N: usize, const M: usize> {
    pub(crate) scores: ScoreMatrix<N, N>,
    src_centers: [Point3<f32>; M],
    ref_centers: [Point3<f32>; M],
    /// Per-match noise bounds, metres (when the config asks for them).
    bounds: [f32; M],
    weights: [f32; M],
    inliers: [bool; M],
    /// Matches of the last solve.
    solved: usize,
}

impl<const N: usize, const M: usize> PoseBuffers<N, M> {
    pub(crate) const fn new() -> Self {
        Self {
            scores: ScoreMatrix::new(),
            src_centers: [Point3::new(0.0, 0.0, 0.0); M],
            ref_centers: [Point3::new(0.0, 0.0, 0.0); M],
            bounds: [0.0; M],
            weights: [0.0; M],
            inliers: [false; M],
            solved: 0,
        }
    }

    /// GNC-TLS on the centers of `matches`: `src(i)` and `reference(j)` are the center and
    /// horizontal box size of the nodes a match names (a missing one keeps the slot's previous
    /// center and gets the loosest bound). Which matches are inliers is then [`Self::inliers`].
    pub(crate) fn solve(
        &mut self,
        matches: &[Match],
        src: impl Fn(usize) -> Option<(Point3<f32>, [f32; 2])>,
        reference: impl Fn(usize) -> Option<(Point3<f32>, [f32; 2])>,
        config: &CoarseConfig,
    ) -> Result<GncResult, CoarseError> {
        let count = matches.len().min(M);
        let slots = self.src_centers.iter_mut().zip(&mut self.ref_centers).zip(&mut self.bounds);
        for (m, ((p, q), bound)) in matches.iter().zip(slots) {
            let (a, b) = (src(usize::from(m.src)), reference(usize::from(m.reference)));
            *p = a.map_or(*p, |(center, _)| center);
            *q = b.map_or(*q, |(center, _)| center);
            *bound = match (config.center_bounds, a.zip(b)) {
                (Some(rule), Some(((_, ea), (_, eb)))) => rule.bound(ea, eb),
                _ => super::LOOSEST_BOUND_M,
            };
        }
        self.solved = count;
        let pairs = Correspondences::new(&self.src_centers[..count], &self.ref_centers[..count]);
        let pairs = match config.center_bounds {
            Some(_) => pairs.with_bounds(&self.bounds[..count]),
            None => pairs,
        };
        Ok(gnc_tls(&pairs, &config.gnc, &mut self.weights, &mut self.inliers)?)
    }

    /// Whether each match of the last [`Self::solve`] is a GNC inlier.
    pub(crate) fn inliers(&self) -> &[bool] {
        &self.inliers[..self.solved.min(M)]
    }

    /// [`Self::solve`] as a [`CoarseResult`] that owns its matches.
    pub(crate) fn solve_owned(
        &mut self,
        matches: heapless::Vec<Match, M>,
        src: impl Fn(usize) -> Option<(Point3<f32>, [f32; 2])>,
        reference: impl Fn(usize) -> Option<(Point3<f32>, [f32; 2])>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        let pose = self.solve(&matches, src, reference, config)?;
        let inliers = self.inliers().iter().copied().collect();
        Ok(CoarseResult { matches, inliers, pose })
    }
}
