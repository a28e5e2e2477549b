//! Graduated non-convexity with the truncated-least-squares cost (GNC-TLS, Yang et al. 2020).
//!
//! Starting from the least-squares solution, the surrogate cost is made gradually less convex
//! (`μ ← 1.4 μ`) while each correspondence's weight moves towards 1 (inlier) or 0 (outlier).

use super::closed_form::solve_validated;
use super::{Correspondences, Model, PoseError, Residual, Transform};

/// GNC-TLS settings (published defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GncConfig {
    /// Largest residual of an inlier, `c̄`, metres (published: 0.5 m for node centers).
    pub noise_bound: f32,
    /// Factor applied to μ each iteration.
    pub mu_factor: f32,
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop when the weighted cost changes by less than this, m².
    pub cost_tolerance: f32,
    /// The transform family.
    pub model: Model,
    /// How residuals are measured.
    pub residual: Residual,
}

impl Default for GncConfig {
    fn default() -> Self {
        Self {
            noise_bound: 0.5,
            mu_factor: 1.4,
            max_iterations: 100,
            cost_tolerance: 1e-6,
            model: Model::FourDof,
            residual: Residual::Euclidean,
        }
    }
}

/// What GNC-TLS found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GncResult {
    /// The estimate of `T_ref_src`.
    pub transform: Transform,
    /// Correspondences whose final residual is below the noise bound.
    pub inlier_count: usize,
    /// `inlier_count / n`.
    pub inlier_ratio: f32,
    /// GNC iterations run (0 when every residual of the first solve was already an inlier).
    pub iterations: usize,
    /// True when the cost change fell below the tolerance or every weight became 0 or 1.
    pub converged: bool,
}

/// Runs GNC-TLS over `pairs`.
///
/// With per-pair bounds ([`Correspondences::bounds`]) pair `i`'s residual is measured in units
/// of its own bound, scaled to `c̄` (`r_i · c̄ / b_i`), and it weighs `(c̄ / b_i)²` in every
/// solve: a loosely bounded pair (a partially seen object's center) can neither veto nor
/// dominate the tightly bounded ones.
///
/// `weights` and `inliers` are caller-owned scratch of at least `pairs.len()` entries; on
/// return `weights[i]` holds the final GNC weight and `inliers[i]` whether pair `i`'s residual is
/// below its noise bound.
pub fn gnc_tls(
    pairs: &Correspondences<'_>,
    config: &GncConfig,
    weights: &mut [f32],
    inliers: &mut [bool],
) -> Result<GncResult, PoseError> {
    pairs.validate()?;
    let n = pairs.len();
    let given = weights.len().min(inliers.len());
    if given < n {
        return Err(PoseError::ScratchTooSmall { needed: n, given });
    }
    let c = config.noise_bound;
    if !(c.is_finite() && c > 0.0 && config.mu_factor.is_finite() && config.mu_factor > 1.0) {
        return Err(PoseError::InvalidConfig);
    }
    let (weights, inliers) = (&mut weights[..n], &mut inliers[..n]);
    // `scale(i)` = c̄ / b_i (1 without per-pair bounds; validate() proved every b_i > 0).
    let scale = |i: usize| match pairs.bounds.and_then(|b| b.get(i)) {
        Some(&b) => c / b,
        None => 1.0,
    };
    // During the iterations `weights` holds the solve weights, GNC weight × scale².
    weights.iter_mut().enumerate().for_each(|(i, w)| *w = scale(i) * scale(i));
    let mut transform = solve_validated(config.model, pairs, weights)?;
    let c2 = c * c;
    let residual = |t: &Transform, i: usize| config.residual.of(pairs, t, i) * scale(i);

    let max_r2 = (0..n).map(|i| residual(&transform, i)).fold(0.0f32, |m, r| m.max(r * r));
    // The squared residuals at and above which the TLS weight at `mu` is 0, and at and below
    // which it is 1 (once per pass, not per pair).
    let bounds = |mu: f32| (mu, (mu + 1.0) / mu * c2, mu / (mu + 1.0) * c2);
    // GNC weight of a scaled residual `r` at `(mu, upper, lower)` of `bounds`, and whether it
    // lies strictly between 0 and 1 (the TLS weight is not binary yet).
    let weigh = |r: f32, (mu, upper, lower): (f32, f32, f32)| {
        let r2 = r * r;
        if r2 >= upper {
            (0.0, false)
        } else if r2 <= lower {
            (1.0, false)
        } else {
            ((c / r * libm::sqrtf(mu * (mu + 1.0)) - mu).clamp(0.0, 1.0), true)
        }
    };
    // Sets the solve weights at `mu` from the residuals under `t`; true when all are binary.
    let assign = |weights: &mut [f32], t: &Transform, mu: f32| {
        let (mut binary, at) = (true, bounds(mu));
        for (i, w) in weights.iter_mut().enumerate() {
            let (gnc_weight, between) = weigh(residual(t, i), at);
            binary &= !between;
            *w = gnc_weight * scale(i) * scale(i);
        }
        binary
    };
    let mut iterations = 0;
    let mut converged = true;
    if max_r2 > c2 {
        // μ₀ = c̄² / (2 r²_max − c̄²) makes the surrogate convex over every residual.
        let mut mu = c2 / (2.0 * max_r2 - c2);
        let mut previous_cost = f32::INFINITY;
        converged = false;
        // The weights of each solve come from the residuals under the transform before it.
        let mut binary = config.max_iterations > 0 && assign(weights, &transform, mu);
        let mut weighed_from = transform;
        // Where the weights of the latest solve came from: (transform, μ).
        let mut latest = None;
        while iterations < config.max_iterations {
            iterations += 1;
            latest = Some((weighed_from, mu));
            transform = solve_validated(config.model, pairs, weights)?;
            // One pass over the residuals under the new transform: the cost of these weights
            // (Σ GNC weight × (scaled residual)² = Σ solve weight × residual²), and the next
            // iteration's weights, which need the same residuals.
            let next_mu = mu * config.mu_factor;
            let (mut cost, mut next_binary, next_at) = (0.0f32, true, bounds(next_mu));
            for (i, w) in weights.iter_mut().enumerate() {
                let r = config.residual.of(pairs, &transform, i);
                cost += *w * r * r;
                let (gnc_weight, between) = weigh(r * scale(i), next_at);
                next_binary &= !between;
                *w = gnc_weight * scale(i) * scale(i);
            }
            if binary || (cost - previous_cost).abs() < config.cost_tolerance {
                converged = true;
                break;
            }
            previous_cost = cost;
            (mu, binary, weighed_from) = (next_mu, next_binary, transform);
        }
        // The weights now hold a next iteration's: back to those of the latest solve.
        if let Some((t, mu)) = latest {
            assign(weights, &t, mu);
        }
    }
    weights.iter_mut().enumerate().for_each(|(i, w)| *w /= scale(i) * scale(i));
    let mut inlier_count = 0;
    for (i, inlier) in inliers.iter_mut().enumerate() {
        *inlier = residual(&transform, i) < c;
        inlier_count += usize::from(*inlier);
    }
    Ok(GncResult {
        transform,
        inlier_count,
        inlier_ratio: inlier_count as f32 / n as f32,
        iterations,
        converged,
    })
}
