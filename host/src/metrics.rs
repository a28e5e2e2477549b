//! Pose error metrics as published (DESIGN §8), computed in `f64`.

use sgreg_core::pose::Transform;

/// Relative rotation error, degrees: `arccos((tr(R_estᵀ R_gt) − 1) / 2)`.
///
/// Evaluated as `2·asin(|R_est − R_gt|_F / √8)`, which is the same angle but stays accurate
/// near zero where the arccos form loses all its digits.
pub fn rre_deg(estimate: &Transform, truth: &Transform) -> f64 {
    let (a, b) = (estimate.rotation.matrix(), truth.rotation.matrix());
    let frobenius: f64 =
        a.iter().zip(b.iter()).map(|(x, y)| f64::from(x - y).powi(2)).sum::<f64>().sqrt();
    (2.0 * (frobenius / 8f64.sqrt()).clamp(-1.0, 1.0).asin()).to_degrees()
}

/// Relative translation error, metres: `|t_est − t_gt|`.
pub fn rte_m(estimate: &Transform, truth: &Transform) -> f64 {
    let (a, b) = (estimate.translation.vector, truth.translation.vector);
    a.iter().zip(b.iter()).map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2)).sum::<f64>().sqrt()
}

/// Two-agent success (DESIGN §8): RTE < 0.2 m and RRE < 5°.
pub fn is_success(rre_deg: f64, rte_m: f64) -> bool {
    rre_deg < 5.0 && rte_m < 0.2
}

#[cfg(test)]
mod tests {
    use super::*;
    use sgreg_core::pose::yaw_rotation;

    #[test]
    fn rre_of_a_known_yaw_difference() {
        let a = Transform::from_parts(Default::default(), yaw_rotation(0.0));
        let b = Transform::from_parts(Default::default(), yaw_rotation(10f32.to_radians()));
        assert!((rre_deg(&a, &b) - 10.0).abs() < 1e-4);
        assert_eq!(rre_deg(&a, &a), 0.0);
    }

    #[test]
    fn rte_of_a_known_offset() {
        let a = Transform::identity();
        let b = Transform::translation(3.0, 4.0, 0.0);
        assert!((rte_m(&a, &b) - 5.0).abs() < 1e-12);
        assert!(!is_success(0.0, 5.0) && is_success(1.0, 0.1));
    }
}
