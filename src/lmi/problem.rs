//! The LMI description: real decision variables, a linear objective, Hermitian (or real
//! symmetric) LMIs with sparse coefficient matrices, and linear (in)equalities.

use std::ops::Range;

use faer::{c64, MatRef};

use super::error::{LmiError, MatrixError};
use crate::linalg::{CMat, Tolerance};

/// How far from Hermitian a dense matrix may be and still be accepted (and
/// symmetrised): `|F_ij − conj(F_ji)| ≤ rel · max|F|`. Coefficients computed as
/// `Q^H E Q` in floating point are Hermitian only to round-off.
pub const HERMITIAN_TOLERANCE: Tolerance = Tolerance::new(0.0, 1e-10);

/// A Hermitian matrix stored by its nonzero upper-triangle entries `(i, j, F_ij)`,
/// `i ≤ j`, sorted by column then row, each position once. Diagonal entries are real.
/// Most coefficient matrices of μ problems (`X ⪰ I`, block-diagonal scalings) touch only
/// a few entries, so only those are kept.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseHermitian {
    order: usize,
    entries: Vec<(usize, usize, c64)>,
}

impl SparseHermitian {
    /// The zero matrix of order `order`.
    pub fn zeros(order: usize) -> Self {
        Self {
            order,
            entries: Vec::new(),
        }
    }

    /// The identity of order `order`.
    pub fn identity(order: usize) -> Self {
        Self {
            order,
            entries: (0..order).map(|i| (i, i, c64::new(1.0, 0.0))).collect(),
        }
    }

    /// From a dense complex matrix, Hermitian within [`HERMITIAN_TOLERANCE`]; the
    /// stored upper triangle is the average `(F_ij + conj(F_ji))/2`.
    pub fn from_dense(m: MatRef<'_, c64>) -> Result<Self, MatrixError> {
        Self::from_dense_with(m, HERMITIAN_TOLERANCE)
    }

    /// [`from_dense`](Self::from_dense) with an explicit tolerance, relative to max|F|.
    pub fn from_dense_with(m: MatRef<'_, c64>, tol: Tolerance) -> Result<Self, MatrixError> {
        let (rows, cols) = (m.nrows(), m.ncols());
        if rows != cols {
            return Err(MatrixError::NotSquare { rows, cols });
        }
        let mut scale = 0.0f64;
        for j in 0..cols {
            for i in 0..rows {
                let z = m[(i, j)];
                if !(z.re.is_finite() && z.im.is_finite()) {
                    return Err(MatrixError::NonFinite { row: i, col: j });
                }
                scale = scale.max(z.norm());
            }
        }
        let allowed = tol.bound(scale);
        let mut entries = Vec::new();
        for j in 0..cols {
            for i in 0..=j {
                let (a, b) = (m[(i, j)], m[(j, i)].conj());
                let deviation = (a - b).norm();
                if deviation > allowed {
                    return Err(if i == j {
                        MatrixError::ComplexDiagonal {
                            index: i,
                            imag: a.im,
                        }
                    } else {
                        MatrixError::NotHermitian {
                            row: i,
                            col: j,
                            deviation,
                            allowed,
                        }
                    });
                }
                let mut v = (a + b) * 0.5;
                if i == j {
                    v.im = 0.0;
                }
                if v != c64::new(0.0, 0.0) {
                    entries.push((i, j, v));
                }
            }
        }
        Ok(Self {
            order: rows,
            entries,
        })
    }

