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
use crate::pose::{GncConfig, GncResult, PoseError};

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
