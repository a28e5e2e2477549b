//! Tests of the box pose.

use super::*;

fn boxed(center: [f32; 3], extent: [f32; 3], yaw: f32) -> OrientedBox {
    OrientedBox { center: Point3::from(center), extent: Vector3::from(extent), yaw }
}

/// Moves a source box into the reference frame by (yaw, t), cut along its length by `cut`
/// metres on one end (a partial view), with `jitter` on the center.
fn seen(b: &OrientedBox, yaw: f32, t: Vector3<f32>, cut: f32, jitter: [f32; 3]) -> OrientedBox {
    let r = yaw_rotation(yaw);
    let (c, s) = (libm::cosf(b.yaw), libm::sinf(b.yaw));
    let shift = Vector3::new(c, s, 0.0) * (cut / 2.0);
    let center = r * (b.center.coords + shift) + t + Vector3::from(jitter);
    let mut extent = b.extent;
    extent.x -= cut;
    OrientedBox { center: Point3::from(center), extent, yaw: b.yaw + yaw }
}

#[test]
fn recovers_the_pose_from_cut_walls_and_a_chair_among_wrong_matches() {
    let (yaw, t) = (0.7f32, Vector3::new(-7.8, 1.3, 0.8));
    let config = BoxPoseConfig::default();
    let src = [
        boxed([6.5, -7.2, -0.1], [3.1, 0.6, 1.1], 0.8), // cabinet row, cut in the other map
        boxed([6.7, -7.2, 0.5], [3.1, 0.2, 0.4], 0.84), // wall, cut
        boxed([5.3, -5.9, -0.4], [0.6, 0.6, 0.8], 3.1), // chair, whole
        boxed([4.4, -4.0, 0.2], [1.0, 0.15, 1.6], 0.88), // door
        boxed([2.0, -2.0, 0.0], [0.5, 0.5, 0.5], 0.0),  // wrongly matched
        boxed([8.0, -3.0, 0.0], [0.5, 0.4, 0.5], 0.0),  // wrongly matched
    ];
    let refs = [
        seen(&src[0], yaw, t, 1.2, [0.0, 0.03, 0.0]),
        seen(&src[1], yaw, t, 1.8, [0.02, 0.0, 0.0]),
        seen(&src[2], yaw, t, 0.0, [0.03, -0.02, 0.0]),
        seen(&src[3], yaw, t, 0.3, [0.0, 0.0, 0.01]),
        boxed([3.0, 4.0, 0.0], [0.5, 0.5, 0.5], 0.0),
        boxed([-4.0, 0.5, 0.0], [0.5, 0.4, 0.5], 1.0),
    ];
    let matches: heapless::Vec<BoxMatch, 8> =
        src.iter().zip(&refs).filter_map(|(s, r)| BoxMatch::new(s, r, &config)).collect();
    assert_eq!(matches.len(), 6);
    assert!(matches[0].yaw.is_some() && matches[2].yaw.is_none());
    let pose = register_boxes(&matches, &config).expect("a pose");
    assert!(libm::fabsf(wrap(pose.yaw - yaw, TAU)) < 0.03, "yaw {}", pose.yaw);
    assert!((pose.translation - t).norm() < 0.15, "t {:?}", pose.translation);
    let flags: heapless::Vec<bool, 8> = inliers(&matches, &pose, &config).collect();
    assert_eq!(&flags[..], &[true, true, true, true, false, false]);
    // The same input gives the same bits.
    assert_eq!(register_boxes(&matches, &config), Some(pose));
}

