//! Weighted closed-form rigid alignment: SVD (Arun/Umeyama) for SE(3), the 2-D cross-covariance
//! for 4-DoF.

use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use super::{Correspondences, MIN_CORRESPONDENCES, Model, PoseError, Transform};

/// Singular-value ratio below which SE(3) points count as collinear.
const COLLINEAR_RATIO: f32 = 1e-5;
/// Weighted xy spread (m²) below which 4-DoF points count as one vertical line.
const MIN_XY_SPREAD_M2: f32 = 1e-10;

/// The rotation by `yaw` radians about +z.
pub fn yaw_rotation(yaw: f32) -> Rotation3<f32> {
    let (s, c) = (libm::sinf(yaw), libm::cosf(yaw));
    Rotation3::from_matrix_unchecked(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
}

/// The transform minimising `Σ w_i |q_i − (R p_i + t)|²` over `model`.
///
/// `weights[i] ≥ 0` weighs pair `i`; pairs with weight 0 are ignored. SE(3) is reflection-safe
/// (the determinant is forced to +1).
pub fn solve_weighted(
    model: Model,
    pairs: &Correspondences<'_>,
    weights: &[f32],
) -> Result<Transform, PoseError> {
    pairs.validate()?;
    solve_validated(model, pairs, weights)
}

/// [`solve_weighted`] of pairs that already passed [`Correspondences::validate`] (GNC solves
/// the same pairs every iteration): the weights are still checked, in the same pass that
/// sums them and the weighted centroids (the sums in the same order as one pass each, so the
/// same bits).
pub(crate) fn solve_validated(
    model: Model,
    pairs: &Correspondences<'_>,
    weights: &[f32],
) -> Result<Transform, PoseError> {
    let n = pairs.len();
    if weights.len() != n {
        return Err(PoseError::LengthMismatch { src: n, reference: weights.len() });
    }
    let (mut usable, mut total) = (0usize, 0.0f32);
    let (mut src_sum, mut ref_sum) = (Vector3::zeros(), Vector3::zeros());
    for (index, ((p, q), &w)) in pairs.src.iter().zip(pairs.reference).zip(weights).enumerate() {
        if !w.is_finite() || w < 0.0 {
            return Err(PoseError::NonFinite { index });
        }
        usable += usize::from(w > 0.0);
        total += w;
        src_sum += p.coords * w;
        ref_sum += q.coords * w;
    }
    if usable < MIN_CORRESPONDENCES {
        return Err(PoseError::TooFewCorrespondences { usable });
    }
    let (src_mean, ref_mean) = (src_sum / total, ref_sum / total);
    let centred = pairs.src.iter().zip(pairs.reference).zip(weights).filter(|(_, w)| **w > 0.0);

    let rotation = match model {
        Model::Se3 => {
            let mut h = Matrix3::zeros();
            for ((p, q), &w) in centred {
                h += (p.coords - src_mean) * (q.coords - ref_mean).transpose() * w;
            }
            rotation_from_cross_covariance(&h)?
        }
        Model::FourDof => {
            let (mut cos_sum, mut sin_sum, mut spread) = (0.0f32, 0.0f32, 0.0f32);
            for ((p, q), &w) in centred {
                let (a, b) = (p.coords - src_mean, q.coords - ref_mean);
                cos_sum += w * (a.x * b.x + a.y * b.y);
                sin_sum += w * (a.x * b.y - a.y * b.x);
                spread += w * (a.x * a.x + a.y * a.y);
            }
            if spread / total < MIN_XY_SPREAD_M2 || (cos_sum == 0.0 && sin_sum == 0.0) {
                return Err(PoseError::Degenerate);
            }
            yaw_rotation(libm::atan2f(sin_sum, cos_sum))
        }
    };
    let translation = ref_mean - rotation * src_mean;
    Ok(Transform::from_parts(Translation3::from(translation), rotation))
}

/// `R = V · diag(1, 1, det(V Uᵀ)) · Uᵀ` from `H = U Σ Vᵀ`.
fn rotation_from_cross_covariance(h: &Matrix3<f32>) -> Result<Rotation3<f32>, PoseError> {
    let svd = h.try_svd(true, true, f32::EPSILON, 1000).ok_or(PoseError::SolverFailed)?;
    let (u, v_t) = (svd.u.ok_or(PoseError::SolverFailed)?, svd.v_t.ok_or(PoseError::SolverFailed)?);
    let s = svd.singular_values;
    let (mut sorted, mut smallest) = ([s[0], s[1], s[2]], 0);
    for i in 1..3 {
        if s[i] < s[smallest] {
            smallest = i;
        }
    }
    sorted.sort_unstable_by(|a, b| b.total_cmp(a));
    if sorted[0].is_nan() || sorted[0] <= 0.0 || sorted[1] <= COLLINEAR_RATIO * sorted[0] {
        return Err(PoseError::Degenerate);
    }
    let v = v_t.transpose();
    let mut d = Matrix3::identity();
    if (v * u.transpose()).determinant() < 0.0 {
        d[(smallest, smallest)] = -1.0;
    }
    Ok(Rotation3::from_matrix_unchecked(v * d * u.transpose()))
}
