//! Compressed sparse column matrices.

use crate::backend::SolverError;

/// A sparse matrix in compressed sparse column form: column `j` holds the
/// entries `colptr[j]..colptr[j+1]` of `rowval` / `nzval`, with row indices
/// strictly increasing within each column.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column pointers (`ncols + 1` entries, starting at 0).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// The `nrows x ncols` matrix with no stored entries.
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self { nrows, ncols, colptr: vec![0; ncols + 1], rowval: Vec::new(), nzval: Vec::new() }
    }

    /// Makes this the `nrows x ncols` matrix with no stored entries, keeping
    /// the allocations.
    pub fn set_zeros(&mut self, nrows: usize, ncols: usize) {
        self.begin_columns(nrows, ncols);
        self.colptr.resize(ncols + 1, 0);
    }

    /// Empties the matrix and gives it a new shape, keeping the
    /// allocations, to be filled column by column: [`CscMatrix::push_entry`]
    /// for each entry of the open column (rows increasing), then
    /// [`CscMatrix::end_column`]; after `ncols` columns the matrix is whole.
    pub fn begin_columns(&mut self, nrows: usize, ncols: usize) {
        self.nrows = nrows;
        self.ncols = ncols;
        self.colptr.clear();
        self.rowval.clear();
        self.nzval.clear();
        self.colptr.push(0);
    }

    /// Stores `value` at `row` of the open column (see
    /// [`CscMatrix::begin_columns`]).
    #[inline]
    pub fn push_entry(&mut self, row: usize, value: f64) {
        self.rowval.push(row);
        self.nzval.push(value);
    }

    /// Closes the open column.
    #[inline]
    pub fn end_column(&mut self) {
        self.colptr.push(self.rowval.len());
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.nzval.len()
    }

    /// Whether `other` has the same shape and the same stored positions.
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// Checks the CSC invariants and that every value is finite.
    ///
    /// # Errors
    /// [`SolverError::InvalidProblem`] naming `name` and the first defect.
    pub fn validate(&self, name: &str) -> Result<(), SolverError> {
        let bad = |msg: String| Err(SolverError::InvalidProblem(format!("{name}: {msg}")));
        if self.colptr.len() != self.ncols + 1 {
            return bad(format!("colptr has {} entries, expected ncols + 1 = {}", self.colptr.len(), self.ncols + 1));
        }
        if self.colptr[0] != 0 {
            return bad("colptr[0] must be 0".into());
        }
        if self.rowval.len() != self.nzval.len() {
            return bad("rowval and nzval differ in length".into());
        }
        if *self.colptr.last().unwrap_or(&0) != self.nzval.len() {
            return bad("colptr[ncols] must equal the number of stored entries".into());
        }
        for j in 0..self.ncols {
            let (lo, hi) = (self.colptr[j], self.colptr[j + 1]);
            if lo > hi {
                return bad(format!("colptr decreases at column {j}"));
            }
            for k in lo..hi {
                let r = self.rowval[k];
                if r >= self.nrows {
                    return bad(format!("row index {r} out of range in column {j}"));
                }
                if k > lo && self.rowval[k - 1] >= r {
                    return bad(format!("row indices not strictly increasing in column {j}"));
                }
                if !self.nzval[k].is_finite() {
                    return Err(SolverError::NonFinite(format!("{name}[{r},{j}]")));
                }
            }
        }
        Ok(())
    }

    /// Whether every stored entry lies on or above the diagonal.
    pub fn is_upper_triangular(&self) -> bool {
        (0..self.ncols).all(|j| (self.colptr[j]..self.colptr[j + 1]).all(|k| self.rowval[k] <= j))
    }

    /// `y += alpha * M x`.
    pub fn mul_add(&self, x: &[f64], alpha: f64, y: &mut [f64]) {
        for (j, xj) in x.iter().enumerate().take(self.ncols) {
            for k in self.colptr[j]..self.colptr[j + 1] {
                y[self.rowval[k]] += alpha * self.nzval[k] * xj;
            }
        }
    }

    /// `y += alpha * M' x`.
    pub fn mul_transpose_add(&self, x: &[f64], alpha: f64, y: &mut [f64]) {
        for (j, yj) in y.iter_mut().enumerate().take(self.ncols) {
            let mut acc = 0.0;
            for k in self.colptr[j]..self.colptr[j + 1] {
                acc += self.nzval[k] * x[self.rowval[k]];
            }
            *yj += alpha * acc;
        }
    }

    /// `x' M x` for a symmetric matrix stored by its upper triangle.
    pub fn quad_form_upper(&self, x: &[f64]) -> f64 {
        let mut total = 0.0;
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowval[k];
                let v = self.nzval[k] * x[i] * x[j];
                total += if i == j { v } else { 2.0 * v };
            }
        }
        total
    }

    /// `y = M x` for a symmetric matrix stored by its upper triangle.
    pub fn sym_upper_mul(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowval[k];
                let v = self.nzval[k];
                y[i] += v * x[j];
                if i != j {
                    y[j] += v * x[i];
                }
            }
        }
    }

    /// The dense form (row-major `Vec<Vec<f64>>`), for tests and debugging.
    pub fn to_dense(&self) -> Vec<Vec<f64>> {
        let mut d = vec![vec![0.0; self.ncols]; self.nrows];
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                d[self.rowval[k]][j] += self.nzval[k];
            }
        }
        d
    }
}

