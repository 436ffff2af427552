//! Fixed-structure synthesis for the seed's control law u = −K1(s) y + K2(s) e,
//! e = r − y, tuned by a D–K iteration against the Eq. (8) uncertainty structure and
//! certified on the flexible uncertain plant. The pipeline, in reading order:
//!
//! 1. [`controller`]: the element kinds (gain, PI, lead/lag, roll-off, second-order
//!    filter, state-space block), a `[design]` structure as one tunable controller with
//!    parameter vector θ, K(jω, θ), ∂K/∂θ and its realizations, and the box map of the
//!    tuning coordinates.
//! 2. [`plant`]: the design model (flexible: an LFT of the parametric plant, built once
//!    per run; rigid: G_rigid with Δ_cs), the generalized plant and its closed loop
//!    N(jω, θ) = F_l(P(jω), K(jω, θ)) with ∂N/∂θ = L (∂K/∂θ) R, and the one nominal
//!    closed-loop matrix A_cl(θ) that the poles and the step responses read.
//! 3. [`requirement`]: what a design must meet, one file each behind one trait: the
//!    channels it adds to the design model, the μ problem the K step minimizes, and its
//!    certification with the rules that fail it.
//! 4. [`optim`]: BFGS for nonsmooth functions (HIFOO's method) and the minimax SQP.
//! 5. [`dk`]: the nominal stabilization that starts a design, then the D–K iteration: D
//!    step (optimal scalings per frequency), K step (gains), the dense check.
//! 6. [`mod@certify`]: every requirement certified on the flexible uncertain plant (the
//!    dense grid, the exact plant's checks) into one [`Certificate`] and its verdict.
//! 7. [`limits`]: what the plant's RHP zeros and poles allow a structure before tuning.
//! 8. [`pipeline`]: the run: the settings read from the problem file, the flexible LFT
//!    built once (or taken from the analysis), each design start to end, and the baseline
//!    `[controller]`.
//!
//! Nothing below this module imports it.

pub mod certify;
pub mod controller;
pub mod dk;
pub mod limits;
pub mod optim;
pub mod pipeline;
pub mod plant;
pub mod requirement;
pub mod tuning;

pub use certify::{certify, Certificate, CertifySettings};
pub use controller::elements::{Coordinate, CoordinateMap, Element, Kind, Realization};
pub use controller::structure::{ControllerRealization, TunableStructure};
pub use dk::stabilize::{stabilize, Stabilization, StabilizeSettings};
pub use plant::generalized::{ClosedLoopPoint, GeneralizedPlant, PerformanceWeights};
pub use plant::poles::{abscissa, closed_loop_matrix, Abscissa, ActiveEigenvalue};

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
    #[error("setting `{setting}` is {value}; valid: {valid}")]
    BadSetting {
        setting: &'static str,
        value: String,
        valid: &'static str,
    },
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
    Optimizer(#[from] optim::bfgs::NonsmoothError),
}

impl SynthesisError {
    /// A setting outside its valid range: its name, the value given and what is valid.
    pub fn bad_setting(
        setting: &'static str,
        value: impl std::fmt::Display,
        valid: &'static str,
    ) -> Self {
        SynthesisError::BadSetting {
            setting,
            value: value.to_string(),
            valid,
        }
    }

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
            | SynthesisError::BadSetting { .. }
            | SynthesisError::Model(_) => 2,
            SynthesisError::Uncertainty(e) => e.exit_code(),
            SynthesisError::Mu(e) => e.exit_code(),
            _ => 1,
        }
    }
}
