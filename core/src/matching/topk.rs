//! Mutual top-k selection over an assignment matrix.

use super::scores::{MatrixError, ScoreMatrix};

/// Largest `k` accepted by [`mutual_top_k`].
pub const MAX_K: usize = 16;

/// One accepted correspondence between source row `src` and reference column `reference`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Match {
    /// Row index (source node or point).
    pub src: u16,
    /// Column index (reference node or point).
    pub reference: u16,
    /// The assignment value, in [0, 1] for softmax or Sinkhorn probabilities.
    pub confidence: f32,
}

/// Why matches could not be extracted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TopKError {
    /// `k` is 0 or above [`MAX_K`].
    InvalidK {
        /// The k given.
        k: usize,
    },
    /// More matches than the output capacity.
    CapacityExceeded {
        /// The output capacity.
        capacity: usize,
    },
    /// The matrix is unusable.
    Matrix(MatrixError),
}

impl core::fmt::Display for TopKError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::InvalidK { k } => write!(f, "k = {k} is outside 1..={MAX_K}"),
            Self::CapacityExceeded { capacity } => {
                write!(f, "more matches than the capacity of {capacity}")
            }
            Self::Matrix(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for TopKError {}

impl From<MatrixError> for TopKError {
    fn from(e: MatrixError) -> Self {
        Self::Matrix(e)
    }
}

/// Pairs `(i, j)` where `j` is among the `k` best columns of row `i`, `i` is among the `k` best
/// rows of column `j`, and `A_ij > threshold`.
///
/// "Best" orders by value, then by lower index, so ties resolve the same way everywhere.
/// Output is sorted by row, then by decreasing confidence.
pub fn mutual_top_k<const R: usize, const C: usize, const M: usize>(
    assignment: &ScoreMatrix<R, C>,
    k: usize,
    threshold: f32,
) -> Result<heapless::Vec<Match, M>, TopKError> {
    let mut matches = heapless::Vec::new();
    mutual_top_k_into(assignment, k, threshold, &mut matches)?;
    Ok(matches)
}

/// [`mutual_top_k`] into `matches` (cleared first), so a device keeps them in its workspace
/// instead of moving 1.5 KB through its stack.
pub fn mutual_top_k_into<const R: usize, const C: usize, const M: usize>(
    assignment: &ScoreMatrix<R, C>,
    k: usize,
    threshold: f32,
    matches: &mut heapless::Vec<Match, M>,
) -> Result<(), TopKError> {
    matches.clear();
    if k == 0 || k > MAX_K {
        return Err(TopKError::InvalidK { k });
    }
    assignment.check_finite()?;
    for (i, row) in assignment.active_rows().enumerate() {
        let mut best: heapless::Vec<(f32, usize), MAX_K> = heapless::Vec::new();
        for (j, &value) in row.iter().enumerate() {
            // Most values are below the k-th best kept: one comparison settles them.
            if best.len() == k && best.last().is_some_and(|&(b, _)| value <= b) {
                continue;
            }
            let at = best.iter().position(|&(b, _)| value > b).unwrap_or(best.len());
            if at < k {
                if best.len() == k {
                    best.pop();
                }
                let _ = best.insert(at, (value, j));
            }
        }
        for &(value, j) in &best {
            if value > threshold && in_column_top_k(assignment, i, j, k) {
                let m = Match { src: i as u16, reference: j as u16, confidence: value };
                matches.push(m).map_err(|_| TopKError::CapacityExceeded { capacity: M })?;
            }
        }
    }
    Ok(())
}

/// True when fewer than `k` rows beat row `i` in column `j` (higher value, or equal value and
/// lower index); the column scan stops at the `k`-th.
fn in_column_top_k<const R: usize, const C: usize>(
    m: &ScoreMatrix<R, C>,
    i: usize,
    j: usize,
    k: usize,
) -> bool {
    let value = m.row(i)[j];
    let mut beaten = 0;
    for (r, row) in m.active_rows().enumerate() {
        if row[j] > value || (row[j] == value && r < i) {
            beaten += 1;
            if beaten == k {
                return false;
            }
        }
    }
    true
}
