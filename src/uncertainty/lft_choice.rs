//! Which structured LFT a caller gets. Both constructions return the same [`LftModel`]
//! (F_u(P, Δ) with the feedthrough D22 on the uncertainty channels), so a caller switches
//! by the choice alone:
//!
//! - [`LftModel::build`] by [`Factorization`]: `Separate` or `Joint` factor the Jacobians
//!   of the first-order model (seed Eqs. (6)–(8), [`super::lft`]); `Exact` is the exact
//!   LFT of the rational dependence ([`super::exact_lft`]) with its default settings.
//! - [`lft_for_problem`] by the problem file's `[analysis] lft`.
//!
//! The exact construction builds the first-order models for its report, so this choice
//! sits above both files rather than in either.

use super::exact_lft::{build_exact_lft, ExactLftSettings};
use super::lft::{first_order_lft, Factorization, LftModel};
use super::{SignalScaling, UncertaintyError};
use crate::model::ParametricPlant;
use crate::problem::{LftChoice, Problem};

impl LftModel {
    /// The LFT of `plant` at δ = 0 in `scaling`'s signals, built as `factorization` says.
    pub fn build(
        plant: &ParametricPlant,
        scaling: &SignalScaling,
        factorization: Factorization,
    ) -> Result<Self, UncertaintyError> {
        if factorization == Factorization::Exact {
            let settings = ExactLftSettings::default();
            return build_exact_lft(plant, scaling, &settings).map(|r| r.0);
        }
        first_order_lft(plant, scaling, factorization)
    }
}

/// The structured LFT that `[analysis] lft` asks for, in `scaling`'s signals: the exact one
/// (default) or the first-order one with the joint factorization (seed Eqs. (6)–(8)).
pub fn lft_for_problem(
    problem: &Problem,
    scaling: &SignalScaling,
) -> Result<LftModel, UncertaintyError> {
    let how = match problem.analysis.lft {
        LftChoice::Exact => Factorization::Exact,
        LftChoice::FirstOrder => Factorization::Joint,
    };
    LftModel::build(&problem.plant, scaling, how)
}
