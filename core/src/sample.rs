//! A small hand-laid office (8 × 6 m) seen by two agents: the fixture of the demo, the
//! firmware, the benchmarks and the tests, so none of them needs files or a heap. The office
//! floor ([`office_floor_reference`], [`office_floor_source`]) adds an east wing (a second
//! 8 × 6 m room through a door) for views of about 40 nodes, the size the device budgets are
//! stated for.
//!
//! The reference agent saw the part of the room with `x > 2 m`, the source agent the part with
//! `x < 5.6 m`; the overlap holds the middle desks, the meeting table and its chairs. The source
//! view is renumbered, its centers jittered by up to 3 cm, and expressed in its own map frame,
//! which [`office_t_ref_src`] maps into the reference frame.

use nalgebra::{Point3, Translation3, Vector3};

use crate::graph::{GraphError, Node, SceneGraph};
use crate::pose::{Transform, yaw_rotation};

/// Label names of the sample, by label id.
pub const OFFICE_LABELS: [&str; 13] = [
    "floor",
    "wall",
    "ceiling",
    "table",
    "chair",
    "monitor",
    "desk",
    "cabinet",
    "shelf",
    "sofa",
    "lamp",
    "plant",
    "trash can",
];

/// Yaw of the ground-truth `T_ref_src`, radians.
pub const OFFICE_YAW_RAD: f32 = 0.7;
/// Translation of the ground-truth `T_ref_src`, metres.
pub const OFFICE_TRANSLATION_M: [f32; 3] = [2.0, -3.0, 0.1];

/// `(id, label, center, extent)` of a hand-laid object, reference frame, metres.
type Object = (u16, u16, [f32; 3], [f32; 3]);

/// Every object of the office, in the reference frame.
const OFFICE: [Object; 30] = [
    (1, 0, [4.0, 3.0, 0.0], [8.0, 6.0, 0.05]),
    (2, 2, [4.0, 3.0, 2.8], [8.0, 6.0, 0.05]),
    (3, 1, [4.0, 0.0, 1.4], [8.0, 0.1, 2.8]),
    (4, 1, [4.0, 6.0, 1.4], [8.0, 0.1, 2.8]),
    (5, 1, [0.0, 3.0, 1.4], [6.0, 0.1, 2.8]),
    (6, 1, [8.0, 3.0, 1.4], [6.0, 0.1, 2.8]),
    (10, 6, [1.0, 0.5, 0.37], [1.6, 0.8, 0.75]),
    (11, 6, [3.0, 0.5, 0.37], [1.6, 0.8, 0.75]),
    (12, 6, [5.0, 0.5, 0.37], [1.4, 0.7, 0.75]),
    (20, 5, [1.0, 0.35, 0.98], [0.6, 0.2, 0.45]),
    (21, 5, [3.2, 0.35, 0.98], [0.55, 0.2, 0.4]),
    (22, 5, [4.8, 0.4, 0.98], [0.7, 0.2, 0.5]),
    (30, 4, [1.1, 1.3, 0.45], [0.6, 0.6, 0.9]),
    (31, 4, [2.8, 1.4, 0.45], [0.55, 0.55, 0.95]),
    (32, 4, [5.2, 1.2, 0.45], [0.65, 0.6, 1.0]),
    (40, 3, [4.5, 4.0, 0.37], [2.0, 1.0, 0.75]),
    (41, 4, [3.3, 4.0, 0.45], [0.5, 0.5, 0.85]),
    (42, 4, [5.7, 4.1, 0.45], [0.5, 0.5, 0.85]),
    (43, 4, [4.2, 3.2, 0.45], [0.5, 0.5, 0.85]),
    (44, 4, [4.9, 4.8, 0.45], [0.5, 0.5, 0.85]),
    (45, 11, [3.0, 5.6, 0.5], [0.4, 0.4, 0.9]),
    (50, 7, [7.7, 0.5, 0.6], [0.8, 0.5, 1.2]),
    (51, 8, [0.25, 4.5, 1.0], [1.2, 0.4, 2.0]),
    (52, 8, [7.8, 5.0, 1.0], [1.2, 0.4, 2.0]),
    (53, 7, [2.2, 5.7, 0.45], [0.9, 0.45, 0.9]),
    (60, 9, [1.5, 5.4, 0.4], [2.0, 0.9, 0.8]),
    (61, 10, [0.5, 5.6, 0.8], [0.4, 0.4, 1.6]),
    (62, 11, [7.5, 2.5, 0.5], [0.5, 0.5, 1.0]),
    (63, 12, [6.5, 0.3, 0.3], [0.3, 0.3, 0.4]),
    (64, 10, [4.1, 5.7, 0.8], [0.35, 0.35, 1.5]),
];