#[test]
fn three_tight_matches_outweigh_four_loose_ones_that_agree_on_another_pose() {
    // Whole chairs (both boxes alike: bounds 0.1 m) agree on pose A; four boxes whose sides
    // disagree by 1.4 m (bounds 1.5 m, weight √(0.2 / 1.5) ≈ 0.37) agree on pose B.
    let (yaw_a, t_a) = (0.3f32, Vector3::new(1.0, 2.0, 0.0));
    let (yaw_b, t_b) = (-1.0f32, Vector3::new(-6.0, 5.0, 0.0));
    let moved = |c: [f32; 3], yaw: f32, t: Vector3<f32>| {
        (yaw_rotation(yaw) * Point3::from(c) + t).coords.into()
    };
    let matches = |config: &BoxPoseConfig| {
        let mut matches: heapless::Vec<BoxMatch, 8> = heapless::Vec::new();
        let chair = [0.5, 0.5, 0.5];
        for c in [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]] {
            let (s, r) = (boxed(c, chair, 0.0), boxed(moved(c, yaw_a, t_a), chair, yaw_a));
            matches.push(BoxMatch::new(&s, &r, config).unwrap()).unwrap();
        }
        for c in [[10.0, 10.0, 0.0], [14.0, 10.0, 0.0], [10.0, 15.0, 0.0], [15.0, 16.0, 0.0]] {
            let s = boxed(c, [2.0, 1.8, 0.5], 0.0);
            let r = boxed(moved(c, yaw_b, t_b), [0.6, 0.5, 0.5], yaw_b);
            matches.push(BoxMatch::new(&s, &r, config).unwrap()).unwrap();
        }
        matches
    };
    let near = |pose: &BoxPose, yaw: f32, t: Vector3<f32>| {
        libm::fabsf(wrap(pose.yaw - yaw, TAU)) < 1e-3 && (pose.translation - t).norm() < 1e-3
    };
    let config = BoxPoseConfig::default();
    let weighted = matches(&config);
    assert_eq!(weighted[0].weight(), 1.0);
    assert!((weighted[3].weight() - libm::sqrtf(0.2 / 1.5)).abs() < 1e-6);
    let pose = register_boxes(&weighted, &config).expect("a pose");
    assert!(near(&pose, yaw_a, t_a), "{pose:?}");
    assert!((pose.score - 3.0).abs() < 1e-3, "{pose:?}");
    // Every match weighing 1 (and so also a setting that is not positive), the four loose
    // ones win.
    for full_weight_bound_m in [f32::INFINITY, 0.0, f32::NAN] {
        let unweighted = BoxPoseConfig { full_weight_bound_m, ..config };
        let matches = matches(&unweighted);
        assert!(matches.iter().all(|m| m.weight() == 1.0));
        let pose = register_boxes(&matches, &unweighted).expect("a pose");
        assert!(near(&pose, yaw_b, t_b), "{pose:?}");
    }
    // A tiny positive setting still weighs the loose matches least (never 0 or 1).
    let tiny = BoxPoseConfig { full_weight_bound_m: 1e-44, ..config };
    let loose = matches(&tiny)[3].weight();
    assert!(loose > 0.0 && loose < matches(&tiny)[0].weight(), "{loose}");
}

/// Seeded scenes: a true pose, some matches of moved (and cut) boxes, the rest random, with
/// tight, loose and elongated boxes, so the weights, the bound and the inliers vary.
pub(super) fn seeded_scenes(
    config: &BoxPoseConfig,
) -> impl Iterator<Item = heapless::Vec<BoxMatch, 48>> {
    let mut state = 0x9e37_79b9_u32;
    let mut unit = move || {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (state >> 8) as f32 / (1u32 << 24) as f32
    };
    let config = *config;
    (0..60).map(move |scene| {
        let (yaw, t) = (unit() * TAU, Vector3::new(unit() * 20.0 - 10.0, unit() * 20.0, 0.3));
        let count = 3 + scene % 38;
        let mut matches: heapless::Vec<BoxMatch, 48> = heapless::Vec::new();
        for k in 0..count {
            let long = unit() < 0.3;
            let extent = [
                if long { 2.0 + unit() * 4.0 } else { 0.3 + unit() },
                0.2 + unit() * 0.8,
                0.3 + unit(),
            ];
            let src = boxed([unit() * 12.0, unit() * 12.0, unit()], extent, unit() * TAU);
            let reference = if k % 3 == 0 {
                boxed([unit() * 12.0, unit() * 12.0, unit()], extent, unit() * TAU)
            } else {
                let cut = if long { unit() * 1.5 } else { 0.0 };
                seen(&src, yaw, t, cut, [unit() * 0.1, unit() * 0.1, 0.0])
            };
            if let Some(m) = BoxMatch::new(&src, &reference, &config) {
                let _ = matches.push(m);
            }
        }
        matches
    })
}

