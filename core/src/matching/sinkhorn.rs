//! Log-domain Sinkhorn with one dustbin row and column (DESIGN §5).
//!
//! For an `m × n` score block, the matrix is augmented to `(m+1) × (n+1)` with the dustbin score
//! `α` in the last row and column. The marginals are 1 for every real row and column, `n` for the
//! dustbin row and `m` for the dustbin column (every item either matches or goes to the dustbin).
//! A fixed number of iterations alternates row and column normalisations in log space.

use super::scores::{MatrixError, ScoreMatrix};
use super::softmax::column_logsumexp_offset;
use crate::math::{exp, sum_exp_offset};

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
    scores.grow(m + 1, n + 1)?;
    for r in 0..m {
        scores.set(r, n, config.dustbin_score);
    }
    scores.row_mut(m).iter_mut().for_each(|v| *v = config.dustbin_score);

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

/// Sinkhorn, then `exp`, then the dustbin cut off: the `m × n` block holds match probabilities
/// in [0, 1], ready for [`super::mutual_top_k`].
pub fn sinkhorn_assignment<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &SinkhornConfig,
) -> Result<(), MatrixError> {
    let (m, n) = (scores.rows(), scores.cols());
    log_sinkhorn(scores, config)?;
    scores.truncate(m, n);
    scores.map_in_place(exp);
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
