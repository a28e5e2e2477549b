//! Dual softmax (DESIGN §4): `A = softmax_row(S) ⊙ softmax_col(S)`.

use super::scores::{MatrixError, ScoreMatrix};
use crate::math::{exp, sum_exp};

/// Replaces the scores `S` by the dual-softmax assignment `A_ij = P_row(i, j) · P_col(i, j)`,
/// the product of the row-wise and column-wise softmax probabilities, each in [0, 1].
///
/// Stable for any finite scores: both softmaxes are computed as `exp(S − logsumexp)`.
pub fn dual_softmax<const R: usize, const C: usize>(
    scores: &mut ScoreMatrix<R, C>,
) -> Result<(), MatrixError> {
    let (rows, cols) = (scores.rows(), scores.cols());
    if rows == 0 || cols == 0 {
        return Err(MatrixError::Empty);
    }
    scores.check_finite()?;
    let mut col_lse = [0.0f32; C];
    column_logsumexp(scores, &mut col_lse[..cols]);
    for r in 0..rows {
        let row = scores.row_mut(r);
        let row_lse = logsumexp(row);
        for (v, lse_c) in row.iter_mut().zip(&col_lse[..cols]) {
            *v = exp(*v - row_lse) * exp(*v - lse_c);
        }
    }
    Ok(())
}

/// `log Σ exp(x)`, computed from the maximum so it neither overflows nor underflows.
pub(crate) fn logsumexp(values: &[f32]) -> f32 {
    let max = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if !max.is_finite() {
        return max;
    }
    max + libm::logf(sum_exp(values, max))
}

/// Per column `log Σ_rows exp(S + offset_row)` of the active block into `out` (len = cols),
/// with `row_offset(r)` added to every value of row `r`.
pub(crate) fn column_logsumexp_offset<const R: usize, const C: usize>(
    scores: &ScoreMatrix<R, C>,
    row_offset: impl Fn(usize) -> f32,
    out: &mut [f32],
) {
    out.iter_mut().for_each(|v| *v = f32::NEG_INFINITY);
    for (r, row) in scores.active_rows().enumerate() {
        let offset = row_offset(r);
        for (m, &v) in out.iter_mut().zip(row) {
            *m = m.max(v + offset);
        }
    }
    let mut sums = [0.0f32; C];
    for (r, row) in scores.active_rows().enumerate() {
        let offset = row_offset(r);
        for ((s, &v), &m) in sums.iter_mut().zip(row).zip(out.iter()) {
            *s += exp(v + offset - m);
        }
    }
    for (m, &s) in out.iter_mut().zip(&sums) {
        if m.is_finite() {
            *m += libm::logf(s);
        }
    }
}

fn column_logsumexp<const R: usize, const C: usize>(scores: &ScoreMatrix<R, C>, out: &mut [f32]) {
    column_logsumexp_offset(scores, |_| 0.0, out);
}
