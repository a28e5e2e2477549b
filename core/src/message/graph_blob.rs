//! A scene graph as a postcard blob: how the mapping module hands its graph to the registration
//! on a companion board (and how the firmware simulation is fed). Untrusted input: decoding
//! checks the version, every length and every node, and never panics.
//!
//! ```text
//! version u8 | count varint | count × (id varint, label varint, center 3×f32, extent 3×f32)
//! ```
//!
//! Covariances are not carried: the coarse path does not use them.

use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::graph::{GraphError, Node, SceneGraph};

/// Version byte of the blob layout.
pub const GRAPH_BLOB_VERSION: u8 = 1;

/// One node as stored, metres, the agent's map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
struct NodeWire {
    id: u16,
    label: u16,
    center: [f32; 3],
    extent: [f32; 3],
}

/// Largest blob of an `n`-node graph, bytes.
pub const fn graph_blob_max_len(n: usize) -> usize {
    1 + 3 + n * NodeWire::POSTCARD_MAX_SIZE
}

/// Why a blob could not be written or read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GraphBlobError {
    /// The output buffer is too small.
    BufferTooSmall,
    /// Another layout version.
    Version(u8),
    /// Truncated or malformed bytes.
    Malformed,
    /// Bytes after the last node.
    TrailingBytes,
    /// The nodes do not make a valid graph of this capacity.
    Graph(GraphError),
}

impl core::fmt::Display for GraphBlobError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::BufferTooSmall => f.write_str("graph blob: output buffer too small"),
            Self::Version(v) => write!(f, "graph blob: version {v}, expected {GRAPH_BLOB_VERSION}"),
            Self::Malformed => f.write_str("graph blob: truncated or malformed"),
            Self::TrailingBytes => f.write_str("graph blob: bytes after the last node"),
            Self::Graph(e) => write!(f, "graph blob: {e}"),
        }
    }
}

impl core::error::Error for GraphBlobError {}

/// Writes `graph` into `out`; the blob is the returned prefix.
pub fn write_graph_blob<'b, const N: usize>(
    graph: &SceneGraph<N>,
    out: &'b mut [u8],
) -> Result<&'b [u8], GraphBlobError> {
    let nodes = graph.nodes();
    let count = u16::try_from(nodes.len()).map_err(|_| GraphBlobError::BufferTooSmall)?;
    let mut used = postcard::to_slice(&(GRAPH_BLOB_VERSION, count), out)
        .map_err(|_| GraphBlobError::BufferTooSmall)?
        .len();
    for node in nodes {
        let c = node.center;
        let e = node.extent;
        let wire = NodeWire {
            id: node.id,
            label: node.label,
            center: [c.x, c.y, c.z],
            extent: [e.x, e.y, e.z],
        };
        let rest = out.get_mut(used..).ok_or(GraphBlobError::BufferTooSmall)?;
        used += postcard::to_slice(&wire, rest).map_err(|_| GraphBlobError::BufferTooSmall)?.len();
    }
    out.get(..used).ok_or(GraphBlobError::BufferTooSmall)
}

/// Reads a blob into a validated graph of capacity `N`.
pub fn read_graph_blob<const N: usize>(bytes: &[u8]) -> Result<SceneGraph<N>, GraphBlobError> {
    let mut graph = SceneGraph::new();
    read_graph_blob_into(bytes, &mut graph)?;
    Ok(graph)
}

/// [`read_graph_blob`] into `graph`, in place (no copy of the graph on a small stack). On
/// error `graph` is empty.
pub fn read_graph_blob_into<const N: usize>(
    bytes: &[u8],
    graph: &mut SceneGraph<N>,
) -> Result<(), GraphBlobError> {
    *graph = SceneGraph::new();
    let outcome = fill_graph(bytes, graph);
    if outcome.is_err() {
        *graph = SceneGraph::new();
    }
    outcome
}

fn fill_graph<const N: usize>(
    bytes: &[u8],
    graph: &mut SceneGraph<N>,
) -> Result<(), GraphBlobError> {
    let ((version, count), mut rest) =
        postcard::take_from_bytes::<(u8, u16)>(bytes).map_err(|_| GraphBlobError::Malformed)?;
    if version != GRAPH_BLOB_VERSION {
        return Err(GraphBlobError::Version(version));
    }
    if usize::from(count) > N {
        return Err(GraphBlobError::Graph(GraphError::CapacityExceeded { capacity: N }));
    }
    for _ in 0..count {
        let (wire, after) =
            postcard::take_from_bytes::<NodeWire>(rest).map_err(|_| GraphBlobError::Malformed)?;
        let [cx, cy, cz] = wire.center;
        let [ex, ey, ez] = wire.extent;
        let node = Node::new(
            wire.id,
            wire.label,
            nalgebra::Point3::new(cx, cy, cz),
            nalgebra::Vector3::new(ex, ey, ez),
        );
        graph.push(node).map_err(GraphBlobError::Graph)?;
        rest = after;
    }
    if !rest.is_empty() {
        return Err(GraphBlobError::TrailingBytes);
    }
    Ok(())
}
