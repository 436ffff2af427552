//! Solving an [`LmiProblem`] with clarabel: settings, the status of a solve, and the
//! solution.

use std::time::Instant;

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};

use super::error::LmiError;
use super::formulate::ClarabelData;
use super::problem::LmiProblem;

/// Settings of an LMI solve. The defaults are clarabel's, except `verbose`.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiSettings {
    /// Interior-point iteration limit (default 200).
    pub max_iter: u32,
    /// Wall-time limit in seconds (default ∞).
    pub time_limit_s: f64,
    /// Print clarabel's iteration log (default false).
    pub verbose: bool,
    /// Absolute duality-gap tolerance (default 1e-8).
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance (default 1e-8).
    pub tol_gap_rel: f64,
    /// Primal and dual feasibility tolerance (default 1e-8).
    pub tol_feas: f64,
    /// Absolute infeasibility-certificate tolerance (default 1e-8).
    pub tol_infeas_abs: f64,
    /// Relative infeasibility-certificate tolerance (default 1e-8).
    pub tol_infeas_rel: f64,
    /// Ruiz equilibration of the data (default true).
    pub equilibrate: bool,
    /// Presolve that drops rows with infinite bounds (default true).
    pub presolve: bool,
    /// Chordal decomposition of sparse PSD cones (default true).
    pub chordal_decomposition: bool,
    /// The sparse LDLᵀ factorisation of clarabel's KKT system (default `Auto`).
    pub ldl: LdlSolver,
    /// Threads of the faer factorisation (default 1: μ sweeps run frequencies in
    /// parallel instead; 0 lets rayon choose).
    pub threads: u32,
}

/// The LDLᵀ solver of clarabel's KKT system.
///
/// A dense PSD cone of order m puts a dense block of order m(m + 1)/2 into the KKT
/// matrix; the complex LMIs of μ problems are dense, so that block dominates the cost.
/// faer's supernodal factorisation runs it as dense kernels, several times faster than
/// QDLDL's column-by-column loop (23 complex scalars: cone order 46, block order 1081).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LdlSolver {
    /// clarabel's rule: faer where the estimated flops per factor nonzero are large
    /// (dense blocks), QDLDL otherwise.
    Auto,
    Qdldl,
    Faer,
}

impl LdlSolver {
    fn name(self) -> &'static str {
        match self {
            LdlSolver::Auto => "auto",
            LdlSolver::Qdldl => "qdldl",
            LdlSolver::Faer => "faer",
        }
    }
}

impl Default for LmiSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            time_limit_s: f64::INFINITY,
            verbose: false,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            tol_infeas_abs: 1e-8,
            tol_infeas_rel: 1e-8,
            equilibrate: true,
            presolve: true,
            chordal_decomposition: true,
            ldl: LdlSolver::Auto,
            threads: 1,
        }
    }
}

impl LmiSettings {
    pub fn validate(&self) -> Result<(), LmiError> {
        if self.max_iter == 0 {
            return Err(LmiError::Settings {
                field: "max_iter",
                reason: "must be at least 1".into(),
            });
        }
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(LmiError::Settings {
                field: "time_limit_s",
                reason: format!("must be positive (∞ for none), got {}", self.time_limit_s),
            });
        }
        for (field, v) in [
            ("tol_gap_abs", self.tol_gap_abs),
            ("tol_gap_rel", self.tol_gap_rel),
            ("tol_feas", self.tol_feas),
            ("tol_infeas_abs", self.tol_infeas_abs),
            ("tol_infeas_rel", self.tol_infeas_rel),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(LmiError::Settings {
                    field,
                    reason: format!("must be positive and finite, got {v}"),
                });
            }
        }
        Ok(())
    }

    fn to_clarabel(&self) -> DefaultSettings<f64> {
        DefaultSettings {
            max_iter: self.max_iter,
            time_limit: self.time_limit_s,
            verbose: self.verbose,
            tol_gap_abs: self.tol_gap_abs,
            tol_gap_rel: self.tol_gap_rel,
            tol_feas: self.tol_feas,
            tol_infeas_abs: self.tol_infeas_abs,
            tol_infeas_rel: self.tol_infeas_rel,
            equilibrate_enable: self.equilibrate,
            presolve_enable: self.presolve,
            chordal_decomposition_enable: self.chordal_decomposition,
            direct_solve_method: self.ldl.name().to_string(),
            max_threads: self.threads,
            ..Default::default()
        }
    }
}

