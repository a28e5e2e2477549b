//! Pose from correspondences (DESIGN §5): weighted closed-form solvers and GNC-TLS.
//!
//! A correspondence pairs a source point `p` (source map frame) with a reference point `q`
//! (reference map frame); the solvers find `T_ref_src` with `q ≈ R p + t`.

mod boxes;
mod closed_form;
mod gnc;
mod residual;

pub use boxes::{
    BoxMatch, BoxPose, BoxPoseConfig, LabelledBox, MAX_REFINED, OrientedBox,
    inliers as box_inliers, register_boxes, register_boxes_in_maps,
};
pub use closed_form::{solve_weighted, yaw_rotation};
pub use gnc::{GncConfig, GncResult, gnc_tls};
pub use residual::{MAHALANOBIS_FLOOR_M, Residual};

use nalgebra::{Matrix3, Point3};

/// `T_ref_src`: maps a source-frame point into the reference frame, `p_ref = R p_src + t`.
pub type Transform = nalgebra::IsometryMatrix3<f32>;

/// Fewest correspondences with positive weight a solve accepts.
pub const MIN_CORRESPONDENCES: usize = 3;

/// Which transforms the solvers search over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Model {
    /// Yaw about z plus a 3-D translation: roll and pitch are fixed by gravity (DESIGN §2).
    #[default]
    FourDof,
    /// Full rotation plus translation.
    Se3,
}

/// Per-pair point covariances `(Σ_src in the source frame, Σ_ref in the reference frame)`, m².
pub type CovariancePairs<'a> = (&'a [Matrix3<f32>], &'a [Matrix3<f32>]);

/// Paired points, and optionally their point covariances, for the pose solvers.
#[derive(Debug, Clone, Copy)]
pub struct Correspondences<'a> {
    /// Source points, metres, source frame.
    pub src: &'a [Point3<f32>],
    /// Reference points, metres, reference frame; `reference[i]` pairs with `src[i]`.
    pub reference: &'a [Point3<f32>],
    /// Per-pair covariances for Mahalanobis residuals.
    pub covariances: Option<CovariancePairs<'a>>,
    /// Per-pair noise bounds, metres (each finite and > 0): pair `i` is an inlier when its
    /// residual is below `bounds[i]` instead of the one bound of [`GncConfig`], and it weighs
    /// `(c̄ / bounds[i])²` in the solves (heteroscedastic TLS). `None`: one bound for all.
    pub bounds: Option<&'a [f32]>,
}

impl<'a> Correspondences<'a> {
    /// Pairs without covariances.
    pub fn new(src: &'a [Point3<f32>], reference: &'a [Point3<f32>]) -> Self {
        Self { src, reference, covariances: None, bounds: None }
    }

    /// The same pairs with per-pair noise bounds (see [`Self::bounds`]).
    pub fn with_bounds(self, bounds: &'a [f32]) -> Self {
        Self { bounds: Some(bounds), ..self }
    }

    /// Number of pairs (the shorter of the two lists; [`Self::validate`] rejects a mismatch).
    pub fn len(&self) -> usize {
        self.src.len().min(self.reference.len())
    }

    /// True when there is no pair.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks lengths agree and every value is finite.
    pub fn validate(&self) -> Result<(), PoseError> {
        let (n, m) = (self.src.len(), self.reference.len());
        if n != m {
            return Err(PoseError::LengthMismatch { src: n, reference: m });
        }
        if let Some((cs, cr)) = self.covariances {
            if cs.len() != n || cr.len() != n {
                return Err(PoseError::LengthMismatch { src: cs.len(), reference: cr.len() });
            }
            let bad = cs
                .iter()
                .zip(cr)
                .position(|(a, b)| !a.iter().chain(b.iter()).all(|v| v.is_finite()));
            if let Some(index) = bad {
                return Err(PoseError::NonFinite { index });
            }
        }
        if let Some(bounds) = self.bounds {
            if bounds.len() != n {
                return Err(PoseError::LengthMismatch { src: n, reference: bounds.len() });
            }
            if let Some(index) = bounds.iter().position(|b| !(b.is_finite() && *b > 0.0)) {
                return Err(PoseError::NonFinite { index });
            }
        }
        let bad = self
            .src
            .iter()
            .zip(self.reference)
            .position(|(p, q)| !p.iter().chain(q.iter()).all(|v| v.is_finite()));
        match bad {
            Some(index) => Err(PoseError::NonFinite { index }),
            None => Ok(()),
        }
    }
}

/// Why no pose could be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PoseError {
    /// Source and reference lists (or their covariance or weight lists) differ in length.
    LengthMismatch {
        /// Length of the source-side list.
        src: usize,
        /// Length of the reference-side list.
        reference: usize,
    },
    /// Fewer than [`MIN_CORRESPONDENCES`] correspondences with positive weight.
    TooFewCorrespondences {
        /// How many were usable.
        usable: usize,
    },
    /// The points do not fix the transform: collinear for SE(3), one vertical line for 4-DoF.
    Degenerate,
    /// Correspondence `index` has a NaN or infinite value, a weight is negative or not finite,
    /// or a per-pair bound is not finite and positive.
    NonFinite {
        /// Index of the first bad pair.
        index: usize,
    },
    /// A scratch buffer is shorter than the number of correspondences.
    ScratchTooSmall {
        /// Length needed.
        needed: usize,
        /// Length given.
        given: usize,
    },
    /// The noise bound or another setting is not a positive finite number.
    InvalidConfig,
    /// The SVD did not converge.
    SolverFailed,
}

impl core::fmt::Display for PoseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::LengthMismatch { src, reference } => {
                write!(f, "{src} source items but {reference} reference items")
            }
            Self::TooFewCorrespondences { usable } => write!(
                f,
                "{usable} usable correspondences, at least {MIN_CORRESPONDENCES} are needed"
            ),
            Self::Degenerate => f.write_str("points are degenerate (collinear or coincident)"),
            Self::NonFinite { index } => write!(f, "correspondence {index} is not finite"),
            Self::ScratchTooSmall { needed, given } => {
                write!(f, "scratch buffer holds {given}, {needed} needed")
            }
            Self::InvalidConfig => f.write_str("noise bound must be a positive finite number"),
            Self::SolverFailed => f.write_str("SVD did not converge"),
        }
    }
}

impl core::error::Error for PoseError {}
