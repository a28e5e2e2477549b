//! The run the firmware performs, shared with the host build so both compute the same thing:
//! coarse registration of the core's sample office.

use sgreg_core::coarse::{CoarseConfig, CoarseError, CoarseWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses, SceneGraph};
use sgreg_core::sample::{OFFICE_LABELS, office_reference, office_source};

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
}

/// Registers the sample source view onto the reference view.
pub fn run(workspace: &mut CoarseWorkspace<NODES, MATCHES>) -> Result<Summary, CoarseError> {
    let classes = LabelClasses::from_vocabulary(&OFFICE_LABELS, &ClassNames::DEFAULT);
    let src: SceneGraph<NODES> = office_source()?;
    let reference: SceneGraph<NODES> = office_reference()?;
    let result = workspace.register(&src, &reference, &classes, &CoarseConfig::default())?;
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
    })
}

fn libm_atan2(y: f32, x: f32) -> f32 {
    // The core's nalgebra is built on libm; f32::atan2 is not available without std.
    nalgebra::RealField::atan2(y, x)
}
