//! Closed-form solvers and GNC-TLS.

mod common;

use common::*;
use proptest::prelude::*;
use sgreg_core::pose::{
    Correspondences, GncConfig, Model, PoseError, Residual, gnc_tls, solve_weighted,
};
use sgreg_core::{Matrix3, Point3};

/// The 4-DoF transform of `yaw` radians about +z, then translation `t` (metres).
fn yaw_transform(t: [f32; 3], yaw: f32) -> sgreg_core::pose::Transform {
    sgreg_core::pose::Transform::from_parts(
        nalgebra::Translation3::new(t[0], t[1], t[2]),
        sgreg_core::pose::yaw_rotation(yaw),
    )
}

fn apply(t: &sgreg_core::pose::Transform, points: &[Point3<f32>]) -> Vec<Point3<f32>> {
    points.iter().map(|p| t * p).collect()
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn se3_recovers_noise_free_transforms(t in any_se3(), src in room_points(20)) {
        let reference = apply(&t, &src);
        let estimate = solve_weighted(Model::Se3, &Correspondences::new(&src, &reference), &[1.0; 20]).unwrap();
        prop_assert!(rotation_error_deg(&estimate, &t) < 1e-3, "{}", rotation_error_deg(&estimate, &t));
        prop_assert!(translation_error_m(&estimate, &t) < 1e-4, "{}", translation_error_m(&estimate, &t));
    }

    #[test]
    fn four_dof_recovers_noise_free_transforms(t in any_four_dof(), src in room_points(20)) {
        let reference = apply(&t, &src);
        let estimate = solve_weighted(Model::FourDof, &Correspondences::new(&src, &reference), &[1.0; 20]).unwrap();
        prop_assert!(rotation_error_deg(&estimate, &t) < 1e-3);
        prop_assert!(translation_error_m(&estimate, &t) < 1e-4);
    }

    #[test]
    fn gnc_survives_70_percent_outliers(
        t in any_four_dof(),
        src in room_points(100),
        noise in prop::collection::vec((-1f32..1.0, -1f32..1.0, -1f32..1.0), 100),
        outliers in room_points(70),
        se3 in any::<bool>(),
    ) {
        // 30 inliers with 2 cm noise, 70 reference points uniform in the 10 m room.
        let mut reference = apply(&t, &src);
        for (q, n) in reference.iter_mut().zip(&noise).take(30) {
            *q += sgreg_core::Vector3::new(n.0, n.1, n.2) * 0.02;
        }
        let room_in_ref = apply(&t, &outliers);
        reference[30..].copy_from_slice(&room_in_ref);
        let model = if se3 { Model::Se3 } else { Model::FourDof };
        let config = GncConfig { noise_bound: 0.1, model, ..GncConfig::default() };
        let (mut w, mut inl) = ([0.0; 100], [false; 100]);
        let result = gnc_tls(&Correspondences::new(&src, &reference), &config, &mut w, &mut inl).unwrap();
        prop_assert!(rotation_error_deg(&result.transform, &t) < 1.0, "rre {}", rotation_error_deg(&result.transform, &t));
        prop_assert!(translation_error_m(&result.transform, &t) < 0.05, "rte {}", translation_error_m(&result.transform, &t));
        prop_assert!(inl[..30].iter().all(|&b| b));
    }
}

#[test]
fn gnc_returns_the_weights_of_its_last_solve() {
    // 12 inliers with a few mm of deterministic noise and 8 outliers; the transform GNC returns
    // must be the weighted solve of the weights it returns, whether it stops on convergence or
    // on its iteration limit (0, 1, 2 or 5 iterations).
    let t = yaw_transform([1.0, -2.0, 0.3], 0.7);
    let src: Vec<Point3<f32>> = (0..20)
        .map(|i| {
            let f = i as f32;
            Point3::new((f * 1.37).sin() * 4.0, (f * 0.71).cos() * 3.0, (f * 0.29).sin())
        })
        .collect();
    let mut reference = apply(&t, &src);
    for (i, q) in reference.iter_mut().enumerate() {
        let f = i as f32;
        *q += sgreg_core::Vector3::new((f * 3.1).sin(), (f * 2.3).cos(), (f * 1.7).sin()) * 0.004;
        if i >= 12 {
            *q += sgreg_core::Vector3::new(2.0 + f * 0.1, -1.5, 0.5);
        }
    }
    let pairs = Correspondences::new(&src, &reference);
    for max_iterations in [0, 1, 2, 5, 100] {
        let config = GncConfig {
            noise_bound: 0.1,
            max_iterations,
            model: Model::FourDof,
            ..GncConfig::default()
        };
        let (mut w, mut inl) = ([0.0; 20], [false; 20]);
        let result = gnc_tls(&pairs, &config, &mut w, &mut inl).unwrap();
        assert!(result.iterations <= max_iterations);
        let solved = solve_weighted(Model::FourDof, &pairs, &w).unwrap();
        assert_eq!(solved, result.transform, "max_iterations {max_iterations}");
        if max_iterations == 0 {
            assert!(w.iter().all(|&x| x == 1.0) && !result.converged);
        }
        if max_iterations == 100 {
            assert!(
                result.converged && inl[..12].iter().all(|&b| b) && !inl[12..].iter().any(|&b| b)
            );
        }
    }
}

