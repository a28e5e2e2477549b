//! The run the firmware performs, shared with the host build so both compute the same thing.
//!
//! A companion board holds its own scene graph (a postcard blob from its mapping module) and
//! receives the reference agent's coarse message as radio frames. It decodes the blob, applies
//! the frames to a remote map, encodes its own graph with the shipped int8 weights, matches it
//! against the received features and solves the pose with GNC on the matched centers. Both
//! inputs are written by `build.rs`.

use core::fmt::Write;

use sgreg_core::coarse::{CoarseConfig, CoarseError, RemoteWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses};
use sgreg_core::message::{
    GraphBlobError, MessageError, RemoteMap, ReplayGuard, read_graph_blob_into, weights_tag,
};

/// Node capacity on the device (graphs of up to 64 nodes).
pub const NODES: usize = 64;
/// Match capacity (mutual top-3).
pub const MATCHES: usize = 3 * NODES;

/// One registration the firmware runs: its own graph as the mapping module hands it over (a
/// postcard blob) and the reference agent's coarse message as ESP-NOW v1 frames, each behind a
/// little-endian u16 length. `build.rs` writes both from [`sgreg_core::sample`].
#[derive(Debug, Clone, Copy)]
pub struct Scene {
    /// `office` or `floor`.
    pub name: &'static str,
    /// The own graph blob.
    pub own_graph: &'static [u8],
    /// The received frames.
    pub frames: &'static [u8],
}

macro_rules! scene {
    ($name:literal) => {
        Scene {
            name: $name,
            own_graph: include_bytes!(concat!(env!("OUT_DIR"), "/own_graph-", $name, ".bin")),
            frames: include_bytes!(concat!(env!("OUT_DIR"), "/frames-", $name, ".bin")),
        }
    };
}

/// The sample office: 24 own nodes (ceilings dropped) against 23 received.
pub const OFFICE: Scene = scene!("office");
/// The office floor (office + east wing): 40 own nodes against 40 received, the size the
/// device budgets are stated for.
pub const FLOOR: Scene = scene!("floor");
/// Every scene, in the order the firmware runs them.
pub const SCENES: [Scene; 2] = [OFFICE, FLOOR];

/// The stages the firmware times, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Parsing the weights and decoding the own graph blob.
    Setup,
    /// Checking the frames and applying them to the remote map.
    Receive,
    /// Edges, triplets and the int8 encoder over the own graph.
    Encode,
    /// Scores, dual softmax and mutual top-3 against the received features.
    Match,
    /// GNC-TLS on the matched centers.
    Pose,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 5] = [Self::Setup, Self::Receive, Self::Encode, Self::Match, Self::Pose];

    /// Lower-case name, as reported.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Setup => "setup",
            Self::Receive => "receive",
            Self::Encode => "encode",
            Self::Match => "match",
            Self::Pose => "pose",
        }
    }
}

/// What the run produced; [`write_summary`] prints it the same way on both builds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Nodes of the own graph as encoded (ceilings dropped).
    pub own_nodes: usize,
    /// Complete remote nodes received.
    pub remote_nodes: usize,
    /// Frames received.
    pub frames: usize,
    /// Node matches found.
    pub matches: usize,
    /// GNC inliers among them.
    pub inliers: usize,
    /// Every entry of the estimated 3×4 `[R | t]` (`T_ref_src`), as raw f32 bits, row-major.
    pub pose_bits: [u32; 12],
    /// FNV-1a over the own graph's int8 features and scale bits (golden vector).
    pub feature_hash: u32,
}

/// Why the run failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScenarioError {
    /// The weights do not parse.
    Weights(sgreg_weights::FormatError),
    /// The own graph blob is invalid.
    Graph(GraphBlobError),
    /// The frame container is truncated.
    Frames,
    /// A frame was refused.
    Message(MessageError),
    /// Registration failed.
    Coarse(CoarseError),
}

