//! The seed's whole open-loop analysis of one problem, as one call: the additive set Δa*
//! (Eq. (5), Fig. 5) in total, per parameter and per group; the neglected elastic
//! dynamics Δ_rigid = Ḡ − G_rigid, the parametric+rigid bound and the control-power
//! uncertainty Δ_cs (Figs. 6, 7); the structured LFT (Eqs. (6)–(8)) factored separately
//! (the seed's way) and jointly, with its linearization error over the samples; and the
//! assumption checks; and, when the problem gives a controller u = −K1 y + K2 e, the
//! nominal closed loop, the seed's non-square criteria (Eqs. (3a)/(3b)) and μ of the
//! structured Q22 = P22 − P21[I + (K1+K2)P11]⁻¹(K1+K2)P12 with the Eq. (8) structure
//! (Eq. (2b)). `hsv-synth analyze` writes this out; tests read it directly.

use super::{
    additive_bounds_with_progress, check_assumptions, rigid_bounds, AdditiveBounds,
    AdditiveSettings, AssumptionCheck, AssumptionInputs, Factorization, LftModel,
    LinearizationError, RefineSettings, RigidBounds, SignalScaling, UncertaintyError,
    UncertaintyWarning,
};
use super::{closed_loop_poles, nonsquare_criteria_sampled, ClosedLoopPoles, ControllerResponse};
use super::{NonsquareCriteria, NonsquareSettings, Q22Structured};
use crate::model::{log_grid, Pole};
use crate::mu::{refine_peak, sweep, Block, BlockStructure, MuSettings, SweepResult};
use crate::problem::Problem;

/// Largest acceptable relative linearization error of the LFT before the assumption
/// check says Violated (10 %).
pub const LINEARIZATION_LIMIT: f64 = 0.1;

/// Every how many grid frequencies the non-square criteria are evaluated (each point is a
/// convex minimization over the 200 samples).
pub const NONSQUARE_STRIDE: usize = 5;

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
    /// the parts that need the problem's controller
    pub closed_loop: Option<ClosedLoopAnalysis>,
}

/// What the analysis finds with the problem's controller.
#[derive(Debug, Clone)]
pub struct ClosedLoopAnalysis {
    /// nominal closed-loop poles
    pub poles: ClosedLoopPoles,
    /// seed Eqs. (3a)/(3b) on every NONSQUARE_STRIDE-th grid frequency
    pub nonsquare: NonsquareCriteria,
    /// the Eq. (8) structure of Q22 (joint factorization: the smallest exact one)
    pub structure: BlockStructure,
    /// μ bounds of Q22·R on the `mu_points` grid of the problem's `[analysis]`,
    /// R = diag(range_i I): μ < 1 is robust stability of the first-order model over the
    /// whole parameter box
    pub mu: SweepResult,
    /// the destabilizing parameter values of the lower bound at the peak (δ_i, not
    /// normalized), when one was found
    pub worst_delta: Option<Vec<f64>>,
    /// the EXACT plant's nominal-controller closed loop at `worst_delta`
    pub worst_exact: Option<ClosedLoopPoles>,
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
    if problem.rigid_states.is_empty() {
        return Err(UncertaintyError::NoRigidStates);
    }
    let lft_separate = LftModel::build(plant, &scaling, Factorization::Separate)?;
    let lft_joint = LftModel::build(plant, &scaling, Factorization::Joint)?;
    // the open-loop sampling and the μ(Q22) sweep share nothing: run them side by side
    // (each is parallel inside, but neither keeps both cores busy all the time)
    let (open_loop, structured) = rayon::join(
        || -> Result<_, UncertaintyError> {
            let additive = additive_bounds_with_progress(
                plant,
                &scaling,
                &omega_rad_s,
                &additive_settings,
                progress,
            )?;
            let total_deltas: Vec<Vec<f64>> = additive
                .total
                .samples
                .iter()
                .map(|s| s.delta.clone())
                .collect();
            let rigid = rigid_bounds(
                plant,
                &problem.rigid_states,
                &scaling,
                &omega_rad_s,
                &total_deltas,
                a.control_power_uncertainty,
            )?;
            let linearization =
                lft_separate.linearization_error(plant, &total_deltas, &omega_rad_s)?;
            let nonsquare = match &problem.controller {
                None => None,
                Some(k) => {
                    let grid: Vec<f64> = omega_rad_s
                        .iter()
                        .step_by(NONSQUARE_STRIDE)
                        .copied()
                        .collect();
                    let (nonsquare, _) = nonsquare_criteria_sampled(
                        plant,
                        &scaling,
                        k,
                        &total_deltas,
                        &grid,
                        &NonsquareSettings::default(),
                    )?;
                    Some(nonsquare)
                }
            };
            Ok((additive, rigid, linearization, nonsquare))
        },
        || {
            problem
                .controller
                .as_ref()
                .map(|k| structured_mu(problem, &scaling, k, &lft_joint))
                .transpose()
        },
    );
    let (additive, rigid, linearization, nonsquare) = open_loop?;
    let structured = structured?;
    let closed_loop = structured
        .zip(nonsquare)
        .map(|(sm, nonsquare)| ClosedLoopAnalysis {
            poles: sm.poles,
            nonsquare,
            structure: sm.structure,
            mu: sm.mu,
            worst_delta: sm.worst_delta,
            worst_exact: sm.worst_exact,
        });
    let samples: Vec<(Vec<f64>, usize)> = additive
        .all_samples()
        .map(|s| (s.delta.clone(), s.unstable_poles))
        .collect();
    let assumptions = check_assumptions(&AssumptionInputs {
        plant,
        scaling: &scaling,
        samples: &samples,
        nominal_unstable_poles: additive.nominal_unstable_poles,
        closed_loop: closed_loop.as_ref().map(|c| &c.poles),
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
        closed_loop,
    })
}