    /// From a dense real matrix, symmetric within [`HERMITIAN_TOLERANCE`].
    pub fn from_dense_real(m: MatRef<'_, f64>) -> Result<Self, MatrixError> {
        let c = CMat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0));
        Self::from_dense(c.as_ref())
    }

    /// From entries `(i, j, F_ij)` of either triangle (a lower one, `i > j`, stands for
    /// its conjugate at `(j, i)`); repeated positions are summed. Diagonal entries must
    /// be real.
    pub fn from_entries(
        order: usize,
        entries: impl IntoIterator<Item = (usize, usize, c64)>,
    ) -> Result<Self, MatrixError> {
        let mut upper = Vec::new();
        for (i, j, v) in entries {
            if i >= order || j >= order {
                return Err(MatrixError::EntryOutOfRange {
                    row: i,
                    col: j,
                    order,
                });
            }
            if !(v.re.is_finite() && v.im.is_finite()) {
                return Err(MatrixError::NonFinite { row: i, col: j });
            }
            if i == j && v.im != 0.0 {
                return Err(MatrixError::ComplexDiagonal {
                    index: i,
                    imag: v.im,
                });
            }
            upper.push(if i <= j { (i, j, v) } else { (j, i, v.conj()) });
        }
        Ok(Self::from_upper_unchecked(order, upper))
    }

    /// Sort by (column, row), sum repeats, drop zeros.
    fn from_upper_unchecked(order: usize, mut upper: Vec<(usize, usize, c64)>) -> Self {
        upper.sort_by_key(|&(i, j, _)| (j, i));
        let mut entries: Vec<(usize, usize, c64)> = Vec::with_capacity(upper.len());
        for (i, j, v) in upper {
            match entries.last_mut() {
                Some(last) if last.0 == i && last.1 == j => last.2 += v,
                _ => entries.push((i, j, v)),
            }
        }
        entries.retain(|e| e.2 != c64::new(0.0, 0.0));
        Self { order, entries }
    }

    pub fn order(&self) -> usize {
        self.order
    }

    /// The nonzero upper-triangle entries `(i, j, F_ij)`, `i ≤ j`.
    pub fn entries(&self) -> &[(usize, usize, c64)] {
        &self.entries
    }

    /// Whether every entry is real (the matrix is real symmetric).
    pub fn is_real(&self) -> bool {
        self.entries.iter().all(|e| e.2.im == 0.0)
    }

    /// max |F_ij|.
    pub fn max_abs(&self) -> f64 {
        self.entries.iter().map(|e| e.2.norm()).fold(0.0, f64::max)
    }

    /// `a·self + b·other` (same order; checked by the caller).
    fn axpby(&self, a: f64, other: &Self, b: f64) -> Self {
        let upper = self
            .entries
            .iter()
            .map(|&(i, j, v)| (i, j, v * a))
            .chain(other.entries.iter().map(|&(i, j, v)| (i, j, v * b)))
            .collect();
        Self::from_upper_unchecked(self.order, upper)
    }

    /// `a·self`.
    pub fn scaled(&self, a: f64) -> Self {
        self.axpby(a, &Self::zeros(self.order), 0.0)
    }

    /// The dense Hermitian matrix.
    pub fn to_dense(&self) -> CMat {
        let mut m = CMat::zeros(self.order, self.order);
        for &(i, j, v) in &self.entries {
            m[(i, j)] = v;
            m[(j, i)] = v.conj();
        }
        m
    }
}

/// One LMI `F(x) = F0 + Σ_i x_i F_i ⪰ 0` with Hermitian `F0, F_i` of order `order`.
/// Only the nonzero `F_i` are stored. When every matrix is real the LMI is a real
/// symmetric one (cone of order `order`); otherwise it is posed through the real
/// embedding (cone of order `2·order`, see [`super::svec`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Lmi {
    order: usize,
    constant: SparseHermitian,
    /// `(variable, F_i)`, sorted by variable, each variable once.
    terms: Vec<(usize, SparseHermitian)>,
}

impl Lmi {
    /// `0 ⪰ 0` of order `order ≥ 1`; add the constant and terms next.
    pub fn new(order: usize) -> Result<Self, MatrixError> {
        if order == 0 {
            return Err(MatrixError::Empty);
        }
        Ok(Self {
            order,
            constant: SparseHermitian::zeros(order),
            terms: Vec::new(),
        })
    }

    fn check_order(&self, variable: Option<usize>, m: &SparseHermitian) -> Result<(), LmiError> {
        if m.order != self.order {
            return Err(LmiError::SizeMismatch {
                lmi: None,
                variable,
                expected: self.order,
                got: m.order,
            });
        }
        Ok(())
    }

    /// Add `m` to the constant term F0.
    pub fn add_constant(&mut self, m: &SparseHermitian) -> Result<(), LmiError> {
        self.check_order(None, m)?;
        self.constant = self.constant.axpby(1.0, m, 1.0);
        Ok(())
    }

    /// Add `m` to the coefficient `F_variable` of `x[variable]`.
    pub fn add_term(&mut self, variable: usize, m: &SparseHermitian) -> Result<(), LmiError> {
        self.check_order(Some(variable), m)?;
        match self.terms.binary_search_by_key(&variable, |t| t.0) {
            Ok(k) => {
                let sum = self.terms[k].1.axpby(1.0, m, 1.0);
                self.terms[k].1 = sum;
            }
            Err(k) => self.terms.insert(k, (variable, m.clone())),
        }
        Ok(())
    }

