//! Log-domain Sinkhorn with one dustbin row and column (DESIGN §5).
//!
//! For an `m × n` score block, the matrix is augmented to `(m+1) × (n+1)` with the dustbin score
//! `α` in the last row and column. The marginals are 1 for every real row and column, `n` for the
//! dustbin row and `m` for the dustbin column (every item either matches or goes to the dustbin).
//! A fixed number of iterations alternates row and column normalisations in log space.

use super::scores::{MatrixError, ScoreMatrix};
use super::softmax::column_logsumexp_offset;
use crate::math::{dot, exp, sum_exp_offset};

/// Sinkhorn settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SinkhornConfig {
    /// Score of matching anything to the dustbin (learnable in the paper).
    pub dustbin_score: f32,
    /// Iterations (the paper uses 100).
    pub iterations: usize,
}

impl Default for SinkhornConfig {
    fn default() -> Self {
        Self { dustbin_score: 1.0, iterations: 100 }
    }
}

/// Runs Sinkhorn on the `m × n` active block of `scores`, in place.
///
/// On return the active block is `(m+1) × (n+1)` and holds `log P`, where row `i < m` of `P`
/// sums to 1, the dustbin row to `n`, column `j < n` to 1 and the dustbin column to `m`
/// (up to the convergence of the fixed iteration count). `R ≥ m+1` and `C ≥ n+1` are required.
pub fn log_sinkhorn<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &SinkhornConfig,
) -> Result<(), MatrixError> {
    let (m, n) = (scores.rows(), scores.cols());
    if m == 0 || n == 0 {
        return Err(MatrixError::Empty);
    }
    scores.check_finite()?;
    if !config.dustbin_score.is_finite() {
        return Err(MatrixError::NonFinite { row: m, col: n });
    }
    append_dustbin(scores, config.dustbin_score)?;

    // Marginals, all divided by (m + n) so the total mass is 1.
    let norm = -libm::logf((m + n) as f32);
    let log_mu = |r: usize| if r < m { norm } else { libm::logf(n as f32) + norm };
    let log_nu = |c: usize| if c < n { norm } else { libm::logf(m as f32) + norm };

    let mut u = [0.0f32; R];
    let mut v = [0.0f32; C];
    let mut col_lse = [0.0f32; C];
    for _ in 0..config.iterations {
        for (r, u_r) in u.iter_mut().enumerate().take(m + 1) {
            let row = scores.row(r);
            *u_r = log_mu(r) - logsumexp_plus(row, &v[..=n]);
        }
        column_logsumexp_offset(scores, |r| u[r], &mut col_lse[..=n]);
        for (c, v_c) in v.iter_mut().enumerate().take(n + 1) {
            *v_c = log_nu(c) - col_lse[c];
        }
    }
    for (r, &u_r) in u.iter().enumerate().take(m + 1) {
        for (value, v_c) in scores.row_mut(r).iter_mut().zip(&v[..=n]) {
            *value += u_r + v_c - norm;
        }
    }
    Ok(())
}

/// Grows the active `m × n` block to `(m+1) × (n+1)` with `dustbin` in the new row and column.
fn append_dustbin<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    dustbin: f32,
) -> Result<(), MatrixError> {
    let (m, n) = (scores.rows(), scores.cols());
    scores.grow(m + 1, n + 1)?;
    for r in 0..m {
        scores.set(r, n, dustbin);
    }
    scores.row_mut(m).iter_mut().for_each(|v| *v = dustbin);
    Ok(())
}

/// Largest score span (`max − min` over the block and the dustbin score) for which
/// [`sinkhorn_assignment`] iterates on `K = exp(S − max S)` instead of in the log domain. Every
/// entry of `K` is then at least `e^−24` (≈ 4 · 10⁻¹¹, far above f32's smallest normal
/// 10⁻³⁸), so no row or column sum vanishes, and the scalings `a`, `b` stay within a few
/// factors of `e^24` of 1.
pub const LINEAR_SPAN: f32 = 24.0;

