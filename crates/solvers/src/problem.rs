//! The solver-neutral conic problem.

use crate::backend::SolverError;
use crate::csc::CscMatrix;

/// One cone of the product `K`, with its dimension (number of rows of `A`
/// and `b` it covers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cone {
    /// `{0}^d`: equality constraints.
    Zero(usize),
    /// `R_+^d`: inequality constraints `A x <= b`.
    Nonneg(usize),
    /// `{(t, y) in R x R^{d-1} : ||y|| <= t}`, `d >= 2`.
    Soc(usize),
    /// PSD cone of `n x n` symmetric matrices in `svec` form
    /// (`n (n + 1) / 2` rows: the upper triangle by columns, off-diagonal
    /// entries scaled by `sqrt 2`). The parameter is `n`.
    PsdTriangle(usize),
}

impl Cone {
    /// Number of rows the cone covers.
    pub fn dim(&self) -> usize {
        match *self {
            Cone::Zero(d) | Cone::Nonneg(d) | Cone::Soc(d) => d,
            Cone::PsdTriangle(n) => n * (n + 1) / 2,
        }
    }

    /// A short name for messages.
    pub fn kind(&self) -> &'static str {
        self.cone_kind().as_str()
    }

    /// The kind of the cone, without its size.
    pub fn cone_kind(&self) -> ConeKind {
        match self {
            Cone::Zero(_) => ConeKind::Zero,
            Cone::Nonneg(_) => ConeKind::Nonneg,
            Cone::Soc(_) => ConeKind::Soc,
            Cone::PsdTriangle(_) => ConeKind::PsdTriangle,
        }
    }
}

/// The kinds of [`Cone`], without sizes: what a back-end declares it takes
/// ([`crate::ConicBackend::cones`]) and a formulation declares it emits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ConeKind {
    /// [`Cone::Zero`].
    Zero,
    /// [`Cone::Nonneg`].
    Nonneg,
    /// [`Cone::Soc`].
    Soc,
    /// [`Cone::PsdTriangle`].
    PsdTriangle,
}

impl ConeKind {
    /// A short name for messages.
    pub fn as_str(&self) -> &'static str {
        match self {
            ConeKind::Zero => "zero",
            ConeKind::Nonneg => "non-negative",
            ConeKind::Soc => "second-order",
            ConeKind::PsdTriangle => "PSD-triangle",
        }
    }

    /// `kinds` as a comma-separated list, for messages.
    pub fn list(kinds: &[ConeKind]) -> String {
        kinds.iter().map(ConeKind::as_str).collect::<Vec<_>>().join(", ")
    }
}

/// `min 1/2 x'Px + q'x  s.t.  Ax + s = b, s in K`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConicProblem {
    /// Upper triangle of the symmetric PSD matrix `P` (`n x n`).
    pub p: CscMatrix,
    /// Linear cost (`n`).
    pub q: Vec<f64>,
    /// Constraint matrix (`m x n`).
    pub a: CscMatrix,
    /// Constraint right-hand side (`m`).
    pub b: Vec<f64>,
    /// The cones, in row order; their dimensions sum to `m`.
    pub cones: Vec<Cone>,
}

impl ConicProblem {
    /// Number of variables `n`.
    pub fn num_vars(&self) -> usize {
        self.q.len()
    }

    /// Number of constraint rows `m`.
    pub fn num_rows(&self) -> usize {
        self.b.len()
    }