#[test]
fn pruning_hypotheses_by_their_score_bound_changes_no_result() {
    let config = BoxPoseConfig::default();
    let mut poses = 0;
    for (scene, matches) in seeded_scenes(&config).enumerate() {
        // The same hypotheses kept, bit for bit, so the same refinements and pose.
        let scales = Scales::of(&config);
        let pruned = best_raw(&matches, &config, &scales, true);
        assert_eq!(pruned, best_raw(&matches, &config, &scales, false), "scene {scene}");
        poses += usize::from(pruned.len() == MAX_REFINED);
    }
    assert!(poses > 50, "{poses} scenes kept {MAX_REFINED} hypotheses");
}

#[test]
fn no_hypothesis_without_elongated_boxes_or_separated_pairs() {
    let config = BoxPoseConfig::default();
    let a = boxed([0.0, 0.0, 0.0], [0.5, 0.5, 0.5], 0.0);
    let one = BoxMatch::new(&a, &a, &config).unwrap();
    assert_eq!(register_boxes(&[], &config), None);
    assert_eq!(register_boxes(&[one], &config), None);
    assert_eq!(register_boxes(&[one, one], &config), None, "centers 0 m apart");
}

#[test]
fn rejects_non_finite_or_negative_boxes() {
    let config = BoxPoseConfig::default();
    let good = boxed([0.0, 0.0, 0.0], [1.0, 0.5, 0.5], 0.0);
    for bad in [
        boxed([f32::NAN, 0.0, 0.0], [1.0, 0.5, 0.5], 0.0),
        boxed([0.0, 0.0, 0.0], [1.0, f32::INFINITY, 0.5], 0.0),
        boxed([0.0, 0.0, 0.0], [1.0, -0.5, 0.5], 0.0),
        boxed([0.0, 0.0, 0.0], [1.0, 0.5, 0.5], f32::NAN),
    ] {
        assert_eq!(BoxMatch::new(&bad, &good, &config), None);
        assert_eq!(BoxMatch::new(&good, &bad, &config), None);
    }
}

/// Whether `pose` is (yaw, t) to within a milliradian and a millimetre.
fn near(pose: &BoxPose, yaw: f32, t: Vector3<f32>) -> bool {
    libm::fabsf(wrap(pose.yaw - yaw, TAU)) < 1e-3 && (pose.translation - t).norm() < 1e-3
}

#[test]
fn a_cut_wall_gives_the_yaw_and_a_chair_the_position() {
    // The wall is seen 1.5 m shorter in the reference map, so its center is off by 0.75 m along
    // it; the chair, 3 m off the wall's side, is whole. Neither the wall alone nor the pair
    // (whose segment the cut turns by ~14°) gives the pose; the wall's yaw with the chair's
    // centers does.
    let (yaw, t) = (0.4f32, Vector3::new(2.0, -1.0, 0.0));
    let wall = boxed([0.0, 0.0, 1.2], [4.0, 0.2, 2.4], 0.0);
    let chair = boxed([0.0, 3.0, 0.4], [0.5, 0.5, 0.8], 0.0);
    let pair = |config: &BoxPoseConfig| {
        let seen_wall = seen(&wall, yaw, t, 1.5, [0.0; 3]);
        let seen_chair = seen(&chair, yaw, t, 0.0, [0.0; 3]);
        [BoxMatch::new(&wall, &seen_wall, config), BoxMatch::new(&chair, &seen_chair, config)]
            .map(|m| m.expect("usable boxes"))
    };
    let config = BoxPoseConfig::default();
    assert!(config.yaw_and_position);
    let matches = pair(&config);
    assert!(matches[0].yaw.is_some() && matches[1].yaw.is_none() && matches[1].weight() == 1.0);
    // Refined on both, the wall's 0.75 m along its length pulls a little.
    let pose = register_boxes(&matches, &config).expect("a pose");
    let yaw_error = libm::fabsf(wrap(pose.yaw - yaw, TAU));
    assert!(yaw_error < 0.03 && (pose.translation - t).norm() < 0.1, "{pose:?}");
    let without = BoxPoseConfig { yaw_and_position: false, ..config };
    let pose = register_boxes(&pair(&without), &without).expect("a pose");
    assert!((pose.translation - t).norm() > 0.5, "{pose:?}");
}

