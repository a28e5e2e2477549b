//! The scene graph (DESIGN §3): validated nodes, the published edge rule and deterministic
//! triplets.
//!
//! ```text
//! SceneGraph<N> ──edges::build──► Edges<E> ──triplets::build──► Triplets<N, K>
//! ```

mod classes;
pub mod edges;
mod node;
pub mod triplets;

pub use classes::{ClassNames, LabelClasses, MAX_CLASS_LABELS};
pub use edges::{Edge, EdgeError, Edges};
pub use node::{Node, NodeError};
pub use triplets::{Triplet, TripletGeometry, Triplets};

/// Default node capacity of a scene graph on the device.
pub const DEFAULT_NODES: usize = 64;

/// Why a scene graph could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GraphError {
    /// The node at `index` (in input order) is invalid.
    InvalidNode {
        /// Position of the node in the input.
        index: usize,
        /// What is wrong with it.
        reason: NodeError,
    },
    /// Two nodes share the same id.
    DuplicateId {
        /// The repeated id.
        id: u16,
    },
    /// More nodes than the graph's capacity `N`.
    CapacityExceeded {
        /// The graph's capacity.
        capacity: usize,
    },
}

impl core::fmt::Display for GraphError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::InvalidNode { index, reason } => write!(f, "node {index}: {reason}"),
            Self::DuplicateId { id } => write!(f, "duplicate node id {id}"),
            Self::CapacityExceeded { capacity } => {
                write!(f, "more nodes than the graph capacity of {capacity}")
            }
        }
    }
}

impl core::error::Error for GraphError {}

/// A scene graph of at most `N` validated nodes, in insertion order.
///
/// Node *indices* (positions in [`SceneGraph::nodes`]) are what edges, triplets and matches
/// refer to; node *ids* are the mapping system's names for them and travel on the wire.
#[derive(Debug, PartialEq)]
pub struct SceneGraph<const N: usize = DEFAULT_NODES> {
    nodes: heapless::Vec<Node, N>,
}

impl<const N: usize> Clone for SceneGraph<N> {
    fn clone(&self) -> Self {
        let mut graph = Self::new();
        graph.clone_from(self);
        graph
    }

    /// In place: the derived version builds a whole copy on the stack first (4 KB for 64
    /// nodes), too much for a small stack.
    fn clone_from(&mut self, source: &Self) {
        self.nodes.clear();
        // Same capacity: every node fits.
        let _ = self.nodes.extend_from_slice(&source.nodes);
    }
}

impl<const N: usize> Default for SceneGraph<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> SceneGraph<N> {
    /// An empty graph.
    pub const fn new() -> Self {
        Self { nodes: heapless::Vec::new() }
    }

    /// Builds a graph from `nodes`, validating every one.
    pub fn from_nodes(nodes: &[Node]) -> Result<Self, GraphError> {
        let mut graph = Self::new();
        for node in nodes {
            graph.push(*node)?;
        }
        Ok(graph)
    }

    /// Adds one node after validating it and checking its id is new.
    pub fn push(&mut self, node: Node) -> Result<(), GraphError> {
        let index = self.nodes.len();
        node.validate().map_err(|reason| GraphError::InvalidNode { index, reason })?;
        if self.nodes.iter().any(|n| n.id == node.id) {
            return Err(GraphError::DuplicateId { id: node.id });
        }
        self.nodes.push(node).map_err(|_| GraphError::CapacityExceeded { capacity: N })
    }

    /// Removes every node whose label is in `labels` (DESIGN §3: ceilings are dropped).
    /// Returns how many were removed. Order of the remaining nodes is kept.
    pub fn drop_labels(&mut self, labels: &[u16]) -> usize {
        let before = self.nodes.len();
        self.nodes.retain(|n| !labels.contains(&n.label));
        before - self.nodes.len()
    }

    /// The nodes, indexed by node index.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the graph has no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Node index of the node with this id.
    pub fn index_of(&self, id: u16) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == id)
    }
}
