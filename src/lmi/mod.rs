//! Linear matrix inequalities through clarabel: the one adapter between the crate and
//! the conic solver.
//!
//! An [`LmiProblem`] is
//!
//! minimize c·x over x ∈ R^N
//! subject to F0 + Σ_i x_i F_i ⪰ 0 (one or more LMIs, F's Hermitian n×n),
//!            a·x = b (equalities), a·x ≤ b (inequalities).
//!
//! The μ upper bounds are of this form: inf_D σ̄(DQD⁻¹) ≤ β iff some X = D^H D ≻ 0 in
//! the commutant of Δ has Q^H X Q − β² X ⪯ 0 (seed, after Eq. (8)).
//!
//! A complex LMI is posed through its real embedding E(H) = [Re H −Im H; Im H Re H]
//! (H ⪰ 0 iff E(H) ⪰ 0); an LMI whose matrices are all real is posed as it is.
//! [`LmiProblem::to_clarabel`] builds clarabel's `P, q, A, b, cones` without solving
//! (so the formulation is tested on its own); [`LmiProblem::solve`] solves it. Bad input
//! is an [`LmiError`] when it is added; a solve that ends infeasible or at its
//! iteration limit is an [`LmiStatus`].

mod error;
mod formulate;
mod problem;
mod solve;
pub mod svec;

pub use error::{LmiError, MatrixError};
pub use formulate::{ClarabelData, RowBlock, RowKind};
pub use problem::{
    LinearConstraint, Lmi, LmiProblem, SparseHermitian, VariableGroup, HERMITIAN_TOLERANCE,
};
pub use solve::{LdlSolver, LmiSettings, LmiSolution, LmiStatus};
