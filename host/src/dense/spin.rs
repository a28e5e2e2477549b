//! Spin images (Johnson & Hebert, 1999) on the same cloud, normals and feature radius as FPFH:
//! the second point descriptor dense matching can use (`--point-features spin`).
//!
//! A neighbour `q` of `p` (normal `n`) falls at radial distance `α = |(q − p) × n|` and height
//! `β = n · (q − p)`; the descriptor is the 2-D histogram of (α, β) over the feature radius,
//! normalised to sum 100. It needs one normal per point where FPFH needs one per neighbour and
//! three angles per neighbour pair, and it keeps where a neighbour is (FPFH keeps only angles).

use super::fpfh::FeatureCloud;

/// Radial bins (α ∈ [0, R)).
pub const RADIAL_BINS: usize = 6;
/// Height bins (β ∈ [−R, R)).
pub const HEIGHT_BINS: usize = 8;
/// Descriptor length.
pub const SPIN_DIM: usize = RADIAL_BINS * HEIGHT_BINS;

impl FeatureCloud {
    /// The spin image of point `i` (cached: a node in several matches asks again).
    pub fn spin_image(&mut self, i: usize) -> [f32; SPIN_DIM] {
        if let Some(image) = self.spin.get(i) {
            return image;
        }
        let mut neighbours = std::mem::take(&mut self.scratch);
        self.feature_neighbours(i, &mut neighbours);
        // The normal radius is inside the feature radius: one search serves both.
        let (p, n) = (self.points[i], self.normal_among(i, &neighbours));
        let radius = self.feature_radius();
        // Whole counts per bin (integers: no chain of dependent float adds when neighbours
        // share a bin, and the histogram does not depend on the neighbours' order).
        let mut counts = [0u32; SPIN_DIM];
        let mut count = 0u32;
        // Bins by multiplying with the bins per metre (no division or distance square root
        // per neighbour).
        let (per_alpha, per_beta) =
            (RADIAL_BINS as f32 / radius, HEIGHT_BINS as f32 / (2.0 * radius));
        // x truncated and clamped to the bins (NaN to bin 0): the saturating integer cast,
        // then an integer clamp (the same bin as clamping the float first, in fewer
        // instructions).
        let bin = |x: f32, bins: usize| (x as i32).clamp(0, bins as i32 - 1) as usize;
        for near in &neighbours {
            if near.index == i {
                continue;
            }
            let beta = n.dot(&(near.at - p));
            let alpha = (near.d2 - beta * beta).max(0.0).sqrt();
            let a = bin(alpha * per_alpha, RADIAL_BINS);
            let b = bin((beta + radius) * per_beta, HEIGHT_BINS);
            if let Some(c) = counts.get_mut(b * RADIAL_BINS + a) {
                *c += 1;
            }
            count += 1;
        }
        self.scratch = neighbours;
        let mut image = [0f32; SPIN_DIM];
        if count > 0 {
            let scale = 100.0 / count as f32;
            for (v, &c) in image.iter_mut().zip(&counts) {
                *v = c as f32 * scale;
            }
        }
        self.spin.set(i, image);
        image
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, Rotation3, Vector3};

    use super::*;

    /// A 4.7 cm grid on the floor with a box side standing on it (spacings that put no point on
    /// the 25 cm feature sphere or a bin edge, where rounding would decide).
    fn scene() -> Vec<Point3<f32>> {
        const STEP: f32 = 0.047;
        let mut points = Vec::new();
        for i in -10..=10 {
            for j in -10..=10 {
                points.push(Point3::new(i as f32 * STEP, j as f32 * STEP, 0.0));
            }
        }
        for i in 0..5 {
            for k in 1..5 {
                points.push(Point3::new(0.09 + i as f32 * STEP, 0.09, 0.03 + k as f32 * STEP));
            }
        }
        points
    }

    #[test]
    fn a_floor_point_far_from_the_box_sees_only_the_plane() {
        let points = scene();
        let at =
            points.iter().position(|p| (p.x + 0.376).abs() < 1e-4 && (p.y + 0.376).abs() < 1e-4);
        let mut cloud = FeatureCloud::new(points, 0.05);
        let image = cloud.spin_image(at.unwrap());
        let sum: f32 = image.iter().sum();
        assert!((sum - 100.0).abs() < 1e-3, "{sum}");
        // All neighbours at height 0: the two middle height bins (β just below / above 0).
        let middle: f32 = image
            [(HEIGHT_BINS / 2 - 1) * RADIAL_BINS..(HEIGHT_BINS / 2 + 1) * RADIAL_BINS]
            .iter()
            .sum();
        assert!((middle - 100.0).abs() < 1e-3, "{image:?}");
    }

    #[test]
    fn spin_images_do_not_change_under_a_rigid_motion() {
        let points = scene();
        let at = points.iter().position(|p| p.x.abs() < 1e-6 && p.y.abs() < 1e-6).unwrap();
        let motion = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.9);
        let moved: Vec<Point3<f32>> =
            points.iter().map(|p| motion * p + Vector3::new(3.0, -1.0, 0.5)).collect();
        let (mut a, mut b) = (FeatureCloud::new(points, 0.05), FeatureCloud::new(moved, 0.05));
        let (x, y) = (a.spin_image(at), b.spin_image(at));
        assert!(x.iter().zip(&y).all(|(u, v)| (u - v).abs() < 1e-3), "{x:?}\n{y:?}");
        // The box next to it puts mass above the floor.
        let above: f32 = x[(HEIGHT_BINS / 2 + 1) * RADIAL_BINS..].iter().sum();
        assert!(above > 0.0);
    }
}
