//! Errors of the μ engine: bad input (a structure that is not one, a matrix that does not fit
//! it, non-finite entries, settings out of range) and decompositions that failed. A bound
//! solver that stops at its iteration limit is not an error: it is a status in
//! [`super::MuBounds`] with the best bound found.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum MuError {
    #[error("the block structure is empty: give at least one block")]
    EmptyStructure,
    #[error("block {index} has a zero size ({what} = 0): every size must be at least 1")]
    ZeroSizeBlock { index: usize, what: &'static str },
    #[error(
        "Q is {rows}×{cols} but the block structure needs a {expected_rows}×{expected_cols} \
         matrix (rows = Σ block columns, columns = Σ block rows, since Δ is (Σ rows)×(Σ cols))"
    )]
    Dimension {
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
    },
    #[error("Q holds a non-finite entry (NaN or ±Inf) at ({row}, {col})")]
    NonFinite { row: usize, col: usize },
    #[error("the perturbation parts do not fit the structure: {reason}")]
    Parts { reason: String },
    #[error("setting `{field}` is invalid: {reason}")]
    Settings { field: &'static str, reason: String },
    #[error("the warm start does not fit this problem: {reason}")]
    WarmStart { reason: String },
    #[error("the sweep has {omegas} frequencies but {matrices} matrices")]
    SweepLength { omegas: usize, matrices: usize },
    /// A figure of valid input that f64 cannot hold: the bounds scale with Q (see
    /// `mu::range`), so a rescaled Q gives them.
    #[error(
        "{what} is about 2^{log2:.0}, outside the range of f64 numbers (2^-1074 to 2^1024): \
         {advice}"
    )]
    OutOfRange {
        what: &'static str,
        log2: f64,
        advice: &'static str,
    },
    #[error("{what} did not converge on a problem of size {size}")]
    NoConvergence { what: &'static str, size: usize },
    /// The LMI bounds' conic problem (`mu::lmi`) was rejected: bad settings, or a bug of
    /// the formulation.
    #[error(transparent)]
    Lmi(#[from] crate::lmi::LmiError),
    /// The run was stopped from outside between two steps ([`crate::interrupt`]).
    #[error(transparent)]
    Stopped(#[from] crate::interrupt::Stopped),
}

/// A decomposition inside a bound: a non-finite entry there (Q itself is checked first) or
/// no convergence, both failures of the solve.
impl From<crate::linalg::LinalgError> for MuError {
    fn from(e: crate::linalg::LinalgError) -> Self {
        use crate::linalg::LinalgError;
        match e {
            LinalgError::NonFinite { row, col, .. } => MuError::NonFinite { row, col },
            LinalgError::NoConvergence { what, rows, cols } => MuError::NoConvergence {
                what,
                size: rows.max(cols),
            },
        }
    }
}

impl MuError {
    /// 2 for input the engine cannot take (a structure, a matrix or a warm start of the
    /// wrong shape, non-finite entries, settings out of range), 1 for valid input whose
    /// solve failed (a decomposition that did not converge, a figure beyond f64)
    /// (architecture.md).
    pub fn exit_code(&self) -> i32 {
        match self {
            MuError::EmptyStructure
            | MuError::ZeroSizeBlock { .. }
            | MuError::Dimension { .. }
            | MuError::NonFinite { .. }
            | MuError::Parts { .. }
            | MuError::Settings { .. }
            | MuError::WarmStart { .. }
            | MuError::SweepLength { .. }
            | MuError::Lmi(crate::lmi::LmiError::Settings { .. }) => 2,
            MuError::OutOfRange { .. }
            | MuError::NoConvergence { .. }
            | MuError::Lmi(_)
            | MuError::Stopped(_) => 1,
        }
    }

    /// What the user can do about a failed solve, to follow its cause ("" where the message
    /// says it already).
    pub fn advice(&self) -> &'static str {
        match self {
            MuError::NoConvergence { .. } => {
                "; the matrix is too ill-conditioned for that decomposition: check it for \
                 entries that differ by many orders of magnitude (a unit or scaling error), or \
                 rescale its rows and columns block by block (μ is unchanged by D Q D⁻¹ with D \
                 commuting with the structure)"
            }
            _ => "",
        }
    }
}
