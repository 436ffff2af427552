//! The parametric plant G(δ): state-space matrices whose entries are expressions in the
//! normalized parameter multipliers 1 + δ_i (δ_i = (p_i − p̄_i)/p̄_i), evaluated exactly at
//! any δ, with the exact first-order Jacobians ∂A/∂δ_i, ∂B/∂δ_i, ∂C/∂δ_i, ∂D/∂δ_i of
//! seed Eq. (6) (forward-mode automatic differentiation, not finite differences):
//! A(δ) ≈ Ā + Σ_i δ_i ∂A/∂δ_i, and likewise B, C, D.

#![allow(non_snake_case)]

use super::expr::CompiledExpr;
use super::{ModelError, StateSpace};
use crate::linalg::{rank_equilibrated, RMat};
use faer::Mat;
use serde::Serialize;

/// One uncertain parameter: δ uniform in [−range, +range].
#[derive(Debug, Clone, Serialize)]
pub struct Parameter {
    pub name: String,
    pub description: String,
    /// the name of 1 + δ in the dependence expressions
    pub multiplier: String,
    /// half-width of the range, as a fraction of nominal (0 < range < 1)
    pub range: f64,
    /// grouping for per-source analyses (the seed's p1, p2)
    pub group: String,
}

/// Which of A, B, C, D an entry belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum MatrixName {
    A,
    B,
    C,
    D,
}

impl MatrixName {
    pub fn as_str(self) -> &'static str {
        match self {
            MatrixName::A => "A",
            MatrixName::B => "B",
            MatrixName::C => "C",
            MatrixName::D => "D",
        }
    }
}

/// An entry of A, B, C or D that depends on the parameters. The expression's variables
/// are the parameters' multipliers (1 + δ_i) in parameter order, then `X0`, the entry's
/// nominal value.
#[derive(Debug, Clone)]
pub struct EntryDependence {
    pub matrix: MatrixName,
    pub row: usize,
    pub col: usize,
    pub expr: CompiledExpr,
}

/// The first-order sensitivity of the plant to one parameter (seed Eq. (6)).
#[derive(Debug, Clone)]
pub struct Jacobian {
    pub parameter: usize,
    pub A: RMat,
    pub B: RMat,
    pub C: RMat,
    pub D: RMat,
}

impl Jacobian {
    /// Numerical ranks of (∂A, ∂B, ∂C, ∂D), decided after row/column equilibration so
    /// that entries many decades apart (feet beside radians) are not dropped.
    pub fn ranks(&self) -> [usize; 4] {
        [
            rank_equilibrated(self.A.as_ref()),
            rank_equilibrated(self.B.as_ref()),
            rank_equilibrated(self.C.as_ref()),
            rank_equilibrated(self.D.as_ref()),
        ]
    }
    pub fn is_zero(&self) -> bool {
        [&self.A, &self.B, &self.C, &self.D]
            .iter()
            .all(|m| (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| m[(i, j)] == 0.0)))
    }
}

/// G(δ): a nominal model plus the entries that depend on the parameters.
#[derive(Debug, Clone)]
pub struct ParametricPlant {
    nominal: StateSpace,
    parameters: Vec<Parameter>,
    entries: Vec<EntryDependence>,
}

impl ParametricPlant {
    pub fn new(
        nominal: StateSpace,
        parameters: Vec<Parameter>,
        entries: Vec<EntryDependence>,
    ) -> Self {
        Self {
            nominal,
            parameters,
            entries,
        }
    }

    pub fn nominal(&self) -> &StateSpace {
        &self.nominal
    }
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }
    pub fn entries(&self) -> &[EntryDependence] {
        &self.entries
    }

    fn matrix(&self, which: MatrixName) -> &RMat {
        match which {
            MatrixName::A => self.nominal.a(),
            MatrixName::B => self.nominal.b(),
            MatrixName::C => self.nominal.c(),
            MatrixName::D => self.nominal.d(),
        }
    }

    fn variables(&self, delta: &[f64], x0: f64) -> Vec<f64> {
        delta.iter().map(|d| 1.0 + d).chain([x0]).collect()
    }

    fn check_delta(&self, delta: &[f64]) -> Result<(), ModelError> {
        if delta.len() != self.parameters.len() {
            return Err(ModelError::NameCount {
                kind: "parameter value",
                given: delta.len(),
                expected: self.parameters.len(),
            });
        }
        Ok(())
    }

    /// The exact plant at δ (one value per parameter, in parameter order).
    pub fn at(&self, delta: &[f64]) -> Result<StateSpace, ModelError> {
        self.check_delta(delta)?;
        let mut m = [
            self.nominal.a().clone(),
            self.nominal.b().clone(),
            self.nominal.c().clone(),
            self.nominal.d().clone(),
        ];
        for e in &self.entries {
            let x0 = self.matrix(e.matrix)[(e.row, e.col)];
            let v = e.expr.eval_f64(&self.variables(delta, x0));
            if !v.is_finite() {
                return Err(ModelError::NonFinite {
                    matrix: e.matrix.as_str(),
                    row: e.row + 1,
                    col: e.col + 1,
                });
            }
            m[e.matrix as usize][(e.row, e.col)] = v;
        }
        let [A, B, C, D] = m;
        StateSpace::with_names(
            A,
            B,
            C,
            D,
            self.nominal.states().to_vec(),
            self.nominal.inputs().to_vec(),
            self.nominal.outputs().to_vec(),
        )
    }

    /// Exact ∂(A, B, C, D)/∂δ_i at δ, one Jacobian per parameter.
    pub fn jacobians_at(&self, delta: &[f64]) -> Result<Vec<Jacobian>, ModelError> {
        self.check_delta(delta)?;
        let (n, m, p) = (
            self.nominal.n_states(),
            self.nominal.n_inputs(),
            self.nominal.n_outputs(),
        );
        let mut jac: Vec<Jacobian> = (0..self.parameters.len())
            .map(|i| Jacobian {
                parameter: i,
                A: Mat::zeros(n, n),
                B: Mat::zeros(n, m),
                C: Mat::zeros(p, n),
                D: Mat::zeros(p, m),
            })
            .collect();
        for e in &self.entries {
            let x0 = self.matrix(e.matrix)[(e.row, e.col)];
            let (_, grad) = e.expr.gradient(&self.variables(delta, x0));
            for (i, j) in jac.iter_mut().enumerate() {
                let g = grad[i];
                if !g.is_finite() {
                    return Err(ModelError::NonFinite {
                        matrix: e.matrix.as_str(),
                        row: e.row + 1,
                        col: e.col + 1,
                    });
                }
                let target = match e.matrix {
                    MatrixName::A => &mut j.A,
                    MatrixName::B => &mut j.B,
                    MatrixName::C => &mut j.C,
                    MatrixName::D => &mut j.D,
                };
                target[(e.row, e.col)] = g;
            }
        }
        Ok(jac)
    }

    /// Exact Jacobians at the nominal point δ = 0 (seed Eq. (6)).
    pub fn jacobians(&self) -> Result<Vec<Jacobian>, ModelError> {
        self.jacobians_at(&vec![0.0; self.parameters.len()])
    }
}