#[test]
fn reflection_is_never_returned() {
    // A planar mirror-symmetric set: the unconstrained SVD solution would be a reflection.
    let src = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
        Point3::new(1.0, 1.0, 0.1),
    ];
    let reference: Vec<_> = src.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
    let t = solve_weighted(Model::Se3, &Correspondences::new(&src, &reference), &[1.0; 4]).unwrap();
    assert!((t.rotation.matrix().determinant() - 1.0).abs() < 1e-5);
}

#[test]
fn too_few_and_zero_weights_are_typed_errors() {
    let p = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0)];
    let pairs = Correspondences::new(&p[..2], &p[..2]);
    assert_eq!(
        solve_weighted(Model::Se3, &pairs, &[1.0; 2]),
        Err(PoseError::TooFewCorrespondences { usable: 2 })
    );
    let pairs = Correspondences::new(&p, &p);
    assert_eq!(
        solve_weighted(Model::FourDof, &pairs, &[1.0, 0.0, 1.0]),
        Err(PoseError::TooFewCorrespondences { usable: 2 })
    );
    assert_eq!(
        solve_weighted(Model::FourDof, &pairs, &[1.0, -1.0, 1.0]),
        Err(PoseError::NonFinite { index: 1 })
    );
    assert_eq!(
        solve_weighted(Model::FourDof, &pairs, &[1.0; 2]),
        Err(PoseError::LengthMismatch { src: 3, reference: 2 })
    );
}

#[test]
fn collinear_points_are_degenerate() {
    let line: Vec<_> = (0..10).map(|i| Point3::new(i as f32 * 0.5, i as f32 * 0.25, 1.0)).collect();
    let pairs = Correspondences::new(&line, &line);
    assert_eq!(solve_weighted(Model::Se3, &pairs, &[1.0; 10]), Err(PoseError::Degenerate));
    // A horizontal line still fixes yaw; a vertical one does not.
    assert!(solve_weighted(Model::FourDof, &pairs, &[1.0; 10]).is_ok());
    let vertical: Vec<_> = (0..10).map(|i| Point3::new(2.0, 3.0, i as f32)).collect();
    let pairs = Correspondences::new(&vertical, &vertical);
    assert_eq!(solve_weighted(Model::FourDof, &pairs, &[1.0; 10]), Err(PoseError::Degenerate));
}

#[test]
fn non_finite_input_is_rejected() {
    let mut p =
        vec![Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0)];
    let q = p.clone();
    p[2].y = f32::NAN;
    let (mut w, mut i) = ([0.0; 3], [false; 3]);
    assert_eq!(
        gnc_tls(&Correspondences::new(&p, &q), &GncConfig::default(), &mut w, &mut i),
        Err(PoseError::NonFinite { index: 2 })
    );
    p[2].y = 1.0;
    let bad = GncConfig { noise_bound: f32::NAN, ..GncConfig::default() };
    assert_eq!(
        gnc_tls(&Correspondences::new(&p, &q), &bad, &mut w, &mut i),
        Err(PoseError::InvalidConfig)
    );
    assert_eq!(
        gnc_tls(&Correspondences::new(&p, &q), &GncConfig::default(), &mut w[..2], &mut i),
        Err(PoseError::ScratchTooSmall { needed: 3, given: 2 })
    );
}

#[test]
fn gnc_reports_inlier_mask_and_ratio() {
    let t = four_dof(0.4, [1.0, 2.0, 0.0]);
    let src: Vec<_> = (0..10)
        .map(|i| Point3::new((i * 37 % 10) as f32, (i * 53 % 7) as f32, (i % 3) as f32))
        .collect();
    let mut reference = apply(&t, &src);
    reference[9] += sgreg_core::Vector3::new(5.0, 0.0, 0.0);
    reference[8] += sgreg_core::Vector3::new(0.0, -4.0, 1.0);
    let (mut w, mut inl) = ([0.0; 10], [false; 10]);
    let r =
        gnc_tls(&Correspondences::new(&src, &reference), &GncConfig::default(), &mut w, &mut inl)
            .unwrap();
    assert_eq!(r.inlier_count, 8);
    assert!((r.inlier_ratio - 0.8).abs() < 1e-6);
    assert_eq!(&inl[8..], &[false, false]);
    assert!(r.converged);
    assert!(translation_error_m(&r.transform, &t) < 1e-3);
}

