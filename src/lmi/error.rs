//! Errors of the LMI adapter: bad input only. A solve that ends infeasible or at its
//! iteration limit is a [`LmiStatus`](super::LmiStatus), not an error.

use thiserror::Error;

/// A coefficient matrix that cannot be an LMI term.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MatrixError {
    #[error("an LMI matrix must be square, got {rows}×{cols}")]
    NotSquare { rows: usize, cols: usize },
    #[error("entry ({row}, {col}) is not finite")]
    NonFinite { row: usize, col: usize },
    #[error(
        "not Hermitian at ({row}, {col}): |F[{row},{col}] − conj(F[{col},{row}])| = {deviation:e} \
         exceeds {allowed:e}; symmetrise the matrix before passing it"
    )]
    NotHermitian {
        row: usize,
        col: usize,
        deviation: f64,
        allowed: f64,
    },
    #[error("diagonal entry ({index}, {index}) has imaginary part {imag:e}; a Hermitian diagonal is real")]
    ComplexDiagonal { index: usize, imag: f64 },
    #[error("entry ({row}, {col}) lies outside an {order}×{order} matrix")]
    EntryOutOfRange {
        row: usize,
        col: usize,
        order: usize,
    },
    #[error("an LMI must have order at least 1")]
    Empty,
}

/// Bad input to an [`LmiProblem`](super::LmiProblem) or its settings.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LmiError {
    /// A matrix of LMI number `lmi` (when known): the coefficient of `x[variable]`, or
    /// the constant term when `lmi` is known and `variable` is `None`.
    #[error("{}: {source}", matrix_context(*lmi, *variable))]
    Matrix {
        lmi: Option<usize>,
        variable: Option<usize>,
        #[source]
        source: MatrixError,
    },
    #[error(
        "{}: order {got}, but the LMI has order {expected}",
        matrix_context(*lmi, *variable)
    )]
    SizeMismatch {
        lmi: Option<usize>,
        variable: Option<usize>,
        expected: usize,
        got: usize,
    },
    #[error(
        "variable index {index} out of range: the problem has {n_vars} variables (add them first)"
    )]
    VariableOutOfRange { index: usize, n_vars: usize },
    #[error("objective has {got} coefficients, the problem has {expected} variables")]
    ObjectiveLength { expected: usize, got: usize },
    #[error("{what}: coefficient of x[{index}] is not finite")]
    NonFiniteCoefficient { what: &'static str, index: usize },
    #[error("{what}: right-hand side is not finite")]
    NonFiniteRhs { what: &'static str },
    #[error("setting `{field}` {reason}")]
    Settings { field: &'static str, reason: String },
    /// clarabel refused the data (a bug of this adapter if it happens).
    #[error("clarabel rejected the problem data: {0}")]
    Solver(String),
}

fn matrix_context(lmi: Option<usize>, variable: Option<usize>) -> String {
    match (lmi, variable) {
        (None, None) => "LMI matrix".to_string(),
        (None, Some(v)) => format!("LMI coefficient of x[{v}]"),
        (Some(k), None) => format!("LMI {k}, constant term"),
        (Some(k), Some(v)) => format!("LMI {k}, coefficient of x[{v}]"),
    }
}

impl From<MatrixError> for LmiError {
    fn from(source: MatrixError) -> Self {
        LmiError::Matrix {
            lmi: None,
            variable: None,
            source,
        }
    }
}
