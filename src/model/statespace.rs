//! A state-space model ẋ = A x + B u, y = C x + D u with named states, inputs and
//! outputs, A n×n, B n×m, C p×n, D p×m, all entries finite.

#![allow(non_snake_case)]

use super::ModelError;
use crate::linalg::RMat;

/// A validated LTI model with named signals.
#[derive(Debug, Clone)]
pub struct StateSpace {
    A: RMat,
    B: RMat,
    C: RMat,
    D: RMat,
    states: Vec<String>,
    inputs: Vec<String>,
    outputs: Vec<String>,
}

fn check_dims(
    matrix: &'static str,
    m: &RMat,
    rows: usize,
    cols: usize,
    why: &'static str,
) -> Result<(), ModelError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(ModelError::Dimension {
            matrix,
            rows: m.nrows(),
            cols: m.ncols(),
            expected_rows: rows,
            expected_cols: cols,
            why,
        });
    }
    for j in 0..cols {
        for i in 0..rows {
            if !m[(i, j)].is_finite() {
                return Err(ModelError::NonFinite {
                    matrix,
                    row: i + 1,
                    col: j + 1,
                });
            }
        }
    }
    Ok(())
}

fn check_names(kind: &'static str, names: &[String], expected: usize) -> Result<(), ModelError> {
    if names.len() != expected {
        return Err(ModelError::NameCount {
            kind,
            given: names.len(),
            expected,
        });
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ModelError::DuplicateName {
                kind,
                name: n.clone(),
            });
        }
    }
    Ok(())
}

fn default_names(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("{prefix}{i}")).collect()
}

impl StateSpace {
    /// Builds a model, checking that A is square, B, C, D conform and all entries are finite.
    pub fn new(A: RMat, B: RMat, C: RMat, D: RMat) -> Result<Self, ModelError> {
        let n = A.nrows();
        let (m, p) = (B.ncols(), C.nrows());
        let states = default_names("x", n);
        let inputs = default_names("u", m);
        let outputs = default_names("y", p);
        Self::with_names(A, B, C, D, states, inputs, outputs)
    }

    /// Builds a model with signal names (unique within each kind).
    pub fn with_names(
        A: RMat,
        B: RMat,
        C: RMat,
        D: RMat,
        states: Vec<String>,
        inputs: Vec<String>,
        outputs: Vec<String>,
    ) -> Result<Self, ModelError> {
        let n = A.nrows();
        check_dims("A", &A, n, n, "A must be square")?;
        let m = B.ncols();
        check_dims("B", &B, n, m, "B has one row per state")?;
        let p = C.nrows();
        check_dims("C", &C, p, n, "C has one column per state")?;
        check_dims("D", &D, p, m, "D is outputs × inputs")?;
        check_names("state", &states, n)?;
        check_names("input", &inputs, m)?;
        check_names("output", &outputs, p)?;
        Ok(Self {
            A,
            B,
            C,
            D,
            states,
            inputs,
            outputs,
        })
    }

    pub fn a(&self) -> &RMat {
        &self.A
    }
    pub fn b(&self) -> &RMat {
        &self.B
    }
    pub fn c(&self) -> &RMat {
        &self.C
    }
    pub fn d(&self) -> &RMat {
        &self.D
    }
    pub fn states(&self) -> &[String] {
        &self.states
    }
    pub fn inputs(&self) -> &[String] {
        &self.inputs
    }
    pub fn outputs(&self) -> &[String] {
        &self.outputs
    }
    pub fn n_states(&self) -> usize {
        self.A.nrows()
    }
    pub fn n_inputs(&self) -> usize {
        self.B.ncols()
    }
    pub fn n_outputs(&self) -> usize {
        self.C.nrows()
    }

    /// Index of a state by name, or an error listing the valid names.
    pub fn state_index(&self, name: &str) -> Result<usize, ModelError> {
        find("state", &self.states, name)
    }
    pub fn input_index(&self, name: &str) -> Result<usize, ModelError> {
        find("input", &self.inputs, name)
    }
    pub fn output_index(&self, name: &str) -> Result<usize, ModelError> {
        find("output", &self.outputs, name)
    }
}

fn find(kind: &'static str, names: &[String], name: &str) -> Result<usize, ModelError> {
    names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| ModelError::UnknownName {
            kind,
            name: name.to_string(),
            valid: names.join(", "),
        })
}
