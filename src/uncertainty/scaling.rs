//! Signal scaling of the uncertainty models, G_s = S_out⁻¹ G S_in with
//! S = diag(scales) (the seed insists on scaled signals, Eqs. (3a)/(3b)). Only the plant
//! inputs u and outputs y are scaled; states and the LFT channels d, z are not.

use crate::model::{ModelError, StateSpace};
use crate::problem::Problem;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingKind {
    /// the problem's signal scales
    Scaled,
    /// physical units (all scales 1)
    Raw,
}

/// Input and output scales and which kind they are.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SignalScaling {
    pub kind: ScalingKind,
    pub input: Vec<f64>,
    pub output: Vec<f64>,
}

impl SignalScaling {
    /// The problem's scales (the default of every analysis).
    pub fn scaled(problem: &Problem) -> Self {
        Self {
            kind: ScalingKind::Scaled,
            input: problem.input_scales(),
            output: problem.output_scales(),
        }
    }
    /// Physical units.
    pub fn raw(inputs: usize, outputs: usize) -> Self {
        Self {
            kind: ScalingKind::Raw,
            input: vec![1.0; inputs],
            output: vec![1.0; outputs],
        }
    }
    /// Scaled unless `unscaled` (the CLI flag).
    pub fn from_problem(problem: &Problem, unscaled: bool) -> Self {
        if unscaled {
            Self::raw(problem.inputs.len(), problem.outputs.len())
        } else {
            Self::scaled(problem)
        }
    }
    /// S_out⁻¹ G S_in (a clone for raw units).
    pub fn apply(&self, sys: &StateSpace) -> Result<StateSpace, ModelError> {
        match self.kind {
            ScalingKind::Raw if self.input.iter().chain(&self.output).all(|&s| s == 1.0) => {
                Ok(sys.clone())
            }
            _ => sys.scaled(&self.input, &self.output),
        }
    }
}
