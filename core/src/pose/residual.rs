//! Residuals of one correspondence under a transform.

use nalgebra::Matrix3;

use super::{Correspondences, Transform};

/// Isotropic floor added to the combined covariance, metres (as a standard deviation): keeps
/// the Mahalanobis form of flat or tiny objects finite.
pub const MAHALANOBIS_FLOOR_M: f32 = 0.05;

/// Which distance GNC measures residuals with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Residual {
    /// `|q − (R p + t)|`, metres.
    #[default]
    Euclidean,
    /// Shape-normalised Mahalanobis distance, metres: `sqrt(eᵀ Σ̂⁻¹ e)` with
    /// `Σ = R Σ_p Rᵀ + Σ_q + f² I` (`f` = [`MAHALANOBIS_FLOOR_M`]) scaled to a mean variance of
    /// 1, so an error along the long axis of a large object costs less than one across it.
    /// Falls back to Euclidean for pairs without covariances.
    Mahalanobis,
}

impl Residual {
    /// Residual of pair `i` under `t`, metres.
    pub(crate) fn of(self, pairs: &Correspondences<'_>, t: &Transform, i: usize) -> f32 {
        let (Some(p), Some(q)) = (pairs.src.get(i), pairs.reference.get(i)) else {
            return f32::INFINITY;
        };
        let e = q - t.transform_point(p);
        let covariances = match (self, pairs.covariances) {
            (Self::Mahalanobis, Some((cs, cr))) => cs.get(i).zip(cr.get(i)),
            _ => None,
        };
        let Some((sigma_p, sigma_q)) = covariances else {
            return e.norm();
        };
        let r = t.rotation.matrix();
        let floor = MAHALANOBIS_FLOOR_M * MAHALANOBIS_FLOOR_M;
        let sigma = r * sigma_p * r.transpose() + sigma_q + Matrix3::identity() * floor;
        let scale = sigma.trace() / 3.0;
        match (sigma / scale).try_inverse() {
            Some(information) if scale > 0.0 => {
                libm::sqrtf((e.transpose() * information * e)[0].max(0.0))
            }
            _ => e.norm(),
        }
    }
}
