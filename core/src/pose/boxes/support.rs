//! Label support of a pose: how well it lays one map's boxes onto the other's boxes of the
//! same label, matched or not.

use super::{BoxMatch, BoxPoseConfig, Hypothesis, LabelledBox, MAX_REFINED, Scales};

/// For each of `poses`: over every box of `src`, the best `max(0, 1 − r²)` among the boxes of
/// `reference` with its label (`r` as [`BoxMatch::residual2`] of the two boxes; pairs whose
/// boxes are not usable are skipped). Entries past `poses.len()` stay 0.
///
/// Each same-label pair of boxes is built once for all poses, so the work is
/// `same-label pairs × (one box match + poses.len() residuals)`.
pub(super) fn label_support<S, R>(
    poses: &[Hypothesis],
    src: S,
    reference: R,
    config: &BoxPoseConfig,
    scales: &Scales,
) -> [f32; MAX_REFINED]
where
    S: IntoIterator<Item = LabelledBox>,
    R: IntoIterator<Item = LabelledBox>,
    R::IntoIter: Clone,
{
    let mut totals = [0.0f32; MAX_REFINED];
    let reference = reference.into_iter();
    for a in src {
        let mut best = [0.0f32; MAX_REFINED];
        for b in reference.clone().filter(|b| b.label == a.label) {
            let Some(pair) = BoxMatch::new(&a.oriented, &b.oriented, config) else { continue };
            for (best, pose) in best.iter_mut().zip(poses) {
                // `max` keeps the other value when one is NaN, so a NaN residual adds nothing.
                *best = best.max(1.0 - pair.residual2_at(pose, scales));
            }
        }
        for (total, best) in totals.iter_mut().zip(best) {
            *total += best;
        }
    }
    totals
}