/// The objects of the east wing (x from 8 to 16 m), reference frame: an open
/// work area with two desk rows, a lounge corner and storage.
const WING: [Object; 24] = [
    (70, 0, [12.0, 3.0, 0.0], [8.0, 6.0, 0.05]),
    (71, 2, [12.0, 3.0, 2.8], [8.0, 6.0, 0.05]),
    (72, 1, [12.0, 0.0, 1.4], [8.0, 0.1, 2.8]),
    (73, 1, [12.0, 6.0, 1.4], [8.0, 0.1, 2.8]),
    (74, 1, [16.0, 3.0, 1.4], [6.0, 0.1, 2.8]),
    (75, 6, [9.6, 2.0, 0.37], [1.6, 0.8, 0.75]),
    (76, 6, [11.4, 2.0, 0.37], [1.6, 0.8, 0.75]),
    (77, 6, [13.3, 2.1, 0.37], [1.4, 0.7, 0.75]),
    (78, 5, [9.6, 1.75, 0.98], [0.6, 0.2, 0.45]),
    (79, 5, [11.5, 1.8, 0.98], [0.55, 0.2, 0.4]),
    (80, 5, [13.2, 1.85, 0.98], [0.7, 0.2, 0.5]),
    (81, 4, [9.5, 2.8, 0.45], [0.6, 0.6, 0.9]),
    (82, 4, [11.3, 2.9, 0.45], [0.55, 0.55, 0.95]),
    (83, 4, [13.4, 2.7, 0.45], [0.65, 0.6, 1.0]),
    (84, 6, [10.2, 4.4, 0.37], [1.8, 0.8, 0.75]),
    (85, 4, [10.0, 3.6, 0.45], [0.5, 0.5, 0.85]),
    (86, 5, [10.3, 4.7, 0.98], [0.6, 0.2, 0.45]),
    (87, 9, [14.6, 4.9, 0.4], [2.0, 0.9, 0.8]),
    (88, 3, [14.4, 3.9, 0.25], [1.0, 0.6, 0.5]),
    (89, 11, [15.6, 0.4, 0.5], [0.45, 0.45, 1.1]),
    (90, 8, [15.7, 2.2, 1.0], [0.4, 1.2, 2.0]),
    (91, 7, [12.2, 5.7, 0.6], [1.0, 0.5, 1.2]),
    (92, 10, [13.1, 5.6, 0.8], [0.4, 0.4, 1.6]),
    (93, 12, [8.5, 0.3, 0.3], [0.3, 0.3, 0.4]),
];

/// Id offset of the source agent's renumbered nodes.
pub const SOURCE_ID_OFFSET: u16 = 100;

/// The ground truth `T_ref_src` of the sample pair.
pub fn office_t_ref_src() -> Transform {
    let [x, y, z] = OFFICE_TRANSLATION_M;
    Transform::from_parts(Translation3::new(x, y, z), yaw_rotation(OFFICE_YAW_RAD))
}

/// The reference agent's view (objects with `x > 2 m`, plus the room's floor, walls, ceiling).
pub fn office_reference<const N: usize>() -> Result<SceneGraph<N>, GraphError> {
    reference_view(&[&OFFICE], 2.0)
}

