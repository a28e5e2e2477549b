//! Coarse registration on the device: both graphs → edges → triplets → descriptors → node
//! matches → GNC-TLS on the matched centers → `T_ref_src`.
//!
//! Everything lives in a caller-owned workspace (put it in a `static` on firmware), so a run
//! needs a few kilobytes of stack and no heap: [`CoarseWorkspace`] holds both graphs (the host,
//! the tests); [`RemoteWorkspace`] holds only the agent's own graph and matches it against a
//! remote agent's coarse message, whose features arrive ready (the device).

mod prepared;
mod remote;
mod workspace;

pub use prepared::PreparedGraph;
pub use remote::RemoteWorkspace;
pub use workspace::CoarseWorkspace;

use crate::encode::EncodeError;
use crate::graph::{EdgeError, GraphError};
use crate::matching::{DescriptorScoreConfig, Match, MatrixError, NodeMatchConfig, TopKError};
use crate::pose::{BoxPoseConfig, GncConfig, GncResult, PoseError};

/// Settings of every stage: the published defaults, plus sgreg's per-match center bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CoarseConfig {
    /// Dual softmax + mutual top-k.
    pub matching: NodeMatchConfig,
    /// Descriptor distance → score.
    pub descriptor: DescriptorScoreConfig,
    /// Robust pose from matched centers (noise bound 0.5 m).
    pub gnc: GncConfig,
    /// Per-match noise bounds from the two boxes; `None`: GNC's one bound for every match (as
    /// published).
    pub center_bounds: Option<CenterBounds>,
    /// The pose from the matched boxes when every matched node has a box yaw (both graphs held
    /// locally: [`CoarseWorkspace`]; the coarse message carries no yaw, so
    /// [`RemoteWorkspace`] always solves on centers); `None`: always GNC on the centers.
    pub box_pose: Option<BoxPoseConfig>,
}

impl Default for CoarseConfig {
    fn default() -> Self {
        Self {
            matching: NodeMatchConfig::default(),
            descriptor: DescriptorScoreConfig::default(),
            gnc: GncConfig::default(),
            center_bounds: Some(CenterBounds::default()),
            box_pose: Some(BoxPoseConfig::default()),
        }
    }
}

/// The bound of a match whose boxes are unknown or absurd, metres: it weighs ~10⁻⁷ of a
/// 0.5 m match and is an inlier only within a kilometre.
pub const LOOSEST_BOUND_M: f32 = 1000.0;

/// How far apart two matched centers may be, from how much their boxes disagree.
///
/// An object seen whole by both agents has the same box and center in both maps; one cut by
/// the edge of a map (or seen from one side) has a smaller box and a center shifted by up to
/// half of what is missing. The bound of a match is `base_m + per_extent_gap · |f_s − f_r|`
/// over the horizontal box sides `f` (length and width, sorted: they may swap with yaw; the
/// height added nothing). Chosen on the training scenes (scene0000–0003): with ground-truth
/// node matches the pairs registered to RMSE < 0.2 m went from 41 / 46 (one 0.5 m bound) to
/// 43 / 46 (44 with the height too), and with the learned matches from 38 to 40 / 46 (39 with
/// the height).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CenterBounds {
    /// Bound of a match whose boxes agree, metres.
    pub base_m: f32,
    /// Metres of bound per metre of extent disagreement.
    pub per_extent_gap: f32,
}

impl Default for CenterBounds {
    fn default() -> Self {
        Self { base_m: 0.1, per_extent_gap: 2.0 }
    }
}

impl CenterBounds {
    /// The bound of a match between nodes of horizontal box sizes `src_footprint` and
    /// `ref_footprint` (metres, the length and width of
    /// [`Node::extent`](crate::graph::Node::extent)), metres, compared at the 4 cm the coarse
    /// message carries them in. Non-finite sizes give [`LOOSEST_BOUND_M`].
    pub fn bound(&self, src_footprint: [f32; 2], ref_footprint: [f32; 2]) -> f32 {
        if !src_footprint.iter().chain(&ref_footprint).all(|v| v.is_finite()) {
            return LOOSEST_BOUND_M;
        }
        // Both sides at the message's resolution, so a device that received the remote
        // footprint and a host that holds both graphs bound a match alike.
        let sorted = |f: [f32; 2]| {
            let [a, b] = f.map(crate::message::wire::footprint_as_sent);
            if a >= b { [a, b] } else { [b, a] }
        };
        let (s, r) = (sorted(src_footprint), sorted(ref_footprint));
        let gap2: f32 = s.iter().zip(&r).map(|(a, b)| (a - b) * (a - b)).sum();
        let bound = self.base_m + self.per_extent_gap * libm::sqrtf(gap2);
        if bound.is_finite() { bound.min(LOOSEST_BOUND_M) } else { LOOSEST_BOUND_M }
    }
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