    /// Checks dimensions, CSC invariants, that `P` is upper triangular, that
    /// every number is finite and that cone dimensions are admissible and
    /// sum to `m`.
    ///
    /// # Errors
    /// [`SolverError::InvalidProblem`] or [`SolverError::NonFinite`] naming
    /// the defect.
    pub fn validate(&self) -> Result<(), SolverError> {
        let n = self.q.len();
        let m = self.b.len();
        let dim = |msg: String| Err(SolverError::InvalidProblem(msg));
        if self.p.nrows != n || self.p.ncols != n {
            return dim(format!("P is {}x{}, expected {n}x{n} (length of q)", self.p.nrows, self.p.ncols));
        }
        if self.a.nrows != m || self.a.ncols != n {
            return dim(format!(
                "A is {}x{}, expected {m}x{n} (length of b x length of q)",
                self.a.nrows, self.a.ncols
            ));
        }
        self.p.validate("P")?;
        self.a.validate("A")?;
        if !self.p.is_upper_triangular() {
            return dim("P must be given by its upper triangle only".into());
        }
        if let Some(i) = self.q.iter().position(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite(format!("q[{i}]")));
        }
        if let Some(i) = self.b.iter().position(|v| !v.is_finite()) {
            return Err(SolverError::NonFinite(format!("b[{i}]")));
        }
        let mut total = 0;
        for (j, c) in self.cones.iter().enumerate() {
            match *c {
                Cone::Soc(d) if d < 2 => {
                    return dim(format!("cones[{j}]: a second-order cone needs dimension >= 2, got {d}"));
                }
                Cone::PsdTriangle(0) => {
                    return dim(format!("cones[{j}]: a PSD cone needs a matrix size >= 1"));
                }
                _ => {}
            }
            total += c.dim();
        }
        if total != m {
            return dim(format!("cone dimensions sum to {total}, but b has {m} rows"));
        }
        Ok(())
    }

    /// The objective `1/2 x'Px + q'x` at `x`.
    pub fn objective(&self, x: &[f64]) -> f64 {
        0.5 * self.p.quad_form_upper(x) + self.q.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
    }

    /// The slack `s = b - A x`.
    pub fn slack(&self, x: &[f64]) -> Vec<f64> {
        let mut s = Vec::new();
        self.slack_into(x, &mut s);
        s
    }

    /// [`ConicProblem::slack`] into `out` (its buffer reused).
    pub fn slack_into(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clone_from(&self.b);
        self.a.mul_add(x, -1.0, out);
    }

    /// Largest violation of `s = b - Ax in K` at `x` (0 when feasible). For a
    /// PSD cone the violation is estimated from the diagonal only (a cheap
    /// necessary condition); use it for reporting, not for proofs.
    pub fn max_violation(&self, x: &[f64]) -> f64 {
        let s = self.slack(x);
        let mut row = 0;
        let mut worst: f64 = 0.0;
        for c in &self.cones {
            let d = c.dim();
            let part = &s[row..row + d];
            let v = match c {
                Cone::Zero(_) => part.iter().map(|v| v.abs()).fold(0.0, f64::max),
                Cone::Nonneg(_) => part.iter().map(|v| (-v).max(0.0)).fold(0.0, f64::max),
                Cone::Soc(_) => {
                    let norm = part[1..].iter().map(|v| v * v).sum::<f64>().sqrt();
                    (norm - part[0]).max(0.0)
                }
                Cone::PsdTriangle(n) => {
                    let mut idx = 0;
                    let mut w: f64 = 0.0;
                    for j in 0..*n {
                        idx += j;
                        w = w.max(-part[idx]);
                        idx += 1;
                    }
                    w.max(0.0)
                }
            };
            worst = worst.max(v);
            row += d;
        }
        worst
    }
}

/// The sparsity of a program's `P` and `A`: what a back-end's symbolic
/// set-up depends on. A back-end keeps the pattern it was set up for, and a
/// program that [`matches`](Self::matches) it only changes values, so the
/// stored workspace is updated instead of rebuilt.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Pattern {
    p: CscMatrix,
    a: CscMatrix,
}

impl Pattern {
    /// The pattern of `problem` (its values are not kept).
    pub fn of(problem: &ConicProblem) -> Self {
        let shape = |m: &CscMatrix| CscMatrix {
            nrows: m.nrows,
            ncols: m.ncols,
            colptr: m.colptr.clone(),
            rowval: m.rowval.clone(),
            nzval: Vec::new(),
        };
        Self { p: shape(&problem.p), a: shape(&problem.a) }
    }

    /// Whether `problem` has this pattern (same shapes, same stored
    /// positions; the values may differ).
    pub fn matches(&self, problem: &ConicProblem) -> bool {
        self.p.same_pattern(&problem.p) && self.a.same_pattern(&problem.a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pattern_matches_new_values_and_not_a_new_entry() {
        let problem = ConicProblem {
            p: CscMatrix { nrows: 2, ncols: 2, colptr: vec![0, 1, 2], rowval: vec![0, 1], nzval: vec![1.0, 2.0] },
            q: vec![0.0, 0.0],
            a: CscMatrix { nrows: 1, ncols: 2, colptr: vec![0, 1, 1], rowval: vec![0], nzval: vec![1.0] },
            b: vec![1.0],
            cones: vec![Cone::Nonneg(1)],
        };
        let pattern = Pattern::of(&problem);
        assert!(pattern.matches(&problem));
        let mut values = problem.clone();
        values.p.nzval = vec![5.0, 6.0];
        values.a.nzval = vec![-3.0];
        assert!(pattern.matches(&values));
        let mut entry = problem.clone();
        entry.a = CscMatrix { nrows: 1, ncols: 2, colptr: vec![0, 1, 2], rowval: vec![0, 0], nzval: vec![1.0, 1.0] };
        assert!(!pattern.matches(&entry));
        let mut taller = problem;
        taller.a.nrows = 2;
        assert!(!pattern.matches(&taller));
    }
}