#[test]
fn mahalanobis_forgives_error_along_an_elongated_object() {
    // The last pair is off by 0.5 m along x: an outlier for a 0.35 m Euclidean bound, but both
    // nodes are ≈ 4 m long along x, so the shape-normalised distance (≈ 0.29 m) is an inlier.
    let t = four_dof(0.3, [1.0, 0.0, 0.0]);
    let mut src: Vec<_> = (0..8)
        .map(|i| Point3::new((i % 4) as f32 * 2.0, (i / 4) as f32 * 3.0, (i % 3) as f32))
        .collect();
    src.push(Point3::new(3.0, 1.5, 1.0));
    let mut reference = apply(&t, &src);
    reference[8] += t.rotation * sgreg_core::Vector3::new(0.5, 0.0, 0.0);
    let small = Matrix3::from_diagonal(&sgreg_core::Vector3::new(0.01, 0.01, 0.01));
    let long = Matrix3::from_diagonal(&sgreg_core::Vector3::new(1.3, 0.01, 0.01));
    let long_in_ref = t.rotation.matrix() * long * t.rotation.matrix().transpose();
    let mut covs_src = [small; 9];
    let mut covs_ref = [small; 9];
    covs_src[8] = long;
    covs_ref[8] = long_in_ref;
    let mut pairs = Correspondences::new(&src, &reference);
    let (mut w, mut inl) = ([0.0; 9], [false; 9]);
    let euclid = GncConfig { noise_bound: 0.35, ..GncConfig::default() };
    gnc_tls(&pairs, &euclid, &mut w, &mut inl).unwrap();
    assert!(!inl[8] && inl[..8].iter().all(|&b| b));
    pairs.covariances = Some((&covs_src, &covs_ref));
    let maha = GncConfig { residual: Residual::Mahalanobis, ..euclid };
    gnc_tls(&pairs, &maha, &mut w, &mut inl).unwrap();
    assert!(inl.iter().all(|&b| b));
}

/// Eight exact pairs plus four whose centers moved by 0.3–0.6 m (partially seen objects): with
/// one 0.5 m bound GNC keeps the shifted ones and is pulled off; with per-pair bounds that
/// give the shifted pairs room (their boxes disagree) and the exact ones 0.1 m, it is not.
#[test]
fn per_pair_bounds_keep_loose_pairs_from_pulling_the_pose() {
    let t = yaw_transform([1.0, -2.0, 0.1], 0.4);
    let src: Vec<Point3<f32>> = (0..12)
        .map(|i| {
            let a = i as f32 * 0.52;
            Point3::new(3.0 * libm::cosf(a), 2.0 * libm::sinf(a), 0.3 * (i % 3) as f32)
        })
        .collect();
    let mut reference = apply(&t, &src);
    for (i, q) in reference.iter_mut().enumerate().skip(8) {
        *q += sgreg_core::Vector3::new(0.3 + 0.1 * (i - 8) as f32, 0.2, 0.0);
    }
    let config = GncConfig::default();
    let (mut w, mut inl) = ([0.0; 12], [false; 12]);
    let plain =
        gnc_tls(&Correspondences::new(&src, &reference), &config, &mut w, &mut inl).unwrap();
    let bounds = [[0.1; 8].as_slice(), &[1.2; 4]].concat();
    let pairs = Correspondences::new(&src, &reference).with_bounds(&bounds);
    let bounded = gnc_tls(&pairs, &config, &mut w, &mut inl).unwrap();
    let (plain_rte, bounded_rte) =
        (translation_error_m(&plain.transform, &t), translation_error_m(&bounded.transform, &t));
    assert!(plain_rte > 0.1, "one 0.5 m bound: {plain_rte}");
    assert!(bounded_rte < 0.02, "per-pair bounds: {bounded_rte}");
    assert!(inl.iter().all(|&b| b), "the loose pairs are within their bounds: {inl:?}");
    // The reported weights are GNC weights in [0, 1], not the bound-scaled solve weights.
    assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)), "{w:?}");
}

#[test]
fn per_pair_bounds_are_checked() {
    let src = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0)];
    let config = GncConfig::default();
    let (mut w, mut inl) = ([0.0; 3], [false; 3]);
    let short = Correspondences::new(&src, &src).with_bounds(&[0.1, 0.1]);
    assert_eq!(
        gnc_tls(&short, &config, &mut w, &mut inl),
        Err(PoseError::LengthMismatch { src: 3, reference: 2 })
    );
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let bounds = [0.1, bad, 0.1];
        let pairs = Correspondences::new(&src, &src).with_bounds(&bounds);
        assert_eq!(
            gnc_tls(&pairs, &config, &mut w, &mut inl),
            Err(PoseError::NonFinite { index: 1 })
        );
    }
    // Equal bounds give the same pose as none: only their ratios to c̄ weigh.
    let moved: Vec<_> = src.iter().map(|p| p + sgreg_core::Vector3::new(0.5, 0.2, 0.0)).collect();
    let none = gnc_tls(&Correspondences::new(&src, &moved), &config, &mut w, &mut inl).unwrap();
    let equal = Correspondences::new(&src, &moved).with_bounds(&[0.5; 3]);
    assert_eq!(gnc_tls(&equal, &config, &mut w, &mut inl).unwrap().transform, none.transform);
}