    pub fn order(&self) -> usize {
        self.order
    }

    pub fn constant(&self) -> &SparseHermitian {
        &self.constant
    }

    /// `(variable, F_variable)` for every variable with a stored coefficient.
    pub fn terms(&self) -> &[(usize, SparseHermitian)] {
        &self.terms
    }

    /// Whether every matrix is real, so no complex embedding is needed.
    pub fn is_real(&self) -> bool {
        self.constant.is_real() && self.terms.iter().all(|t| t.1.is_real())
    }

    /// Order of the PSD cone that poses it: `order`, or `2·order` when complex.
    pub fn cone_order(&self) -> usize {
        if self.is_real() {
            self.order
        } else {
            2 * self.order
        }
    }

    /// The dense `F(x)` (variables without a term are ignored; `x` must cover every
    /// variable that has one).
    pub fn evaluate(&self, x: &[f64]) -> CMat {
        let mut f = self.constant.to_dense();
        for (k, m) in &self.terms {
            let xk = x[*k];
            for &(i, j, v) in m.entries() {
                f[(i, j)] += v * xk;
                if i != j {
                    f[(j, i)] += v.conj() * xk;
                }
            }
        }
        f
    }
}

/// A linear constraint `Σ a_k x_k (= or ≤) rhs`, coefficients `(k, a_k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearConstraint {
    pub coefficients: Vec<(usize, f64)>,
    pub rhs: f64,
}

/// A named, contiguous range of decision variables (e.g. the entries of one scaling
/// block).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VariableGroup {
    pub name: String,
    pub range: Range<usize>,
}

/// minimize c·x over x ∈ R^N subject to Hermitian LMIs F0 + Σ x_i F_i ⪰ 0, equalities
/// a·x = b and inequalities a·x ≤ b. Input is validated as it is added, so a problem
/// that exists is well formed and [`to_clarabel`](Self::to_clarabel) cannot fail.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LmiProblem {
    groups: Vec<VariableGroup>,
    objective: Vec<f64>,
    lmis: Vec<Lmi>,
    equalities: Vec<LinearConstraint>,
    inequalities: Vec<LinearConstraint>,
}

impl LmiProblem {
    /// A problem with no variables yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A problem with `n` variables in one group named `x`.
    pub fn with_variables(n: usize) -> Self {
        let mut p = Self::new();
        p.add_variables("x", n);
        p
    }

    /// Append `count` variables named `name` (objective coefficient 0); returns their
    /// indices.
    pub fn add_variables(&mut self, name: &str, count: usize) -> Range<usize> {
        let start = self.objective.len();
        let range = start..start + count;
        self.objective.resize(start + count, 0.0);
        self.groups.push(VariableGroup {
            name: name.to_string(),
            range: range.clone(),
        });
        range
    }

    /// Append one variable; returns its index.
    pub fn add_variable(&mut self, name: &str) -> usize {
        self.add_variables(name, 1).start
    }

    /// Number of decision variables N.
    pub fn n_vars(&self) -> usize {
        self.objective.len()
    }

    pub fn groups(&self) -> &[VariableGroup] {
        &self.groups
    }

    /// The first group called `name`.
    pub fn group(&self, name: &str) -> Option<Range<usize>> {
        self.groups
            .iter()
            .find(|g| g.name == name)
            .map(|g| g.range.clone())
    }

    fn check_var(&self, index: usize) -> Result<(), LmiError> {
        if index >= self.n_vars() {
            return Err(LmiError::VariableOutOfRange {
                index,
                n_vars: self.n_vars(),
            });
        }
        Ok(())
    }

    /// Set the whole objective c (length N); the problem minimizes c·x.
    pub fn set_objective(&mut self, c: &[f64]) -> Result<(), LmiError> {
        if c.len() != self.n_vars() {
            return Err(LmiError::ObjectiveLength {
                expected: self.n_vars(),
                got: c.len(),
            });
        }
        if let Some(index) = c.iter().position(|v| !v.is_finite()) {
            return Err(LmiError::NonFiniteCoefficient {
                what: "objective",
                index,
            });
        }
        self.objective.copy_from_slice(c);
        Ok(())
    }