/// A matrix under construction as `(row, col, value)` triplets; duplicates
/// are summed when it is compressed. The buffers are kept between uses so a
/// formulation can rebuild its matrices every time step without allocating.
#[derive(Debug, Clone, Default)]
pub struct TripletMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    entries: Vec<(usize, usize, f64)>,
}

impl TripletMatrix {
    /// An empty `nrows x ncols` matrix.
    pub fn new(nrows: usize, ncols: usize) -> Self {
        Self { nrows, ncols, entries: Vec::new() }
    }

    /// Clears the entries and sets a new shape, keeping the allocation.
    pub fn reset(&mut self, nrows: usize, ncols: usize) {
        self.nrows = nrows;
        self.ncols = ncols;
        self.entries.clear();
    }

    /// Adds `value` at `(row, col)`. Explicit zeros are kept (so the sparsity
    /// pattern does not depend on the data).
    ///
    /// # Panics
    /// If `(row, col)` is outside the shape: a bug in the caller, not input.
    #[inline]
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        assert!(row < self.nrows && col < self.ncols, "triplet ({row},{col}) outside {}x{}", self.nrows, self.ncols);
        self.entries.push((row, col, value));
    }

    /// Number of stored triplets (before summing duplicates).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no triplet is stored.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Compresses into `out` (overwritten, allocation reused).
    pub fn compress_into(&mut self, out: &mut CscMatrix) {
        self.entries.sort_unstable_by_key(|e| (e.1, e.0));
        out.set_zeros(self.nrows, self.ncols);
        let mut last: Option<(usize, usize)> = None;
        for &(r, c, v) in &self.entries {
            if last == Some((r, c)) {
                *out.nzval.last_mut().expect("an entry was pushed") += v;
            } else {
                out.rowval.push(r);
                out.nzval.push(v);
                out.colptr[c + 1] += 1;
                last = Some((r, c));
            }
        }
        for j in 0..self.ncols {
            out.colptr[j + 1] += out.colptr[j];
        }
    }

    /// Compresses into a new matrix.
    pub fn to_csc(&mut self) -> CscMatrix {
        let mut out = CscMatrix::default();
        self.compress_into(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_filled_in_order_make_a_valid_matrix() {
        let mut m = CscMatrix::zeros(5, 5);
        m.push_entry(0, 9.0); // overwritten by begin_columns
        m.begin_columns(3, 3);
        m.push_entry(0, 1.0);
        m.push_entry(2, 2.0);
        m.end_column();
        m.end_column();
        m.push_entry(1, 3.0);
        m.end_column();
        m.validate("m").expect("valid");
        assert_eq!(m.to_dense(), vec![vec![1.0, 0.0, 0.0], vec![0.0, 0.0, 3.0], vec![2.0, 0.0, 0.0]]);
        m.set_zeros(2, 4);
        assert_eq!(m, CscMatrix::zeros(2, 4));
    }

    #[test]
    fn triplets_sum_duplicates_and_sort() {
        let mut t = TripletMatrix::new(3, 2);
        t.push(2, 1, 1.0);
        t.push(0, 0, 2.0);
        t.push(2, 1, 0.5);
        t.push(1, 0, 0.0);
        let m = t.to_csc();
        m.validate("m").unwrap();
        assert_eq!(m.colptr, vec![0, 2, 3]);
        assert_eq!(m.rowval, vec![0, 1, 2]);
        assert_eq!(m.nzval, vec![2.0, 0.0, 1.5]);
        assert_eq!(m.to_dense(), vec![vec![2.0, 0.0], vec![0.0, 0.0], vec![0.0, 1.5]]);
    }

    #[test]
    fn validation_finds_defects() {
        let mut m = CscMatrix::zeros(2, 2);
        m.validate("P").unwrap();
        m.colptr = vec![0, 1, 1];
        assert!(m.validate("P").is_err());
        m.rowval = vec![0];
        m.nzval = vec![f64::NAN];
        assert!(matches!(m.validate("P"), Err(SolverError::NonFinite(_))));
    }
}