/// Sinkhorn, then `exp`, then the dustbin cut off: the `m × n` block holds match probabilities
/// in [0, 1], ready for [`super::mutual_top_k`].
///
/// The iterations are those of [`log_sinkhorn`]. When the scores span at most `LINEAR_SPAN`
/// they are evaluated as the classical scaling `a = μ / K b`, `b = ν / Kᵀ a` on
/// `K = exp(S − max S)`: one exponential per entry in all instead of one per entry and half
/// iteration, the same fixed point, and results that differ from the log domain's only by
/// rounding. Wider spans (where `K` would underflow), and zero iterations, run in the log
/// domain.
pub fn sinkhorn_assignment<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &SinkhornConfig,
) -> Result<(), MatrixError> {
    let (m, n) = (scores.rows(), scores.cols());
    let span = score_range(scores, config.dustbin_score);
    match span {
        Some((lo, hi)) if config.iterations > 0 && hi - lo <= LINEAR_SPAN => {
            linear_sinkhorn(scores, config, hi)?;
        }
        _ => {
            log_sinkhorn(scores, config)?;
            scores.map_in_place(exp);
        }
    }
    scores.truncate(m, n);
    Ok(())
}

/// `(min, max)` over the active block and the dustbin score; `None` when anything is not finite.
/// In fixed lanes with plain comparisons, so the loop vectorises (`f32::min` does not).
fn score_range<const R: usize, const C: usize>(
    scores: &ScoreMatrix<R, C>,
    dustbin: f32,
) -> Option<(f32, f32)> {
    const LANES: usize = 8;
    let (mut lo, mut hi) = ([dustbin; LANES], [dustbin; LANES]);
    // `v · 0` is NaN exactly when `v` is infinite or NaN; the sum keeps any NaN.
    let mut probe = [0.0f32; LANES];
    let mut take = |i: usize, v: f32| {
        lo[i] = if v < lo[i] { v } else { lo[i] };
        hi[i] = if v > hi[i] { v } else { hi[i] };
        probe[i] += v * 0.0;
    };
    for row in scores.active_rows() {
        let (chunks, rest) = row.as_chunks::<LANES>();
        for chunk in chunks {
            for (i, &v) in chunk.iter().enumerate() {
                take(i, v);
            }
        }
        for (i, &v) in rest.iter().enumerate() {
            take(i, v);
        }
    }
    let finite = dustbin.is_finite() && probe.iter().all(|p| !p.is_nan());
    let lo = lo.iter().fold(dustbin, |a, &b| if b < a { b } else { a });
    let hi = hi.iter().fold(dustbin, |a, &b| if b > a { b } else { a });
    finite.then_some((lo, hi))
}

/// [`log_sinkhorn`]'s iterations on `K = exp(S − max S)`, leaving `P` (not `log P`) in the
/// `(m+1) × (n+1)` block. The marginals are not divided by `m + n` here: the scaling is
/// invariant to it, and the log domain multiplies it back at the end.
/// `max` is the largest score (dustbin included); every score is finite.
fn linear_sinkhorn<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &SinkhornConfig,
    max: f32,
) -> Result<(), MatrixError> {
    let (m, n) = (scores.rows(), scores.cols());
    if m == 0 || n == 0 {
        return Err(MatrixError::Empty);
    }
    append_dustbin(scores, config.dustbin_score)?;
    scores.map_in_place(|s| exp(s - max));

    // Marginals: 1 per real row and column, n for the dustbin row, m for the dustbin column.
    let mu = |r: usize| if r < m { 1.0 } else { n as f32 };
    let nu = |c: usize| if c < n { 1.0 } else { m as f32 };
    let mut a = [0.0f32; R];
    let mut b = [1.0f32; C];
    let mut col_sum = [0.0f32; C];
    for _ in 0..config.iterations {
        for (r, a_r) in a.iter_mut().enumerate().take(m + 1) {
            *a_r = mu(r) / dot(scores.row(r), &b[..=n]);
        }
        col_sum[..=n].iter_mut().for_each(|s| *s = 0.0);
        for (row, &a_r) in scores.active_rows().zip(&a) {
            for (s, &k) in col_sum.iter_mut().zip(row) {
                *s += k * a_r;
            }
        }
        for (c, (b_c, &s)) in b.iter_mut().zip(&col_sum).enumerate().take(n + 1) {
            *b_c = nu(c) / s;
        }
    }
    for (r, &a_r) in a.iter().enumerate().take(m + 1) {
        for (value, &b_c) in scores.row_mut(r).iter_mut().zip(&b[..=n]) {
            *value *= a_r * b_c;
        }
    }
    Ok(())
}

/// `log Σ_j exp(row_j + offset_j)`.
fn logsumexp_plus(row: &[f32], offset: &[f32]) -> f32 {
    // Two passes over the pair without a buffer: max first, then the sum.
    let max = row.iter().zip(offset).map(|(a, b)| a + b).fold(f32::NEG_INFINITY, f32::max);
    if !max.is_finite() {
        return max;
    }
    max + libm::logf(sum_exp_offset(row, offset, max))
}
