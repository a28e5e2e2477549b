//! The device's workspace: this agent's own graph against a remote agent's coarse message.
//!
//! Only the own graph is held and encoded; the remote features and centers are read from the
//! [`RemoteNode`]s the message delivered, where they already are. This is what a 64-node
//! registration fits in on a 128 KiB board.

use nalgebra::Point3;

use super::prepared::{PoseBuffers, PreparedGraph};
use super::{CoarseConfig, CoarseError};
use crate::encode::{EncodeError, EncoderState, Feature, TripletRow, feature_scores_by};
use crate::graph::triplets::DEFAULT_TRIPLETS_PER_NODE;
use crate::graph::{GraphError, LabelClasses, SceneGraph};
use crate::matching::{Match, match_nodes_into};
use crate::message::RemoteNode;
use crate::pose::GncResult;

/// Neighbour-term cache entries of the device workspace's encoder: its triplet buffer is
/// lent by the score matrix (which matching needs only after encoding), and the 15 KB that
/// saves buy 20 more entries than [`crate::encode::NEIGHBOUR_CACHE`] (40-node floor scene: 74
/// misses for 73 first uses, against 98 with 12 entries).
pub const REMOTE_NEIGHBOUR_CACHE: usize = 32;

/// f32 values of the score matrix lent as the encoder's triplet buffer.
const TRIPLET_BUFFER_VALUES: usize = DEFAULT_TRIPLETS_PER_NODE * 3 * crate::encode::QKV;

/// Buffers of a registration of an own graph of up to `N` nodes onto up to `N` received
/// remote nodes, with up to `M` matches. `N` must be at least 62, so that the `N × N` score
/// matrix holds the encoder's triplet buffer (20 × 192 values).
#[derive(Debug, Clone)]
pub struct RemoteWorkspace<const N: usize, const M: usize> {
    own: PreparedGraph<N>,
    buffers: PoseBuffers<N, M>,
    encoder: EncoderState<N, DEFAULT_TRIPLETS_PER_NODE, REMOTE_NEIGHBOUR_CACHE>,
    /// Positions in the remote node list of its complete nodes, in match-index order.
    complete: heapless::Vec<u16, N>,
    /// Node matches of the last [`Self::match_remote`] (kept here, not moved on the stack).
    matches: heapless::Vec<Match, M>,
}

impl<const N: usize, const M: usize> Default for RemoteWorkspace<N, M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize> RemoteWorkspace<N, M> {
    /// The score matrix holds the triplet buffer (checked when the workspace is built).
    const LENDS_TRIPLET_BUFFER: () = assert!(
        N * N >= TRIPLET_BUFFER_VALUES,
        "RemoteWorkspace needs N >= 62: its score matrix lends the encoder's triplet buffer"
    );

    /// Empty buffers.
    pub const fn new() -> Self {
        let () = Self::LENDS_TRIPLET_BUFFER;
        Self {
            own: PreparedGraph::new(),
            buffers: PoseBuffers::new(),
            encoder: EncoderState::new(),
            complete: heapless::Vec::new(),
            matches: heapless::Vec::new(),
        }
    }

    /// Registers `own` (the source) onto the remote nodes a coarse message delivered (the
    /// reference): [`prepare_own`](Self::prepare_own) on a copy of `own`,
    /// [`encode_own`](Self::encode_own), [`match_remote`](Self::match_remote) and
    /// [`solve_remote`](Self::solve_remote). Incomplete remote nodes are skipped; the matches
    /// and their inlier flags are then [`Self::matches`] and [`Self::inliers`].
    pub fn register(
        &mut self,
        own: &SceneGraph<N>,
        remote: &[RemoteNode],
        classes: &LabelClasses,
        model: &sgreg_weights::Model<'_>,
        config: &CoarseConfig,
    ) -> Result<GncResult, CoarseError> {
        self.own.prepare(own, classes)?;
        self.encode_own(model)?;
        self.match_remote(remote, config)?;
        self.solve_remote(remote, config)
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
        let storage = self.buffers.scores.lend_storage();
        let rows: &mut [TripletRow] = storage
            .get_mut(..TRIPLET_BUFFER_VALUES)
            .and_then(|lent| bytemuck::try_cast_slice_mut(lent).ok())
            .ok_or(EncodeError::TripletBuffer { rows: 0, needed: DEFAULT_TRIPLETS_PER_NODE })?;
        self.own.encode_with_rows(model, &mut self.encoder, rows)
    }

    /// The own graph as prepared and its features.
    pub fn own(&self) -> &PreparedGraph<N> {
        &self.own
    }

    /// Dual softmax and mutual top-k between the own features and those of the complete nodes
    /// of `remote` (into [`Self::matches`]; a match's reference index counts complete nodes
    /// only); the number of matches.
    pub fn match_remote(
        &mut self,
        remote: &[RemoteNode],
        config: &CoarseConfig,
    ) -> Result<usize, CoarseError> {
        self.matches.clear();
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
        match_nodes_into(&mut self.buffers.scores, &config.matching, &mut self.matches)?;
        Ok(self.matches.len())
    }

    /// GNC-TLS on the own and remote centers of [`Self::matches`] (`remote` as given to
    /// [`Self::match_remote`]).
    pub fn solve_remote(
        &mut self,
        remote: &[RemoteNode],
        config: &CoarseConfig,
    ) -> Result<GncResult, CoarseError> {
        let own = self.own.graph().nodes();
        let complete = &self.complete;
        let reference = |j: usize| {
            let node = remote.get(usize::from(*complete.get(j)?))?;
            let [x, y, z] = node.center;
            Some((Point3::new(x, y, z), node.footprint))
        };
        let src = |i: usize| own.get(i).map(|n| (n.center, n.footprint()));
        self.buffers.solve(&self.matches, src, reference, config)
    }

    /// Node matches of the last [`Self::match_remote`]: own node index, complete-remote index.
    pub fn matches(&self) -> &[Match] {
        &self.matches
    }

    /// Whether each of [`Self::matches`] is an inlier of the last [`Self::solve_remote`].
    pub fn inliers(&self) -> &[bool] {
        self.buffers.inliers()
    }
}
