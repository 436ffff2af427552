//! Fixed-structure synthesis for the seed's control law u = −K1(s) y + K2(s) e,
//! e = r − y: the tunable controller and what the D–K iteration stands on.
//!
//! - [`elements`]: the element kinds (gain, PI, lead/lag, roll-off, second-order filter,
//!   state-space block), each a blend Σ_j k_j v_j through a filter F(s, θ), with its
//!   response K_e(jω, θ), exact ∂K_e/∂θ, and a realization whose poles stay in the open
//!   left half-plane for every θ by construction.
//! - [`structure`]: a `[design]` structure as one tunable controller: the parameter vector
//!   θ (tuning coordinates), its bounds, the assembled K(jω, θ) and the state-space
//!   realization of the feedback law y → u and of the tracking path r → u.
//! - [`closed_loop`]: the closed loops N(jω, θ) = F_l(P(jω), K(jω, θ)) — structured
//!   Q22 = P22 − P21 [I + K P11]⁻¹ K P12 (seed Eq. (8) LFT), unstructured −[I + K Ḡ]⁻¹ K,
//!   optional weighted performance channels — with ∂N/∂θ = L (∂K/∂θ) R in closed form,
//!   and the nominal closed-loop matrix A_cl(θ) with its spectral abscissa and gradient.
//! - [`nonsmooth`]: BFGS with a weak Wolfe line search for nonsmooth functions (the method
//!   of HIFOO).
//! - [`mod@stabilize`]: minimizes the nominal spectral abscissa until it is below −margin.
//!
//! Nothing below this module imports it.

pub mod certify;
pub mod closed_loop;
pub mod compare;
pub mod design_model;
pub mod dk;
pub mod dual;
pub mod elements;
pub mod exact;
pub mod minimax;
pub mod nonsmooth;
pub mod performance;
pub mod poles;
pub mod response;
pub mod stabilize;
pub mod structure;
pub mod tuning;

pub use certify::{certify, Certificate, CertifySettings};
pub use closed_loop::{ClosedLoopPoint, GeneralizedPlant, PerformanceWeights};
pub use elements::{Coordinate, CoordinateMap, Element, Kind, Realization};
pub use poles::{abscissa, closed_loop_matrix, Abscissa, ActiveEigenvalue};
pub use stabilize::{stabilize, Stabilization, StabilizeSettings};
pub use structure::{ControllerRealization, TunableStructure};

use thiserror::Error;

/// What can go wrong in synthesis.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SynthesisError {
    #[error("element `{element}`: {reason}")]
    StateSpaceCoordinates { element: String, reason: String },
    #[error("the problem file has no [design] section; add one (see problems/mach8_flex.toml)")]
    NoDesign,
    #[error("unknown structure `{name}`; the file defines: {valid}")]
    UnknownStructure { name: String, valid: String },
    #[error("coordinate vector has {given} entries, the structure has {expected}")]
    CoordinateLength { given: usize, expected: usize },
    #[error(
        "the loop is ill posed at these parameters: I − D_k D is singular (an algebraic loop \
         through the plant's feedthrough); keep the gains on outputs with feedthrough smaller"
    )]
    IllPosedLoop,
    #[error("I − K P_vu is singular at ω = {omega_rad_s} rad/s: the closed loop has a pole on the axis there")]
    SingularReturnDifference { omega_rad_s: f64 },
    #[error(
        "performance weight on `{signal}`: the structure `{structure}` does not track it \
         (tracking-error weights need a K2 element reading that output)"
    )]
    UntrackedWeight { signal: String, structure: String },
    #[error(
        "robust performance needs a performance channel: the structure `{structure}` tracks \
         no output (add a K2 element) or [design.performance] lists no weight"
    )]
    NoPerformanceChannel { structure: String },
    #[error("grid mismatch: {given} frequencies given, {expected} expected")]
    GridMismatch { given: usize, expected: usize },
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Uncertainty(#[from] crate::uncertainty::UncertaintyError),
    #[error("μ bounds failed: {0}")]
    Mu(#[from] crate::mu::MuError),
    #[error(transparent)]
    Linalg(#[from] crate::linalg::LinalgError),
    #[error(transparent)]
    Optimizer(#[from] nonsmooth::NonsmoothError),
}

impl SynthesisError {
    /// 2 for what the input asks that cannot be done, 1 for a numerical failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            SynthesisError::StateSpaceCoordinates { .. }
            | SynthesisError::NoDesign
            | SynthesisError::UnknownStructure { .. }
            | SynthesisError::UntrackedWeight { .. }
            | SynthesisError::NoPerformanceChannel { .. }
            | SynthesisError::CoordinateLength { .. }
            | SynthesisError::GridMismatch { .. }
            | SynthesisError::Model(_) => 2,
            SynthesisError::Uncertainty(e) => e.exit_code(),
            SynthesisError::Mu(e) => e.exit_code(),
            _ => 1,
        }
    }
}
