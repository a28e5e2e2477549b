//! Seeded synthetic correspondence sets for tests and benchmarks: inliers of one rigid
//! motion with noise, an optional decoy cluster consistent with a second motion (repeated
//! structure), and uniform outliers in the same transformed 10 m room.

use nalgebra::{Point3, Rotation3, Translation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_core::pose::Transform;

/// `n` correspondences in a 10 m room: `inliers` with 2 cm noise under `t`, optionally a decoy
/// cluster of `decoys` pairs consistent with a second rigid motion, the rest uniform outliers.
/// Returns source points, reference points and the true `T_ref_src`.
pub fn corr_set(
    seed: u64,
    n: usize,
    inliers: usize,
    decoys: usize,
    se3: bool,
) -> (Vec<Point3<f32>>, Vec<Point3<f32>>, Transform) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rotation = |rng: &mut ChaCha8Rng| {
        if se3 {
            let axis = Unit::new_normalize(Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0f32),
            ));
            Rotation3::from_axis_angle(&axis, rng.random_range(0.0..3.1))
        } else {
            Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(-3.1..3.1))
        }
    };
    let t = Transform::from_parts(
        Translation3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        ),
        rotation(&mut rng),
    );
    let decoy = Transform::from_parts(
        Translation3::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), 0.0),
        rotation(&mut rng),
    );
    let room = |rng: &mut ChaCha8Rng| {
        Point3::new(
            rng.random_range(0.0..10.0),
            rng.random_range(0.0..10.0),
            rng.random_range(0.0..10.0f32),
        )
    };
    let (mut src, mut reference) = (Vec::new(), Vec::new());
    for i in 0..n {
        let p = room(&mut rng);
        let noise = Vector3::new(
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03f32),
        );
        let q = if i < inliers {
            t * p + noise
        } else if i < inliers + decoys {
            decoy * p + noise
        } else {
            t * room(&mut rng)
        };
        src.push(p);
        reference.push(q);
    }
    (src, reference, t)
}