    /// Set one objective coefficient c_index.
    pub fn set_objective_coefficient(&mut self, index: usize, value: f64) -> Result<(), LmiError> {
        self.check_var(index)?;
        if !value.is_finite() {
            return Err(LmiError::NonFiniteCoefficient {
                what: "objective",
                index,
            });
        }
        self.objective[index] = value;
        Ok(())
    }

    pub fn objective(&self) -> &[f64] {
        &self.objective
    }

    /// Add an LMI; returns its index among the LMIs.
    pub fn add_lmi(&mut self, lmi: Lmi) -> Result<usize, LmiError> {
        for (k, _) in lmi.terms() {
            self.check_var(*k)?;
        }
        self.lmis.push(lmi);
        Ok(self.lmis.len() - 1)
    }

    /// Add `F0 + Σ x_k F_k ⪰ 0` from dense complex Hermitian matrices (within
    /// [`HERMITIAN_TOLERANCE`]); returns its index among the LMIs.
    pub fn add_hermitian_lmi(
        &mut self,
        f0: MatRef<'_, c64>,
        terms: &[(usize, MatRef<'_, c64>)],
    ) -> Result<usize, LmiError> {
        self.add_dense(f0, terms, SparseHermitian::from_dense)
    }

    /// Add `F0 + Σ x_k F_k ⪰ 0` from dense real symmetric matrices; returns its index.
    pub fn add_symmetric_lmi(
        &mut self,
        f0: MatRef<'_, f64>,
        terms: &[(usize, MatRef<'_, f64>)],
    ) -> Result<usize, LmiError> {
        self.add_dense(f0, terms, SparseHermitian::from_dense_real)
    }

    fn add_dense<'a, T: 'a>(
        &mut self,
        f0: MatRef<'a, T>,
        terms: &[(usize, MatRef<'a, T>)],
        convert: impl Fn(MatRef<'a, T>) -> Result<SparseHermitian, MatrixError>,
    ) -> Result<usize, LmiError> {
        let index = self.lmis.len();
        let ctx = |variable: Option<usize>| {
            move |e: LmiError| match e {
                LmiError::SizeMismatch { expected, got, .. } => LmiError::SizeMismatch {
                    lmi: Some(index),
                    variable,
                    expected,
                    got,
                },
                other => other,
            }
        };
        let wrap = |variable: Option<usize>| {
            move |source: MatrixError| LmiError::Matrix {
                lmi: Some(index),
                variable,
                source,
            }
        };
        let c = convert(f0).map_err(wrap(None))?;
        let mut lmi = Lmi::new(c.order()).map_err(wrap(None))?;
        lmi.add_constant(&c).map_err(ctx(None))?;
        for &(k, m) in terms {
            self.check_var(k)?;
            let f = convert(m).map_err(wrap(Some(k)))?;
            lmi.add_term(k, &f).map_err(ctx(Some(k)))?;
        }
        self.add_lmi(lmi)
    }

    fn linear(
        &self,
        what: &'static str,
        coefficients: &[(usize, f64)],
        rhs: f64,
    ) -> Result<LinearConstraint, LmiError> {
        for &(k, a) in coefficients {
            self.check_var(k)?;
            if !a.is_finite() {
                return Err(LmiError::NonFiniteCoefficient { what, index: k });
            }
        }
        if !rhs.is_finite() {
            return Err(LmiError::NonFiniteRhs { what });
        }
        Ok(LinearConstraint {
            coefficients: coefficients.to_vec(),
            rhs,
        })
    }

    /// Add `Σ a_k x_k = rhs`; returns its index among the equalities.
    pub fn add_equality(
        &mut self,
        coefficients: &[(usize, f64)],
        rhs: f64,
    ) -> Result<usize, LmiError> {
        let c = self.linear("equality", coefficients, rhs)?;
        self.equalities.push(c);
        Ok(self.equalities.len() - 1)
    }

    /// Add `Σ a_k x_k ≤ rhs`; returns its index among the inequalities.
    pub fn add_inequality(
        &mut self,
        coefficients: &[(usize, f64)],
        rhs: f64,
    ) -> Result<usize, LmiError> {
        let c = self.linear("inequality", coefficients, rhs)?;
        self.inequalities.push(c);
        Ok(self.inequalities.len() - 1)
    }

    pub fn lmis(&self) -> &[Lmi] {
        &self.lmis
    }

    pub fn equalities(&self) -> &[LinearConstraint] {
        &self.equalities
    }

    pub fn inequalities(&self) -> &[LinearConstraint] {
        &self.inequalities
    }
}