impl core::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Graph(e) => write!(f, "{e}"),
            Self::Frames => f.write_str("frames: truncated container"),
            Self::Message(e) => write!(f, "frame: {e}"),
            Self::Coarse(e) => write!(f, "{e}"),
        }
    }
}

/// The length-prefixed frames of `container`.
pub fn frames(container: &[u8]) -> impl Iterator<Item = Result<&[u8], ScenarioError>> {
    let mut rest = container;
    core::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        let Some((len, after)) = rest.split_first_chunk::<2>() else {
            rest = &[];
            return Some(Err(ScenarioError::Frames));
        };
        let len = usize::from(u16::from_le_bytes(*len));
        let Some((frame, after)) = after.split_at_checked(len) else {
            rest = &[];
            return Some(Err(ScenarioError::Frames));
        };
        rest = after;
        Some(Ok(frame))
    })
}

/// Runs the registration, calling `mark` at the end of each [`Stage`].
///
/// The large state — the workspace (which holds the own graph, decoded into it in place) and
/// the remote map — is the caller's (on the firmware, statics in .bss), so the stack holds only
/// what the stages need.
pub fn run(
    scene: &Scene,
    workspace: &mut RemoteWorkspace<NODES, MATCHES>,
    remote: &mut RemoteMap<NODES>,
    mut mark: impl FnMut(Stage),
) -> Result<Summary, ScenarioError> {
    let model = sgreg_weights::shipped().map_err(ScenarioError::Weights)?;
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    read_graph_blob_into(scene.own_graph, workspace.own_graph_mut())
        .map_err(ScenarioError::Graph)?;
    let config = CoarseConfig::default();
    mark(Stage::Setup);

    remote.reset(weights_tag(&model), None);
    let mut guard = ReplayGuard::<4>::new();
    let mut received = 0;
    for frame in frames(scene.frames) {
        remote.apply(frame?, None, &mut guard).map_err(ScenarioError::Message)?;
        received += 1;
    }
    mark(Stage::Receive);

    workspace.prepare_own(&classes).map_err(ScenarioError::Coarse)?;
    workspace.encode_own(&model).map_err(ScenarioError::Coarse)?;
    mark(Stage::Encode);
    let own_nodes = workspace.own().features().len();
    let matches = workspace.match_remote(remote.nodes(), &config).map_err(ScenarioError::Coarse)?;
    mark(Stage::Match);
    let pose = workspace.solve_remote(remote.nodes(), &config).map_err(ScenarioError::Coarse)?;
    mark(Stage::Pose);

    let mut feature_hash = 0x811c_9dc5u32;
    for feature in workspace.own().features() {
        let bytes =
            feature.values.iter().map(|&v| v as u8).chain(feature.scale.to_bits().to_le_bytes());
        for b in bytes {
            feature_hash = (feature_hash ^ u32::from(b)).wrapping_mul(0x0100_0193);
        }
    }
    let t = pose.transform;
    let (r, v) = (t.rotation.matrix(), t.translation.vector);
    let mut pose_bits = [0u32; 12];
    for (i, bits) in pose_bits.iter_mut().enumerate() {
        let (row, col) = (i / 4, i % 4);
        *bits = if col < 3 { r[(row, col)] } else { v[row] }.to_bits();
    }
    Ok(Summary {
        own_nodes,
        remote_nodes: remote.complete().count(),
        frames: received,
        matches,
        inliers: pose.inlier_count,
        pose_bits,
        feature_hash,
    })
}

/// The summary as `result …` lines, identical on the firmware and the host.
pub fn write_summary(out: &mut impl Write, s: &Summary) -> core::fmt::Result {
    writeln!(out, "result nodes {} remote {} frames {}", s.own_nodes, s.remote_nodes, s.frames)?;
    writeln!(out, "result matches {} inliers {}", s.matches, s.inliers)?;
    write!(out, "result pose_bits")?;
    for bits in s.pose_bits {
        write!(out, " {bits:08x}")?;
    }
    writeln!(out)?;
    writeln!(out, "result feature_hash {:08x}", s.feature_hash)
}
