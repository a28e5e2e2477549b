//! Edges by the published rule (DESIGN §3).
//!
//! Radius `r = |b| / 2` (walls use [`WALL_RADIUS_M`]); objects `i` and `j` are connected when
//! `|o_i − o_j| < 2 · max(r_i, r_j)`. Floors take no object–object edges: each object instead
//! links to its nearest floor node. Ceilings take no edges at all.

use super::{LabelClasses, SceneGraph};

/// Default edge capacity (a 64-node indoor graph has ≈ 150–300 edges).
pub const DEFAULT_EDGES: usize = 512;

/// Radius used for walls, metres: their boxes span the room and would connect everything.
pub const WALL_RADIUS_M: f32 = 0.1;

/// An undirected edge between two node indices, `a < b`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Edge {
    /// Smaller node index.
    pub a: u16,
    /// Larger node index.
    pub b: u16,
    /// Distance between the two centers, metres.
    pub length: f32,
}

/// Why edges could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum EdgeError {
    /// The graph has more edges than the capacity `E`.
    CapacityExceeded {
        /// The edge capacity.
        capacity: usize,
    },
}

impl core::fmt::Display for EdgeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::CapacityExceeded { capacity } => {
                write!(f, "more edges than the capacity of {capacity}")
            }
        }
    }
}

impl core::error::Error for EdgeError {}

/// The edges of one scene graph, sorted by `(a, b)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edges<const E: usize = DEFAULT_EDGES> {
    edges: heapless::Vec<Edge, E>,
}

impl<const E: usize> Default for Edges<E> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const E: usize> Edges<E> {
    /// No edges.
    pub const fn new() -> Self {
        Self { edges: heapless::Vec::new() }
    }

    /// Builds the edges of `graph` by the published rule.
    pub fn build<const N: usize>(
        graph: &SceneGraph<N>,
        classes: &LabelClasses,
    ) -> Result<Self, EdgeError> {
        let mut edges = Self::new();
        edges.rebuild(graph, classes)?;
        Ok(edges)
    }

    /// [`build`](Self::build) in place (a 512-edge set is 4 KB: no copy on a small stack).
    /// On error the edges are empty.
    pub fn rebuild<const N: usize>(
        &mut self,
        graph: &SceneGraph<N>,
        classes: &LabelClasses,
    ) -> Result<(), EdgeError> {
        let nodes = graph.nodes();
        let edges = &mut self.edges;
        edges.clear();
        let outcome = Self::collect::<N>(nodes, classes, edges);
        if outcome.is_err() {
            edges.clear();
        }
        outcome
    }

    fn collect<const N: usize>(
        nodes: &[crate::graph::Node],
        classes: &LabelClasses,
        edges: &mut heapless::Vec<Edge, E>,
    ) -> Result<(), EdgeError> {
        let mut push = |a: usize, b: usize| {
            let length = (nodes[a].center - nodes[b].center).norm();
            // Node indices fit u16: a graph holds at most u16::MAX + 1 addressable nodes.
            let edge = Edge { a: a.min(b) as u16, b: a.max(b) as u16, length };
            edges.push(edge).map_err(|_| EdgeError::CapacityExceeded { capacity: E })
        };
        // Each node's class looked up once, not once per pair: the class lists are searched
        // linearly, which cost a third of the edge step on a 40-node graph.
        let mut objects: heapless::Vec<(usize, f32), N> = heapless::Vec::new();
        let mut floors: heapless::Vec<usize, N> = heapless::Vec::new();
        for (i, n) in nodes.iter().enumerate() {
            // A graph holds at most N nodes, so neither list can overflow.
            if classes.is_floor(n.label) {
                let _ = floors.push(i);
            } else if !classes.is_ceiling(n.label) {
                let radius =
                    if classes.is_wall(n.label) { WALL_RADIUS_M } else { n.half_diagonal() };
                let _ = objects.push((i, radius));
            }
        }

        for (at, &(i, ri)) in objects.iter().enumerate() {
            let ni = &nodes[i];
            for &(j, rj) in objects.iter().skip(at + 1) {
                if (ni.center - nodes[j].center).norm() < 2.0 * ri.max(rj) {
                    push(i, j)?;
                }
            }
            // Nearest floor node; ties go to the lower index.
            let nearest_floor = floors
                .iter()
                .map(|&f| (f, (nodes[f].center - ni.center).norm_squared()))
                .fold(None, |best: Option<(usize, f32)>, (f, d)| match best {
                    Some((_, bd)) if bd <= d => best,
                    _ => Some((f, d)),
                });
            if let Some((f, _)) = nearest_floor {
                push(i, f)?;
            }
        }
        edges.sort_unstable_by_key(|e: &Edge| (e.a, e.b));
        Ok(())
    }

    /// All edges, sorted by `(a, b)`.
    pub fn as_slice(&self) -> &[Edge] {
        &self.edges
    }

    /// Number of edges.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// True when there is no edge.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// Neighbours of node index `i` with the edge length, in increasing neighbour index.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.edges.iter().filter_map(move |e| {
            if usize::from(e.a) == i {
                Some((usize::from(e.b), e.length))
            } else if usize::from(e.b) == i {
                Some((usize::from(e.a), e.length))
            } else {
                None
            }
        })
    }

    /// Number of neighbours of node index `i`.
    pub fn degree(&self, i: usize) -> usize {
        self.neighbours(i).count()
    }
}