#[test]
fn label_support_prefers_the_pose_that_lays_unmatched_boxes_on_their_like() {
    // Two walls matched, each on its own pose and scoring alike; three tables nobody matched
    // lie, under the true pose, on the reference map's tables.
    let (yaw, t) = (-0.6f32, Vector3::new(4.0, 1.0, 0.0));
    let (wrong_yaw, wrong_t) = (1.9f32, Vector3::new(-9.0, 6.0, 0.0));
    let wall = [4.0, 0.2, 2.4];
    let walls = [boxed([20.0, 0.0, 1.2], wall, 0.3), boxed([0.0, 0.0, 1.2], wall, 1.0)];
    let config = BoxPoseConfig::default();
    // The wrong one first: ties keep the earlier hypothesis.
    let matches = [
        BoxMatch::new(&walls[0], &seen(&walls[0], wrong_yaw, wrong_t, 0.0, [0.0; 3]), &config),
        BoxMatch::new(&walls[1], &seen(&walls[1], yaw, t, 0.0, [0.0; 3]), &config),
    ]
    .map(|m| m.expect("usable boxes"));
    let (table, chair) = (7u16, 8u16);
    let src_tables = [[3.0, 2.0, 0.4], [-2.0, 4.0, 0.4], [1.0, -3.0, 0.4]]
        .map(|c| LabelledBox { label: table, oriented: boxed(c, [1.2, 0.8, 0.8], 0.2) });
    let mut reference: heapless::Vec<LabelledBox, 8> = src_tables
        .iter()
        .map(|b| LabelledBox { label: table, oriented: seen(&b.oriented, yaw, t, 0.0, [0.0; 3]) })
        .collect();
    // A chair where the wrong pose puts a table does not count for it.
    let decoy = seen(&src_tables[0].oriented, wrong_yaw, wrong_t, 0.0, [0.0; 3]);
    reference.push(LabelledBox { label: chair, oriented: decoy }).unwrap();

    assert!(near(&register_boxes(&matches, &config).unwrap(), wrong_yaw, wrong_t));
    let pose = register_boxes_in_maps(&matches, src_tables, reference.clone(), &config).unwrap();
    assert!(near(&pose, yaw, t), "{pose:?}");
    assert!((pose.score - matches[1].weight()).abs() < 1e-5, "the score is the matches' alone");
    let without = BoxPoseConfig { label_support: false, ..config };
    let pose = register_boxes_in_maps(&matches, src_tables, reference, &without).unwrap();
    assert!(near(&pose, wrong_yaw, wrong_t), "{pose:?}");
}

#[test]
fn huge_finite_centers_give_no_pose_rather_than_an_infinite_one() {
    // Aligning these centers under a 45° yaw overflows the translation to ∞.
    let config = BoxPoseConfig::default();
    let src = boxed([3e38, -3e38, 0.0], [3.0, 0.2, 1.0], 0.0);
    let reference = boxed([3e38, -3e38, 0.0], [3.0, 0.2, 1.0], 0.785);
    let matches = [BoxMatch::new(&src, &reference, &config).expect("finite boxes")];
    assert_eq!(register_boxes(&matches, &config), None);
}
