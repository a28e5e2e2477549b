//! The run the firmware performs, shared with the host build so both compute the same thing:
//! coarse registration of the core's sample office with the learned int8 encoder and the
//! shipped weights.

use sgreg_core::coarse::{CoarseConfig, CoarseError, CoarseWorkspace};
use sgreg_core::graph::{ClassNames, GraphError, LabelClasses};
use sgreg_core::sample::{RelabelError, office_reference, office_source, relabel};

/// Node capacity on the device: the sample has 30 objects.
pub const NODES: usize = 32;
/// Match capacity (mutual top-3).
pub const MATCHES: usize = 3 * NODES;

/// What the firmware reports: the pose and the bits of its first row, for bit-exact comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Node matches found.
    pub matches: usize,
    /// GNC inliers among them.
    pub inliers: usize,
    /// Estimated yaw, radians.
    pub yaw_rad: f32,
    /// Estimated translation, metres.
    pub translation_m: [f32; 3],
    /// Every entry of the estimated 3×4 `[R | t]`, as raw f32 bits (row-major).
    pub pose_bits: [u32; 12],
    /// FNV-1a over every int8 feature value and scale bits of both graphs (golden vector).
    pub feature_hash: u32,
}

/// Why the scenario failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScenarioError {
    /// The weights do not parse.
    Weights(sgreg_weights::FormatError),
    /// A sample label is not in the label table.
    Sample(RelabelError),
    /// Registration failed.
    Coarse(CoarseError),
}

impl core::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Weights(e) => write!(f, "weights: {e}"),
            Self::Sample(e) => write!(f, "{e}"),
            Self::Coarse(e) => write!(f, "{e}"),
        }
    }
}

impl From<CoarseError> for ScenarioError {
    fn from(e: CoarseError) -> Self {
        Self::Coarse(e)
    }
}

impl From<GraphError> for ScenarioError {
    fn from(e: GraphError) -> Self {
        Self::Coarse(CoarseError::Graph(e))
    }
}

/// Registers the sample source view onto the reference view.
pub fn run(workspace: &mut CoarseWorkspace<NODES, MATCHES>) -> Result<Summary, ScenarioError> {
    let model = sgreg_weights::shipped().map_err(ScenarioError::Weights)?;
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let src = relabel(&office_source::<NODES>()?, &model.names).map_err(ScenarioError::Sample)?;
    let reference =
        relabel(&office_reference::<NODES>()?, &model.names).map_err(ScenarioError::Sample)?;
    let config = CoarseConfig::default();
    workspace.prepare(&src, &reference, &classes)?;
    let matches = workspace.match_nodes_learned(&model, &config)?;
    let mut feature_hash = 0x811c_9dc5u32;
    for feature in workspace.features().iter().flat_map(|side| side.iter()) {
        let bytes =
            feature.values.iter().map(|&v| v as u8).chain(feature.scale.to_bits().to_le_bytes());
        for b in bytes {
            feature_hash = (feature_hash ^ u32::from(b)).wrapping_mul(0x0100_0193);
        }
    }
    let result = workspace.solve(matches, &config)?;
    let t = result.pose.transform;
    let (r, v) = (t.rotation.matrix(), t.translation.vector);
    let mut pose_bits = [0u32; 12];
    for (i, bits) in pose_bits.iter_mut().enumerate() {
        let (row, col) = (i / 4, i % 4);
        *bits = if col < 3 { r[(row, col)] } else { v[row] }.to_bits();
    }
    Ok(Summary {
        matches: result.matches.len(),
        inliers: result.pose.inlier_count,
        yaw_rad: libm_atan2(r[(1, 0)], r[(0, 0)]),
        translation_m: [v.x, v.y, v.z],
        pose_bits,
        feature_hash,
    })
}

fn libm_atan2(y: f32, x: f32) -> f32 {
    // The core's nalgebra is built on libm; f32::atan2 is not available without std.
    nalgebra::RealField::atan2(y, x)
}
