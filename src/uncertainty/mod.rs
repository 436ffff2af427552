//! Uncertainty models of the seed's sections "Uncertainty Model" and "Analysis of the
//! Uncertainty Models", as data a report or a μ sweep can use:
//!
//! - [`additive`]: the unstructured additive set Δa* = {G^i − Ḡ} from random parameter
//!   samples and its bound σ̄(Δa*) = sup_i σ̄(G^i(jω) − Ḡ(jω)) (seed Eq. (5), Fig. 5), in
//!   total, per parameter and per group.
//! - [`rigid`]: neglected elastic dynamics Δ_rigid = Ḡ − G_rigid, the parametric + rigid
//!   bound sup_i σ̄(G^i − G_rigid) (Fig. 6), and the control-effectiveness uncertainty
//!   Δ_cs = G_rigid·diag(±c) (Fig. 7).
//! - [`factor`] and [`lft`]: the first-order structured model (Eq. (6)), the rank-minimal
//!   factorization of each Jacobian (Fig. 4, Eq. (7)), the block structure (Eq. (8)) and
//!   the interconnection P with P11 = Ḡ, P12, P21, P22.
//! - [`exact_lft`]: the exact LFT of the rational dependence, in the same form; which of
//!   the two a caller gets is chosen by [`LftModel::build`] and [`lft_for_problem`].
//! - [`q22`]: Q22 for a controller u = −K1 y + K2 (r − y), unstructured and structured.
//! - [`nonsquare`]: the seed's input and output criteria for a non-square Δa (Eqs. (3a),
//!   (3b)): inf over diagonal D of the sup over Δa* of σ̄(D Q22 Δa D⁻¹) and of
//!   σ̄(D Δa Q22 D⁻¹), per frequency, with the D's as certificates.
//! - [`assumptions`]: the seed's assumptions (Nyquist pole-count invariance, stability of
//!   Δa, nominal closed-loop stability, small linearization error, independence) checked
//!   as data, never hidden.
//!
//! Everything works in scaled signals G_s = S_out⁻¹ G S_in by default ([`SignalScaling`]);
//! raw units are one constructor away. μ itself is computed elsewhere (`mu`).

pub mod additive;
pub mod analysis;
pub mod assumptions;
mod error;
pub mod exact_lft;
pub mod factor;
pub mod lft;
mod lft_choice;
pub mod nonsquare;
pub mod q22;
pub mod q22_realization;
pub mod rigid;
mod scaling;
/// The small dense kernels of the sweeps, kept with the others in [`crate::linalg`].
pub use crate::linalg::small;

pub use additive::{
    additive_bounds, additive_bounds_with_progress, additive_sample_count, total_sample_deltas,
    AdditiveBounds, AdditiveSettings, RefineSettings, Refinement, Sample, SourceBound, SourceKind,
};
pub use analysis::{analyze, Analysis, AnalysisSettings, ClosedLoopAnalysis, Crossing, LftMu};
pub use assumptions::{check_assumptions, AssumptionCheck, AssumptionInputs, CheckStatus};
pub use error::{UncertaintyError, UncertaintyWarning};
pub use exact_lft::{
    build_exact_lft, exact_lft_available, EntryLftError, ExactLftReport, ExactLftSettings,
    Repetitions,
};
pub use factor::{factor_equilibrated, LowRank};
pub use lft::{
    linearization_errors, Factorization, LftModel, LftResponse, LinearizationError, ParameterBlock,
    ReconstructionError, UncertaintyBlock,
};
pub use lft_choice::lft_for_problem;
pub use nonsquare::{
    input_criterion, nonsquare_criteria, nonsquare_criteria_sampled, output_criterion,
    sampled_delta_a, scaled_sigma_inf, CriterionSummary, NonsquareAssumptions, NonsquareCriteria,
    NonsquarePoint, NonsquareSettings, ScaledBound, ScalingStatus, Verdict,
};
pub use q22::{closed_loop_poles, ClosedLoopPoles, ControllerResponse, Q22Structured};
pub use rigid::{rigid_bounds, RigidBounds};
pub use scaling::{ScalingKind, SignalScaling};