/// The closed-loop analysis but for the non-square criteria: the nominal closed loop,
/// Q22's Eq. (8) structure, its μ sweep with the refined peak, and the lower bound's
/// destabilizing δ tried on the exact plant.
struct StructuredMu {
    poles: ClosedLoopPoles,
    structure: BlockStructure,
    mu: SweepResult,
    worst_delta: Option<Vec<f64>>,
    worst_exact: Option<ClosedLoopPoles>,
}

fn structured_mu(
    problem: &Problem,
    scaling: &SignalScaling,
    k: &crate::problem::Controller,
    lft: &LftModel,
) -> Result<StructuredMu, UncertaintyError> {
    let a = &problem.analysis;
    let plant = &problem.plant;
    let ks = k.scaled(&scaling.input, &scaling.output);
    let poles = closed_loop_poles(&scaling.apply(plant.nominal())?, &ks.feedback())?;
    let used: Vec<_> = lft.blocks.iter().filter(|b| b.size > 0).collect();
    let blocks: Vec<Block> = used
        .iter()
        .map(|b| Block::RealScalar { repeat: b.size })
        .collect();
    let structure = BlockStructure::new(blocks).map_err(|e| UncertaintyError::Mu(e.to_string()))?;
    // δ_i = range_i·δ̃_i with |δ̃_i| ≤ 1: det(I − Q22 Δ) = det(I − (Q22 R) Δ̃) with
    // R = diag(range_i I_{k_i}), so μ(Q22 R) < 1 is robust stability on the box
    let column_range: Vec<f64> = used
        .iter()
        .flat_map(|b| std::iter::repeat_n(plant.parameters()[b.parameter].range, b.size))
        .collect();
    let q22_at = |grid: &[f64]| -> Result<Vec<crate::linalg::CMat>, UncertaintyError> {
        let mut q22 = Q22Structured::new(lft.response(grid)?)
            .q22(&ControllerResponse::constant(&ks.K1, &ks.K2, grid))?;
        for q in q22.iter_mut() {
            for (j, r) in column_range.iter().enumerate() {
                for i in 0..q.nrows() {
                    q[(i, j)] *= *r;
                }
            }
        }
        Ok(q22)
    };
    let mu_grid = log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.mu_points);
    // six warm-start chains over the grid: the cost per frequency varies by 2× and
    // more along ω, so two long chains left one core idle for a third of the sweep
    // (the result depends on the chain length, not on the threads)
    let settings = MuSettings {
        sweep_chunk: a.mu_points.div_ceil(6),
        ..MuSettings::default()
    };
    let mut mu = sweep(&mu_grid, &q22_at(&mu_grid)?, &structure, &settings, None)
        .map_err(|e| UncertaintyError::Mu(e.to_string()))?;
    // between grid points the peak is refined on the same model; a frequency that
    // cannot be evaluated there (on a pole) leaves the grid peak in place
    refine_peak(
        &mut mu,
        |w| {
            q22_at(&[w]).map(|mut v| v.remove(0)).unwrap_or_else(|_| {
                crate::linalg::CMat::zeros(structure.q_shape().0, structure.q_shape().1)
            })
        },
        &structure,
        &settings,
    )
    .map_err(|e| UncertaintyError::Mu(e.to_string()))?;
    // the lower bound's Δ̃ as parameter values δ_i = range_i·δ̃_i, and the exact
    // plant's closed loop there: is the first-order model's worst case real?
    let worst = mu.peak.bounds.perturbation.as_ref().map(|p| {
        let mut delta = vec![0.0; plant.parameters().len()];
        let mut row = 0;
        for b in &used {
            delta[b.parameter] = plant.parameters()[b.parameter].range * p[(row, row)].re;
            row += b.size;
        }
        delta
    });
    let worst_exact = match &worst {
        Some(d) => Some(closed_loop_poles(
            &scaling.apply(&plant.at(d)?)?,
            &ks.feedback(),
        )?),
        None => None,
    };
    Ok(StructuredMu {
        poles,
        structure,
        mu,
        worst_delta: worst,
        worst_exact,
    })
}
