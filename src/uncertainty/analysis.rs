//! The seed's whole open-loop analysis of one problem, as one call: the additive set Δa*
//! (Eq. (5), Fig. 5) in total, per parameter and per group; the neglected elastic
//! dynamics Δ_rigid = Ḡ − G_rigid, the parametric+rigid bound and the control-power
//! uncertainty Δ_cs (Figs. 6, 7); the structured LFT (Eqs. (6)–(8)) factored separately
//! (the seed's way) and jointly, with its linearization error over the samples; and the
//! assumption checks. `hsv-synth analyze` writes this out; tests read it directly.

use super::{
    additive_bounds_with_progress, check_assumptions, rigid_bounds, AdditiveBounds,
    AdditiveSettings, AssumptionCheck, AssumptionInputs, Factorization, LftModel,
    LinearizationError, RefineSettings, RigidBounds, SignalScaling, UncertaintyError,
    UncertaintyWarning,
};
use crate::model::{log_grid, Pole};
use crate::problem::Problem;

/// Largest acceptable relative linearization error of the LFT before the assumption
/// check says Violated (10 %).
pub const LINEARIZATION_LIMIT: f64 = 0.1;

/// What to run.
#[derive(Debug, Clone)]
pub struct AnalysisSettings {
    /// random seed of the samples (default: the problem file's)
    pub seed: u64,
    /// raw units instead of G_s = S_out⁻¹ G S_in
    pub unscaled: bool,
    /// refine the sampled sup of Δa* by local maximization
    pub refine: bool,
}

/// Everything the analysis found.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub omega_rad_s: Vec<f64>,
    pub scaling: SignalScaling,
    pub seed: u64,
    pub poles: Vec<Pole>,
    pub unstable_poles: usize,
    pub additive: AdditiveBounds,
    pub rigid: RigidBounds,
    pub lft_separate: LftModel,
    pub lft_joint: LftModel,
    pub linearization: LinearizationError,
    pub assumptions: Vec<AssumptionCheck>,
    pub warnings: Vec<UncertaintyWarning>,
}

/// Runs the analysis; `progress(n)` is called as n more parameter samples are done.
pub fn analyze(
    problem: &Problem,
    settings: &AnalysisSettings,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Analysis, UncertaintyError> {
    let a = &problem.analysis;
    let omega_rad_s = log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.omega_points);
    let scaling = SignalScaling::from_problem(problem, settings.unscaled);
    let plant = &problem.plant;
    let additive_settings = AdditiveSettings {
        samples: a.samples,
        seed: settings.seed,
        refine: settings.refine.then(RefineSettings::default),
        ..Default::default()
    };
    let additive =
        additive_bounds_with_progress(plant, &scaling, &omega_rad_s, &additive_settings, progress)?;
    let total_deltas: Vec<Vec<f64>> = additive
        .total
        .samples
        .iter()
        .map(|s| s.delta.clone())
        .collect();
    if problem.rigid_states.is_empty() {
        return Err(UncertaintyError::NoRigidStates);
    }
    let rigid = rigid_bounds(
        plant,
        &problem.rigid_states,
        &scaling,
        &omega_rad_s,
        &total_deltas,
        a.control_power_uncertainty,
    )?;
    let lft_separate = LftModel::build(plant, &scaling, Factorization::Separate)?;
    let lft_joint = LftModel::build(plant, &scaling, Factorization::Joint)?;
    let linearization = lft_separate.linearization_error(plant, &total_deltas, &omega_rad_s)?;
    let samples: Vec<(Vec<f64>, usize)> = additive
        .all_samples()
        .map(|s| (s.delta.clone(), s.unstable_poles))
        .collect();
    let assumptions = check_assumptions(&AssumptionInputs {
        plant,
        scaling: &scaling,
        samples: &samples,
        nominal_unstable_poles: additive.nominal_unstable_poles,
        closed_loop: None,
        linearization: Some(&linearization),
        linearization_limit: LINEARIZATION_LIMIT,
        check_delta_a: true,
    })?;
    let mut warnings = additive.warnings.clone();
    for w in lft_separate.warnings.iter().chain(&lft_joint.warnings) {
        if !warnings.contains(w) {
            warnings.push(w.clone());
        }
    }
    let poles = plant.nominal().poles()?;
    let unstable_poles = plant.nominal().unstable_pole_count()?;
    Ok(Analysis {
        omega_rad_s,
        scaling,
        seed: settings.seed,
        poles,
        unstable_poles,
        additive,
        rigid,
        lft_separate,
        lft_joint,
        linearization,
        assumptions,
        warnings,
    })
}
