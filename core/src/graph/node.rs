//! One object instance of a scene graph.

use nalgebra::{Matrix3, Point3, Vector3};

/// One node: an object instance seen by the mapping system, in its agent's map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// The mapping system's instance id (travels on the wire as `u16`).
    pub id: u16,
    /// Label id into the label table shared by both agents.
    pub label: u16,
    /// Center of the node's points after 2 cm voxelisation, metres, map frame.
    pub center: Point3<f32>,
    /// Yaw-aligned bounding-box size (length, width, height), metres, all ≥ 0.
    pub extent: Vector3<f32>,
    /// Covariance of the node's points about `center`, m², map frame; `None` when unknown.
    pub covariance: Option<Matrix3<f32>>,
    /// Yaw of the box's first side (`extent.x`) about +z, radians, map frame; `None` when
    /// unknown. With it, coarse registration solves the pose from the matched boxes
    /// ([`register_boxes`](crate::pose::register_boxes)) instead of the centers alone.
    pub yaw: Option<f32>,
}

/// What makes a node invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NodeError {
    /// The center has a NaN or infinite coordinate.
    NonFiniteCenter,
    /// The extent has a NaN or infinite value.
    NonFiniteExtent,
    /// An extent is below zero.
    NegativeExtent,
    /// The yaw is NaN or infinite.
    NonFiniteYaw,
    /// The covariance has a NaN or infinite entry.
    NonFiniteCovariance,
    /// The covariance is not symmetric or has a negative variance on its diagonal.
    InvalidCovariance,
}

impl core::fmt::Display for NodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::NonFiniteCenter => "center is not finite",
            Self::NonFiniteExtent => "extent is not finite",
            Self::NegativeExtent => "extent is negative",
            Self::NonFiniteYaw => "yaw is not finite",
            Self::NonFiniteCovariance => "covariance is not finite",
            Self::InvalidCovariance => "covariance is not symmetric with non-negative variances",
        })
    }
}

impl core::error::Error for NodeError {}

impl Node {
    /// A node without covariance or yaw.
    pub fn new(id: u16, label: u16, center: Point3<f32>, extent: Vector3<f32>) -> Self {
        Self { id, label, center, extent, covariance: None, yaw: None }
    }

    /// The same node with its box yaw, radians.
    pub fn with_yaw(self, yaw: f32) -> Self {
        Self { yaw: Some(yaw), ..self }
    }

    /// Horizontal box size (length, width), metres: what the coarse message carries of the box
    /// and what [`CenterBounds`](crate::coarse::CenterBounds) compares.
    pub fn footprint(&self) -> [f32; 2] {
        [self.extent.x, self.extent.y]
    }

    /// Half the box diagonal, metres: the published node radius `r = |b| / 2`.
    pub fn half_diagonal(&self) -> f32 {
        0.5 * self.extent.norm()
    }

    /// Checks every value is usable.
    pub fn validate(&self) -> Result<(), NodeError> {
        if !self.center.iter().all(|v| v.is_finite()) {
            return Err(NodeError::NonFiniteCenter);
        }
        if !self.extent.iter().all(|v| v.is_finite()) {
            return Err(NodeError::NonFiniteExtent);
        }
        if self.extent.iter().any(|&v| v < 0.0) {
            return Err(NodeError::NegativeExtent);
        }
        if self.yaw.is_some_and(|yaw| !yaw.is_finite()) {
            return Err(NodeError::NonFiniteYaw);
        }
        if let Some(cov) = &self.covariance {
            if !cov.iter().all(|v| v.is_finite()) {
                return Err(NodeError::NonFiniteCovariance);
            }
            let scale = cov.abs().max().max(f32::MIN_POSITIVE);
            let asymmetric = (cov - cov.transpose()).abs().max() > 1e-4 * scale;
            if asymmetric || (0..3).any(|d| cov[(d, d)] < 0.0) {
                return Err(NodeError::InvalidCovariance);
            }
        }
        Ok(())
    }
}
