//! A fixed-capacity score matrix with an active `rows × cols` corner.

/// Why a matrix operation was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MatrixError {
    /// Requested dimensions exceed the capacity `R × C`.
    TooLarge {
        /// Requested rows.
        rows: usize,
        /// Requested columns.
        cols: usize,
    },
    /// A row or column count of zero.
    Empty,
    /// A score is NaN or infinite.
    NonFinite {
        /// Row of the first bad score.
        row: usize,
        /// Column of the first bad score.
        col: usize,
    },
}

impl core::fmt::Display for MatrixError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooLarge { rows, cols } => write!(f, "{rows}×{cols} exceeds the capacity"),
            Self::Empty => f.write_str("matrix has no rows or no columns"),
            Self::NonFinite { row, col } => write!(f, "score ({row}, {col}) is not finite"),
        }
    }
}

impl core::error::Error for MatrixError {}

/// An `R × C` array of `f32` of which the top-left `rows × cols` block is in use.
///
/// Rows index source items, columns reference items. Capacity is fixed at compile time;
/// `size_of::<ScoreMatrix<R, C>>() ≈ 4·R·C` bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreMatrix<const R: usize, const C: usize> {
    data: [[f32; C]; R],
    rows: usize,
    cols: usize,
}

impl<const R: usize, const C: usize> Default for ScoreMatrix<R, C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const R: usize, const C: usize> ScoreMatrix<R, C> {
    /// An empty (0 × 0) matrix.
    pub const fn new() -> Self {
        Self { data: [[0.0; C]; R], rows: 0, cols: 0 }
    }

    /// All `R × C` values as raw storage, leaving the matrix empty (0 × 0): for a caller that
    /// lends the memory out until it next sizes the matrix.
    pub fn lend_storage(&mut self) -> &mut [f32] {
        self.rows = 0;
        self.cols = 0;
        self.data.as_flattened_mut()
    }

    /// A `rows × cols` matrix of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Result<Self, MatrixError> {
        let mut m = Self::new();
        m.resize(rows, cols)?;
        Ok(m)
    }

    /// Changes the active block to `rows × cols` and zeroes it.
    pub fn resize(&mut self, rows: usize, cols: usize) -> Result<(), MatrixError> {
        if rows > R || cols > C {
            return Err(MatrixError::TooLarge { rows, cols });
        }
        self.rows = rows;
        self.cols = cols;
        for row in self.data.iter_mut().take(rows) {
            row.iter_mut().take(cols).for_each(|v| *v = 0.0);
        }
        Ok(())
    }

    /// Fills the active block with `f(row, col)`.
    pub fn fill_with(&mut self, mut f: impl FnMut(usize, usize) -> f32) {
        for (r, row) in self.data.iter_mut().enumerate().take(self.rows) {
            for (c, v) in row.iter_mut().enumerate().take(self.cols) {
                *v = f(r, c);
            }
        }
    }

    /// Active rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Active columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Score at `(row, col)`, `None` outside the active block.
    pub fn get(&self, row: usize, col: usize) -> Option<f32> {
        if row < self.rows && col < self.cols { Some(self.data[row][col]) } else { None }
    }

    /// Sets the score at `(row, col)`; ignored outside the active block.
    pub fn set(&mut self, row: usize, col: usize, value: f32) {
        if row < self.rows && col < self.cols {
            self.data[row][col] = value;
        }
    }

    /// Active part of row `r` (empty outside the block).
    pub fn row(&self, r: usize) -> &[f32] {
        if r < self.rows { &self.data[r][..self.cols] } else { &[] }
    }

    /// Mutable active part of row `r` (empty outside the block).
    pub fn row_mut(&mut self, r: usize) -> &mut [f32] {
        if r < self.rows { &mut self.data[r][..self.cols] } else { &mut [] }
    }

    /// Active rows, each as a slice of `cols` values.
    pub fn active_rows(&self) -> impl Iterator<Item = &[f32]> {
        self.data.iter().take(self.rows).map(|row| &row[..self.cols])
    }

    /// Error when any active score is NaN or infinite.
    pub fn check_finite(&self) -> Result<(), MatrixError> {
        for (row, values) in self.active_rows().enumerate() {
            if let Some(col) = values.iter().position(|v| !v.is_finite()) {
                return Err(MatrixError::NonFinite { row, col });
            }
        }
        Ok(())
    }
}

impl<const R: usize, const C: usize> ScoreMatrix<R, C> {
    /// Shrinks the active block to `rows × cols` keeping its values (no-op when larger).
    pub fn truncate(&mut self, rows: usize, cols: usize) {
        self.rows = self.rows.min(rows);
        self.cols = self.cols.min(cols);
    }

    /// Applies `f` to every active value.
    pub fn map_in_place(&mut self, f: impl Fn(f32) -> f32) {
        let cols = self.cols;
        for row in self.data.iter_mut().take(self.rows) {
            row.iter_mut().take(cols).for_each(|v| *v = f(*v));
        }
    }

    pub(crate) fn grow(&mut self, rows: usize, cols: usize) -> Result<(), MatrixError> {
        if rows > R || cols > C {
            return Err(MatrixError::TooLarge { rows, cols });
        }
        self.rows = rows;
        self.cols = cols;
        Ok(())
    }
}
