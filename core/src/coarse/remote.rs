//! The device's workspace: this agent's own graph against a remote agent's coarse message.
//!
//! Only the own graph is held and encoded; the remote features and centers are read from the
//! [`RemoteNode`]s the message delivered, where they already are. This is what a 64-node
//! registration fits in on a 128 KiB board.

use nalgebra::Point3;

use super::prepared::{Encoder, PoseBuffers, PreparedGraph};
use super::{CoarseConfig, CoarseError, CoarseResult};
use crate::encode::{Feature, feature_scores_by};
use crate::graph::{GraphError, LabelClasses, SceneGraph};
use crate::matching::{Match, match_nodes};
use crate::message::RemoteNode;

/// Buffers of a registration of an own graph of up to `N` nodes onto up to `N` received
/// remote nodes, with up to `M` matches.
#[derive(Debug, Clone)]
pub struct RemoteWorkspace<const N: usize, const M: usize> {
    own: PreparedGraph<N>,
    buffers: PoseBuffers<N, M>,
    encoder: Encoder<N>,
    /// Positions in the remote node list of its complete nodes, in match-index order.
    complete: heapless::Vec<u16, N>,
}

impl<const N: usize, const M: usize> Default for RemoteWorkspace<N, M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize> RemoteWorkspace<N, M> {
    /// Empty buffers.
    pub const fn new() -> Self {
        Self {
            own: PreparedGraph::new(),
            buffers: PoseBuffers::new(),
            encoder: Encoder::new(),
            complete: heapless::Vec::new(),
        }
    }

    /// Registers `own` (the source) onto the remote nodes a coarse message delivered (the
    /// reference): [`prepare_own`](Self::prepare_own) on a copy of `own`,
    /// [`encode_own`](Self::encode_own), [`match_remote`](Self::match_remote) and
    /// [`solve_remote`](Self::solve_remote). Incomplete remote nodes are skipped.
    pub fn register(
        &mut self,
        own: &SceneGraph<N>,
        remote: &[RemoteNode],
        classes: &LabelClasses,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        self.own.prepare(own, classes)?;
        self.encode_own(model)?;
        let matches = self.match_remote(remote, config)?;
        self.solve_remote(matches, remote, config)
    }

    /// The own graph, to be written in place (for example by
    /// [`read_graph_blob_into`](crate::message::read_graph_blob_into)); then call
    /// [`prepare_own`](Self::prepare_own).
    pub fn own_graph_mut(&mut self) -> &mut SceneGraph<N> {
        self.own.graph_mut()
    }

    /// Drops the own graph's ceilings and builds its edges and triplets.
    pub fn prepare_own(&mut self, classes: &LabelClasses) -> Result<(), CoarseError> {
        self.own.prepare_in_place(classes)
    }

    /// The int8 features of the prepared own graph.
    pub fn encode_own(&mut self, model: &sgreg_weights::Model<'_>) -> Result<(), CoarseError> {
        self.own.encode(model, &mut self.encoder)
    }

    /// The own graph as prepared and its features.
    pub fn own(&self) -> &PreparedGraph<N> {
        &self.own
    }

    /// Dual softmax and mutual top-k between the own features and those of the complete nodes
    /// of `remote`; a match's reference index counts complete nodes only.
    pub fn match_remote(
        &mut self,
        remote: &[RemoteNode],
        config: &CoarseConfig,
    ) -> Result<heapless::Vec<Match, M>, CoarseError> {
        self.complete.clear();
        for (at, _) in remote.iter().enumerate().filter(|(_, n)| n.is_complete()) {
            let at = u16::try_from(at).ok();
            if at.and_then(|at| self.complete.push(at).ok()).is_none() {
                return Err(CoarseError::Graph(GraphError::CapacityExceeded { capacity: N }));
            }
        }
        let complete = &self.complete;
        let feature = |c: usize| -> Option<&Feature> {
            remote.get(usize::from(*complete.get(c)?)).map(|n| &n.feature)
        };
        feature_scores_by(self.own.features(), complete.len(), feature, &mut self.buffers.scores)?;
        Ok(match_nodes(&mut self.buffers.scores, &config.matching)?)
    }

    /// GNC-TLS on the own and remote centers of `matches` (from [`Self::match_remote`] on the
    /// same `remote`).
    pub fn solve_remote(
        &mut self,
        matches: heapless::Vec<Match, M>,
        remote: &[RemoteNode],
        config: &CoarseConfig,
    ) -> Result<CoarseResult<M>, CoarseError> {
        let own = self.own.graph().nodes();
        let complete = &self.complete;
        let reference = |j: usize| {
            let [x, y, z] = remote.get(usize::from(*complete.get(j)?))?.center;
            Some(Point3::new(x, y, z))
        };
        let src = |i: usize| own.get(i).map(|n| n.center);
        self.buffers.solve(matches, src, reference, config)
    }
}