/// The source agent's view (objects with `x < 5.6 m`), renumbered, jittered and expressed in
/// the source map frame: `p_src = T_ref_src⁻¹ p_ref`.
pub fn office_source<const N: usize>() -> Result<SceneGraph<N>, GraphError> {
    source_view(&[&OFFICE], 5.6)
}

/// The office floor as the reference agent saw it: objects with `x > 3.5 m` (the office's
/// east half and the whole wing) and both rooms' structure: 42 nodes, 40 once the ceilings are
/// dropped.
pub fn office_floor_reference<const N: usize>() -> Result<SceneGraph<N>, GraphError> {
    reference_view(&[&OFFICE, &WING], 3.5)
}

/// The office floor as the source agent saw it: objects with `x < 10.5 m` (the office and the
/// wing's west part) and both rooms' structure, 42 nodes (40 without ceilings), renumbered,
/// jittered and in the source frame — the same [`office_t_ref_src`] as the office.
pub fn office_floor_source<const N: usize>() -> Result<SceneGraph<N>, GraphError> {
    source_view(&[&OFFICE, &WING], 10.5)
}

/// Room structure (floor, wall, ceiling: labels 0–2) and the objects with `x > min_x`.
fn reference_view<const N: usize>(
    rooms: &[&[Object]],
    min_x: f32,
) -> Result<SceneGraph<N>, GraphError> {
    let mut graph = SceneGraph::new();
    let objects = rooms.iter().flat_map(|r| r.iter());
    for &(id, label, c, e) in objects.filter(|o| o.1 <= 2 || o.2[0] > min_x) {
        graph.push(Node::new(id, label, Point3::from(c), Vector3::from(e)))?;
    }
    Ok(graph)
}

/// Room structure and the objects with `x < max_x`, renumbered, jittered, in the source frame.
fn source_view<const N: usize>(
    rooms: &[&[Object]],
    max_x: f32,
) -> Result<SceneGraph<N>, GraphError> {
    let to_source = office_t_ref_src().inverse();
    let mut graph = SceneGraph::new();
    let objects = rooms.iter().flat_map(|r| r.iter()).enumerate();
    for (n, &(id, label, c, e)) in objects.filter(|(_, o)| o.1 <= 2 || o.2[0] < max_x) {
        // A fixed, deterministic jitter of up to ±3 cm per axis.
        let jitter = |axis: usize| ((n * 7 + axis * 13) % 7) as f32 * 0.01 - 0.03;
        let seen = Point3::new(c[0] + jitter(0), c[1] + jitter(1), c[2] + jitter(2) * 0.5);
        let node = Node::new(id + SOURCE_ID_OFFSET, label, to_source * seen, Vector3::from(e));
        graph.push(node)?;
    }
    Ok(graph)
}

/// Why a sample graph could not be relabelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RelabelError {
    /// A sample label (index into [`OFFICE_LABELS`]) is not in the label table.
    UnknownLabel(u16),
    /// The graph refused a node.
    Graph(GraphError),
}

impl core::fmt::Display for RelabelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::UnknownLabel(l) => write!(f, "sample label {l} is not in the label table"),
            Self::Graph(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for RelabelError {}

/// A sample graph with its [`OFFICE_LABELS`] indices replaced by the ids of the same names in
/// a label table (what the learned encoder reads).
pub fn relabel<const N: usize>(
    graph: &SceneGraph<N>,
    names: &sgreg_weights::LabelNames<'_>,
) -> Result<SceneGraph<N>, RelabelError> {
    let mut out = SceneGraph::new();
    for node in graph.nodes() {
        let unknown = RelabelError::UnknownLabel(node.label);
        let name = OFFICE_LABELS.get(usize::from(node.label)).ok_or(unknown)?;
        let label = names.id_of(name).ok_or(unknown)?;
        out.push(Node { label, ..*node }).map_err(RelabelError::Graph)?;
    }
    Ok(out)
}