/// How a solve ended. Only `Solved` and `AlmostSolved` come with a usable `x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LmiStatus {
    /// Optimal to the tolerances.
    Solved,
    /// Optimal to clarabel's reduced tolerances.
    AlmostSolved,
    /// Primal infeasible: no x satisfies the constraints (certificate in `z`).
    Infeasible,
    /// Primal infeasible to the reduced tolerances.
    AlmostInfeasible,
    /// Dual infeasible: the objective is unbounded below on the feasible set.
    Unbounded,
    /// Dual infeasible to the reduced tolerances.
    AlmostUnbounded,
    IterationLimit,
    TimeLimit,
    NumericalError,
    InsufficientProgress,
}

impl LmiStatus {
    fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => Self::Solved,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::PrimalInfeasible => Self::Infeasible,
            SolverStatus::AlmostPrimalInfeasible => Self::AlmostInfeasible,
            SolverStatus::DualInfeasible => Self::Unbounded,
            SolverStatus::AlmostDualInfeasible => Self::AlmostUnbounded,
            SolverStatus::MaxIterations => Self::IterationLimit,
            SolverStatus::MaxTime => Self::TimeLimit,
            SolverStatus::InsufficientProgress => Self::InsufficientProgress,
            // Unsolved / CallbackTerminated cannot follow a completed `solve()` without
            // a callback; report them as a numerical failure rather than panic.
            _ => Self::NumericalError,
        }
    }

    /// `Solved` or `AlmostSolved`.
    pub fn is_solved(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    /// `Infeasible` or `AlmostInfeasible`.
    pub fn is_infeasible(self) -> bool {
        matches!(self, Self::Infeasible | Self::AlmostInfeasible)
    }
}

/// The result of a solve.
#[derive(Debug, Clone)]
pub struct LmiSolution {
    pub status: LmiStatus,
    /// The decision variables (meaningful when `status.is_solved()`).
    pub x: Vec<f64>,
    /// c·x.
    pub objective: f64,
    /// clarabel's dual objective.
    pub dual_objective: f64,
    pub iterations: u32,
    /// clarabel's solve time (setup included), seconds.
    pub solve_time_s: f64,
    /// Wall time of the whole call (formulation included), seconds.
    pub wall_time_s: f64,
    /// The slack s = b − Ax, per row of [`ClarabelData`].
    pub s: Vec<f64>,
    /// The dual variable z (in the dual cone), per row of [`ClarabelData`].
    pub z: Vec<f64>,
}

impl ClarabelData {
    /// Solve this data with clarabel.
    pub fn solve(&self, settings: &LmiSettings) -> Result<LmiSolution, LmiError> {
        settings.validate()?;
        let t0 = Instant::now();
        let mut solver = DefaultSolver::new(
            &self.P,
            &self.q,
            &self.A,
            &self.b,
            &self.cones,
            settings.to_clarabel(),
        )
        .map_err(|e| LmiError::Solver(e.to_string()))?;
        solver.solve();
        let sol = solver.solution;
        let objective = self.q.iter().zip(&sol.x).map(|(c, x)| c * x).sum();
        Ok(LmiSolution {
            status: LmiStatus::from_clarabel(sol.status),
            x: sol.x,
            objective,
            dual_objective: sol.obj_val_dual,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
            wall_time_s: t0.elapsed().as_secs_f64(),
            s: sol.s,
            z: sol.z,
        })
    }
}

impl LmiProblem {
    /// Formulate ([`to_clarabel`](Self::to_clarabel)) and solve.
    pub fn solve(&self, settings: &LmiSettings) -> Result<LmiSolution, LmiError> {
        settings.validate()?;
        let t0 = Instant::now();
        let mut sol = self.to_clarabel().solve(settings)?;
        sol.wall_time_s = t0.elapsed().as_secs_f64();
        Ok(sol)
    }
}
