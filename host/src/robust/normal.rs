//! Surface normals by PCA: the eigenvector of the smallest eigenvalue of a neighbourhood's
//! covariance, in closed form.
//!
//! Written here rather than with nalgebra's `SymmetricEigen`: that general iterative solver
//! was about a tenth of the dense registration's time for one 3 × 3 matrix per point, where
//! the closed form (trigonometric eigenvalues, then a cross product of two rows of
//! `A − λI`) costs a few square roots.

use nalgebra::{Matrix3, Point3, Vector3};

/// Unit normal of `points` (the eigenvector of the smallest eigenvalue of their covariance;
/// its sign is arbitrary). +z for fewer than three points or no spread at all.
///
/// One pass: sums of the offsets from the first point and of their outer products, the
/// covariance from those (the offsets span centimetres, so nothing cancels in f64).
pub fn normal_of(mut points: impl Iterator<Item = Point3<f64>>) -> Vector3<f64> {
    let Some(origin) = points.next() else { return Vector3::z() };
    let (mut count, mut sum, mut outer) = (1usize, Vector3::zeros(), Matrix3::zeros());
    for p in points {
        let d = p - origin;
        count += 1;
        sum += d;
        outer += d * d.transpose();
    }
    if count < 3 {
        return Vector3::z();
    }
    let cov = outer - sum * sum.transpose() / count as f64;
    smallest_eigenvector(&cov).unwrap_or_else(Vector3::z)
}

/// Unit eigenvector of the smallest eigenvalue of the symmetric `a` (only its upper triangle
/// is read); `None` when `a` is zero or not finite.
pub fn smallest_eigenvector(a: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let (a00, a01, a02, a11, a12, a22) =
        (a[(0, 0)], a[(0, 1)], a[(0, 2)], a[(1, 1)], a[(1, 2)], a[(2, 2)]);
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let (b00, b11, b22) = (a00 - q, a11 - q, a22 - q);
    let p = ((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0).sqrt();
    if !(p.is_finite() && q.is_finite()) {
        return None;
    }
    let smallest = if p == 0.0 {
        // A multiple of the identity (or zero): every direction is an eigenvector.
        q
    } else {
        // det(B) / 2 with B = (A − qI) / p, in [−1, 1] up to rounding.
        let det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
            + a02 * (a01 * a12 - b11 * a02);
        let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
    };
    // The eigenvector is orthogonal to every row of A − λI: the longest cross product of two
    // rows is the best conditioned.
    let rows = [
        Vector3::new(a00 - smallest, a01, a02),
        Vector3::new(a01, a11 - smallest, a12),
        Vector3::new(a02, a12, a22 - smallest),
    ];
    let crosses = [rows[0].cross(&rows[1]), rows[0].cross(&rows[2]), rows[1].cross(&rows[2])];
    let best = crosses.iter().max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    let length = best.norm();
    if length > 0.0 && length.is_finite() {
        return Some(best / length);
    }
    // Rank ≤ 1 (all rows parallel: the two smallest eigenvalues are equal): any direction
    // orthogonal to the non-zero row; along the smallest diagonal when A − λI is zero.
    let row = rows.iter().max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    if row.norm_squared() == 0.0 {
        let diagonal = [a00, a11, a22];
        let axis = (0..3).min_by(|&i, &j| diagonal[i].total_cmp(&diagonal[j]))?;
        return Some(Vector3::ith(axis, 1.0));
    }
    let other =
        if row.x.abs() < row.y.abs().max(row.z.abs()) { Vector3::x() } else { Vector3::y() };
    Some(row.cross(&other).normalize())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Rotation3, SymmetricEigen};

    use super::*;

    /// The eigenvector of the smallest eigenvalue by nalgebra's iterative solver.
    fn reference(a: &Matrix3<f64>) -> (Vector3<f64>, f64, f64) {
        let eigen = SymmetricEigen::new(*a);
        let mut order = [0, 1, 2];
        order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
        let v = eigen.eigenvectors.column(order[0]).into_owned();
        (v, eigen.eigenvalues[order[0]], eigen.eigenvalues[order[1]])
    }

    #[test]
    fn matches_the_iterative_solver_on_rotated_spectra() {
        // Spectra like a surface patch (one small eigenvalue), a line and a blob, rotated.
        let spectra =
            [[1e-3, 2e-3, 1e-6], [5e-3, 1e-7, 3e-7], [1.0, 2.0, 3.0], [4e-4, 4.5e-4, 5e-5]];
        for (k, spectrum) in spectra.iter().enumerate() {
            for step in 0..20 {
                let angle = 0.37 * step as f64 + 0.1 * k as f64;
                let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, angle.sin(), 0.3));
                let rotation = Rotation3::from_axis_angle(&axis, angle);
                let d = Matrix3::from_diagonal(&Vector3::from(*spectrum));
                let a = rotation.matrix() * d * rotation.matrix().transpose();
                let got = smallest_eigenvector(&a).unwrap();
                let (want, l0, l1) = reference(&a);
                let gap = (l1 - l0) / spectrum.iter().copied().fold(0.0, f64::max);
                // The error of any solver grows as the two smallest eigenvalues meet.
                let tolerance = 1e-12 / gap.max(1e-6);
                assert!((got.dot(&want).abs() - 1.0).abs() < tolerance, "{spectrum:?} {step}");
                assert!((got.norm() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn degenerate_matrices_still_give_a_unit_vector() {
        let cases = [
            Matrix3::zeros(),
            Matrix3::identity() * 2.0,
            Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)),
            Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 1.0)),
        ];
        for a in &cases {
            let v = smallest_eigenvector(a).unwrap();
            assert!((v.norm() - 1.0).abs() < 1e-12, "{a}");
            // An eigenvector of the smallest eigenvalue: A v = λ_min v.
            let (_, l0, _) = reference(a);
            assert!((a * v - v * l0).norm() < 1e-12, "{a} {v}");
        }
        assert!(smallest_eigenvector(&Matrix3::from_element(f64::NAN)).is_none());
    }

    #[test]
    fn a_tilted_plane_has_its_normal() {
        let n = Vector3::new(0.2, -0.3, 0.93).normalize();
        let (u, v) =
            (n.cross(&Vector3::x()).normalize(), n.cross(&Vector3::x()).normalize().cross(&n));
        let points: Vec<Point3<f64>> = (0..49)
            .map(|i| {
                Point3::from(u * (i % 7) as f64 * 0.05 + v * (i / 7) as f64 * 0.05)
                    + Vector3::new(3.0, 1.0, 0.5)
            })
            .collect();
        let got = normal_of(points.iter().copied());
        assert!(got.dot(&n).abs() > 1.0 - 1e-12, "{got}");
        assert_eq!(normal_of(points[..2].iter().copied()), Vector3::z());
    }
}
