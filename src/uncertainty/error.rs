//! Errors and warnings of the uncertainty models. A violated assumption (sampled plants
//! that change their number of unstable poles) is data reported by
//! [`super::assumptions`], and a warning here, never an error and never hidden.

use crate::model::ModelError;
use crate::mu::MuError;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum UncertaintyError {
    #[error(
        "the number of random parameter samples is 0; Δa* = {{G^i − Ḡ}} needs at least one \
         sample (the seed uses 200; set [analysis] samples)"
    )]
    ZeroSamples,
    #[error("the frequency grid is empty; give at least one frequency")]
    EmptyGrid,
    #[error(
        "the analysis needs a rigid-body model: add [rigid] residualize = [...] naming the \
         elastic states to residualize (for Mach 8: [\"eta\", \"eta_dot\"])"
    )]
    NoRigidStates,
    /// The structured μ of Q22 failed: on a structure or settings the engine cannot take
    /// (exit code 2) or in a solve (exit code 1), as [`MuError::exit_code`] tells.
    #[error("μ of the structured Q22 failed: {0}")]
    Mu(#[from] MuError),
    #[error(
        "controller {which} is {rows}×{cols} at ω = {omega_rad_s} rad/s, but it must be \
         {expected_rows}×{expected_cols} (plant inputs × plant outputs, u = −K y)"
    )]
    GainDimension {
        which: &'static str,
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
        omega_rad_s: f64,
    },
    #[error(
        "controller {which} has {given} frequency points but the grid has {expected}; give \
         one m×p matrix per grid frequency"
    )]
    GainGridLength {
        which: &'static str,
        given: usize,
        expected: usize,
    },
    #[error(
        "I + K·G is singular at ω = {omega_rad_s} rad/s: the nominal closed loop has a pole \
         on the imaginary axis there, so Q22 is not defined; move the grid or change K"
    )]
    SingularReturnDifference { omega_rad_s: f64 },
    #[error(
        "I + K·D is singular: the feedback loop u = −K (C x + D u) is not well posed for this K"
    )]
    IllPosedLoop,
    #[error(
        "the frequency responses have {given} points but the grid has {expected} (they must be \
         computed on the same grid)"
    )]
    GridMismatch { given: usize, expected: usize },
    #[error(
        "{what} is {rows}×{cols} but must be {expected_rows}×{expected_cols} (Δa is p×m, \
         Q22 m×p: plant outputs × inputs and back)"
    )]
    ShapeMismatch {
        what: &'static str,
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
    },
    #[error("parameter vector has {given} values for {expected} parameters")]
    DeltaLength { given: usize, expected: usize },
    #[error("{0}; the first-order LFT (`[analysis] lft = \"first_order\"`) does not need one")]
    NoExactLft(String),
    #[error("the exact LFT is not well posed at a checked point of the parameter box (I − M22 Δ is singular)")]
    ExactLftIllPosed,
    #[error(transparent)]
    Model(#[from] ModelError),
}

impl UncertaintyError {
    /// 1 for a failed analysis (a singular or ill-posed loop for a given controller, a μ
    /// solve that failed), 2 for bad input (architecture.md).
    pub fn exit_code(&self) -> i32 {
        match self {
            UncertaintyError::SingularReturnDifference { .. } | UncertaintyError::IllPosedLoop => 1,
            UncertaintyError::Mu(e) => e.exit_code(),
            _ => 2,
        }
    }
}

/// Things that are allowed but that a reader must see.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UncertaintyWarning {
    /// No matrix entry depends on this parameter: its block in Eq. (8) is empty.
    ParameterWithoutEffect { parameter: String },
    /// Some sampled plants have a different number of unstable poles than Ḡ: the ranges
    /// are so large that the Nyquist assumption of the additive model fails.
    UnstablePoleCountChanges {
        nominal: usize,
        differing_samples: usize,
        samples: usize,
    },
}

impl std::fmt::Display for UncertaintyWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UncertaintyWarning::ParameterWithoutEffect { parameter } => write!(
                f,
                "no entry of A, B, C or D depends on parameter `{parameter}`; it adds nothing \
                 to the uncertainty (add a [[dependence]] rule or remove the parameter)"
            ),
            UncertaintyWarning::UnstablePoleCountChanges {
                nominal,
                differing_samples,
                samples,
            } => write!(
                f,
                "{differing_samples} of {samples} sampled plants do not have the nominal \
                 {nominal} unstable poles: the parameter ranges change the number of unstable \
                 poles, so the Nyquist-based additive criteria do not apply to them"
            ),
        }
    }
}
