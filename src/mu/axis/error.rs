//! Errors of the axis certificate: input that cannot be certified (a closed loop that is
//! not stable, a system or scalings that do not fit the structure, settings out of range),
//! a failure of a μ solve or a decomposition inside it, and a cover that could not be
//! completed within its limits.

use thiserror::Error;

use crate::model::ModelError;
use crate::mu::MuError;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum AxisError {
    #[error(
        "the closed loop has the pole {re} {sign} {im_abs}j, not in the open left half-plane: \
         the axis certificate proves a bound on sup_ω μ(M(jω)) only for a stable M"
    )]
    NotHurwitz { re: f64, sign: char, im_abs: f64 },
    #[error(
        "M(s) has {outputs} outputs and {inputs} inputs but the block structure needs \
         {expected_outputs} outputs (Σ block columns) and {expected_inputs} inputs (Σ block rows)"
    )]
    Shape {
        outputs: usize,
        inputs: usize,
        expected_outputs: usize,
        expected_inputs: usize,
    },
    #[error("the scalings do not fit: {reason}")]
    Scalings { reason: String },
    #[error("setting `{field}` is invalid: {reason}")]
    Settings { field: &'static str, reason: String },
    #[error("the level β = {beta} is invalid: it must be finite and > 0")]
    Level { beta: f64 },
    #[error(
        "the cover stopped at ω = {frontier_rad_s} rad/s with {intervals} intervals: {why}; \
         raise `{setting}` or loosen `level_tol`"
    )]
    Incomplete {
        frontier_rad_s: f64,
        intervals: usize,
        why: &'static str,
        setting: &'static str,
    },
    #[error(transparent)]
    Mu(#[from] MuError),
    #[error(transparent)]
    Model(#[from] ModelError),
}

impl From<crate::linalg::LinalgError> for AxisError {
    fn from(e: crate::linalg::LinalgError) -> Self {
        AxisError::Mu(MuError::from(e))
    }
}
