//! Geometric verification and ICP on a synthetic room pair.

use nalgebra::{Rotation3, Translation3, Vector3};
use sgreg_core::pose::Model;
use sgreg_host::metrics::{Transform64, rre_deg, rte_m, to_f64};
use sgreg_host::robust::verify::{
    Cloud, ICP_MAX_DISTANCE_M, ICP_VOXEL_M, VERIFY_VOXEL_M, icp, verification_score,
};
use sgreg_host::synth::{SynthConfig, generate};

fn pair() -> sgreg_host::synth::SynthPair {
    let pairs =
        generate(&SynthConfig { seed: 3, pairs: 4, overlaps: vec![0.7], ..SynthConfig::default() });
    pairs.into_iter().next().unwrap()
}

fn perturbed(t: &Transform64, yaw_deg: f64, shift: [f64; 3]) -> Transform64 {
    Transform64::from_parts(
        Translation3::new(shift[0], shift[1], shift[2]),
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    ) * t
}

#[test]
fn the_true_pose_verifies_better_than_wrong_ones() {
    let pair = pair();
    let (src, reference) = (
        Cloud::new(&pair.src.points, VERIFY_VOXEL_M),
        Cloud::new(&pair.reference.points, VERIFY_VOXEL_M),
    );
    let truth = verification_score(&src, &reference, &pair.t_ref_src, 0.5, VERIFY_VOXEL_M);
    for (yaw, shift) in
        [(10.0, [0.0; 3]), (0.0, [0.6, 0.0, 0.0]), (90.0, [1.0, -1.0, 0.0]), (180.0, [0.0; 3])]
    {
        let wrong = verification_score(
            &src,
            &reference,
            &perturbed(&pair.t_ref_src, yaw, shift),
            0.5,
            VERIFY_VOXEL_M,
        );
        assert!(truth > wrong + 0.05, "truth {truth:.3} vs yaw {yaw}° shift {shift:?}: {wrong:.3}");
    }
    assert!(truth > 0.4, "{truth}");
}

#[test]
fn icp_converges_from_a_coarse_estimate() {
    let pair = pair();
    let (src, reference) = (
        Cloud::new(&pair.src.points, ICP_VOXEL_M),
        Cloud::new(&pair.reference.points, ICP_VOXEL_M),
    );
    for model in [Model::FourDof, Model::Se3] {
        let start: sgreg_core::pose::Transform =
            nalgebra::convert(perturbed(&pair.t_ref_src, 3.0, [0.15, -0.1, 0.05]));
        let before =
            (rre_deg(&to_f64(&start), &pair.t_ref_src), rte_m(&to_f64(&start), &pair.t_ref_src));
        let refined = to_f64(&icp(&src, &reference, &start, model, ICP_MAX_DISTANCE_M, 30));
        let (rre, rte) = (rre_deg(&refined, &pair.t_ref_src), rte_m(&refined, &pair.t_ref_src));
        assert!(
            rte < 0.05 && rre < 0.5,
            "{model:?}: from RRE {:.2}° RTE {:.3} m to RRE {rre:.3}° RTE {rte:.3} m",
            before.0,
            before.1
        );
    }
}

#[test]
fn the_hybrid_chooses_by_verification_when_clouds_are_given() {
    use sgreg_host::robust::{HybridConfig, SolvePath, solve_verified};
    let pair = pair();
    let center = |scene: &sgreg_host::scene::Scene, id: u16| {
        scene.nodes.iter().find(|n| n.id == id).unwrap().center
    };
    let (mut src, mut reference): (Vec<_>, Vec<_>) = pair
        .matches
        .iter()
        .map(|&(a, b)| (center(&pair.src, a), center(&pair.reference, b)))
        .unzip();
    // Wrong matches: every source node paired with a shifted reference node, three times over.
    let n = src.len();
    for k in 1..4 {
        for i in 0..n {
            src.push(src[i]);
            reference.push(reference[(i + k) % n]);
        }
    }
    let clouds = (
        Cloud::new(&pair.src.points, VERIFY_VOXEL_M),
        Cloud::new(&pair.reference.points, VERIFY_VOXEL_M),
    );
    let config = HybridConfig {
        noise_bound: 0.5,
        deltas: vec![0.2, 0.3],
        parallel: false,
        ..HybridConfig::default()
    };
    let result = solve_verified(&src, &reference, &config, Some((&clouds.0, &clouds.1))).unwrap();
    assert_eq!(result.path, SolvePath::Clique, "25 % inliers must take the clique path");
    let estimate = to_f64(&result.transform);
    let (rre, rte) = (rre_deg(&estimate, &pair.t_ref_src), rte_m(&estimate, &pair.t_ref_src));
    assert!(rre < 5.0 && rte < 0.3, "RRE {rre:.2}° RTE {rte:.3} m");
}
