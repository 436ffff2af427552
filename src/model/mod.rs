//! Linear time-invariant models ẋ = A x + B u, y = C x + D u and the operations the
//! seed's analysis needs on them: frequency response G(jω) = C (jωI − A)⁻¹ B + D,
//! poles with frequency and damping, residualization of chosen states (the rigid-body
//! model G_rigid of seed Fig. 6) and signal scaling G_s = S_out⁻¹ G S_in (seed
//! Eqs. (3a)/(3b) insist on scaled signals).

pub mod expr;
pub mod expr_lft;
mod freqresp;
pub mod limits;
mod parametric;
mod poles;
mod residualize;
mod scaling;
mod statespace;
mod zeros;

pub use freqresp::{
    log_grid, FrequencyResponder, FrequencyResponse, ResolventWork, DEFAULT_POLE_TOLERANCE,
};
pub use parametric::{EntryDependence, Jacobian, MatrixName, Parameter, ParametricPlant};
pub use poles::{Pole, Stability};
pub use statespace::StateSpace;
pub use zeros::{PoleDirection, Zero, AXIS_TOLERANCE, INFINITE_EIGENVALUE_RATIO};

use thiserror::Error;

/// What can go wrong when building or transforming a state-space model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("matrix {matrix} is {rows}×{cols}, expected {expected_rows}×{expected_cols} ({why})")]
    Dimension {
        matrix: &'static str,
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
        why: &'static str,
    },
    #[error("matrix {matrix} holds a non-finite value at row {row}, column {col} (1-based)")]
    NonFinite {
        matrix: &'static str,
        row: usize,
        col: usize,
    },
    #[error("{kind} name list has {given} names for {expected} {kind}s")]
    NameCount {
        kind: &'static str,
        given: usize,
        expected: usize,
    },
    #[error("{kind} name `{name}` is used twice")]
    DuplicateName { kind: &'static str, name: String },
    #[error("unknown {kind} `{name}`; valid {kind}s are: {valid}")]
    UnknownName {
        kind: &'static str,
        name: String,
        valid: String,
    },
    #[error(
        "ω = {omega_rad_s} rad/s lies on (or numerically on) the pole {pole_re} {pole_sign} {pole_im_abs}j of A; \
         G(jω) is not defined there: move the frequency grid off the imaginary-axis poles"
    )]
    FrequencyOnPole {
        omega_rad_s: f64,
        pole_re: f64,
        pole_sign: char,
        pole_im_abs: f64,
    },
    #[error("frequency {omega_rad_s} rad/s is not a finite number")]
    BadFrequency { omega_rad_s: f64 },
    #[error(
        "cannot residualize {states}: the block of A that couples them is singular \
         (they contain an integrator), so their quasi-steady state is not defined"
    )]
    SingularResidualization { states: String },
    #[error("scale of {kind} `{name}` is {value}; a scale must be a finite number > 0")]
    BadScale {
        kind: &'static str,
        name: String,
        value: f64,
    },
    #[error(
        "transmission zeros need a square channel; this one has {inputs} inputs and {outputs} outputs (choose as many inputs as outputs)"
    )]
    NotSquare { inputs: usize, outputs: usize },
    #[error("{what} is singular at s = {re} + {im}j (a pole of the system there)")]
    SingularAt {
        what: &'static str,
        re: f64,
        im: f64,
    },
    #[error(transparent)]
    Linalg(#[from] crate::linalg::LinalgError),
}
