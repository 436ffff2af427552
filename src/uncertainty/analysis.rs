//! The seed's whole open-loop analysis of one problem, as one call: the additive set Δa*
//! (Eq. (5), Fig. 5) in total, per parameter and per group; the neglected elastic
//! dynamics Δ_rigid = Ḡ − G_rigid, the parametric+rigid bound and the control-power
//! uncertainty Δ_cs (Figs. 6, 7); the structured LFT (Eqs. (6)–(8)) factored separately
//! (the seed's way) and jointly, with its linearization error over the samples; and the
//! assumption checks; and, when the problem gives a controller u = −K1 y + K2 e, the
//! nominal closed loop, the seed's non-square criteria (Eqs. (3a)/(3b)) and μ of the
//! structured Q22 = P22 − P21[I + (K1+K2)P11]⁻¹(K1+K2)P12 with the Eq. (8) structure
//! (Eq. (2b)). `hsv-synth analyze` writes this out; tests read it directly.

use super::q22_realization::{q22_scaled_realization, q22_structure, static_law};
use super::{
    additive_bounds_with_progress, check_assumptions, rigid_bounds, AdditiveBounds,
    AdditiveSettings, AssumptionCheck, AssumptionInputs, Factorization, LftModel,
    LinearizationError, RefineSettings, RigidBounds, SignalScaling, UncertaintyError,
    UncertaintyWarning,
};
use super::{
    build_exact_lft, ExactLftReport, ExactLftSettings, NonsquareCriteria, NonsquareSettings,
    Q22Structured,
};
use super::{
    closed_loop_poles, linearization_errors, nonsquare_criteria_sampled, ClosedLoopPoles,
    ControllerResponse,
};
use crate::model::{log_grid, Pole};
use crate::mu::axis::{axis_certificate, AxisCertificate, AxisSettings, AxisSystem};
use crate::mu::{
    refine_peaks, sweep, BlockStructure, MuSettings, SweepResult, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS,
};
use crate::problem::{CertifyOn, LftChoice, Problem};
use serde::Serialize;

/// Largest acceptable relative linearization error of the LFT before the assumption
/// check says Violated (10 %).
pub const LINEARIZATION_LIMIT: f64 = 0.1;

/// Every how many grid frequencies the non-square criteria are evaluated (each point is a
/// convex minimization over the 200 samples).
pub const NONSQUARE_STRIDE: usize = 5;

/// Warm-start chains of the μ(Q22) sweep: the cost per frequency varies by 2× and more
/// along ω, so the grid is cut in more chains than cores to keep both busy to the end
/// (the result depends on the chains, not on the threads).
pub const MU_CHAINS: usize = 6;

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
    /// the exact LFT ([`super::exact_lft`]) and what its reduction did; None when the
    /// file's dependence has none (allowed only under `[analysis] lft = "first_order"`)
    pub lft_exact: Option<(LftModel, ExactLftReport)>,
    /// why there is no exact LFT, when there is none
    pub exact_unavailable: Option<String>,
    /// the first-order LFT's linearization error (max over the samples and the grid of
    /// σ̄(F_u(P, δ) − G(δ)) / σ̄(G(δ)))
    pub linearization: LinearizationError,
    /// the same measure for the exact LFT (round-off), when there is one
    pub exact_linearization: Option<LinearizationError>,
    pub assumptions: Vec<AssumptionCheck>,
    pub warnings: Vec<UncertaintyWarning>,
    /// the parts that need the problem's controller
    pub closed_loop: Option<ClosedLoopAnalysis>,
}

/// μ(Q22) on one structured LFT, with the lower bound's destabilizing δ tried on the
/// exact plant.
#[derive(Debug, Clone)]
pub struct LftMu {
    /// which LFT: `Joint` (first order) or `Exact`
    pub factorization: Factorization,
    pub structure: BlockStructure,
    pub mu: SweepResult,
    /// the lower bound's destabilizing parameter values at the peak (δ_i, not normalized)
    pub worst_delta: Option<Vec<f64>>,
    /// the exact plant's nominal-controller closed loop at `worst_delta`
    pub worst_exact: Option<ClosedLoopPoles>,
    /// the exact plant's closed-loop eigenvalue nearest jω_peak at `worst_delta`
    pub crossing: Option<Crossing>,
    /// the μ certificate over the whole axis ([`crate::mu::axis`]) from `mu`'s scalings,
    /// on the LFT the analysis uses under `[analysis] certify = "axis"` (None otherwise),
    /// or why it could not be given
    pub axis: Option<Result<AxisCertificate, String>>,
}

/// The closed-loop eigenvalue nearest jω_peak of the exact plant at the lower bound's δ.
/// With the exact LFT, det(I − Q22(jω_peak) Δ) = 0 means the exact closed loop has an
/// eigenvalue at jω_peak, so `relative_distance` is round-off.
#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    pub omega_peak_rad_s: f64,
    pub eigenvalue_re: f64,
    pub eigenvalue_im: f64,
    /// |λ − jω_peak| / ω_peak (absolute if ω_peak = 0)
    pub relative_distance: f64,
}

/// What the analysis finds with the problem's controller.
#[derive(Debug, Clone)]
pub struct ClosedLoopAnalysis {
    /// nominal closed-loop poles
    pub poles: ClosedLoopPoles,
    /// seed Eqs. (3a)/(3b) on every NONSQUARE_STRIDE-th grid frequency
    pub nonsquare: NonsquareCriteria,
    /// which LFT the fields below are on (`[analysis] lft`: `Exact` or `Joint`)
    pub lft_used: Factorization,
    /// the structure of Q22 on that LFT (joint first order: seed Eq. (8); exact: the
    /// reduced repetitions of [`super::exact_lft`])
    pub structure: BlockStructure,
    /// μ bounds of Q22·R on the `mu_points` grid of the problem's `[analysis]`,
    /// R = diag(range_i I): μ < 1 is robust stability of the model over the whole box
    /// (of the plant itself with the exact LFT)
    pub mu: SweepResult,
    /// the destabilizing parameter values of the lower bound at the peak (δ_i, not
    /// normalized), when one was found
    pub worst_delta: Option<Vec<f64>>,
    /// the EXACT plant's nominal-controller closed loop at `worst_delta`
    pub worst_exact: Option<ClosedLoopPoles>,
    /// the μ certificate over the whole axis on the LFT used (`[analysis] certify =
    /// "axis"`; None under "grid"), or why it could not be given: sup_ω μ(Q22·R) ≤ its
    /// `upper`, so that 1/upper is robust stability's margin with no frequency unchecked
    pub axis: Option<Result<AxisCertificate, String>>,
    /// a sampled exact plant inside the box μ certifies whose closed loop is unstable
    /// (None: the samples agree with μ); when there is one, no margin holds
    pub contradiction: Option<Contradiction>,
    /// μ on the first-order (joint) LFT
    pub first_order: LftMu,
    /// μ on the exact LFT, when there is one
    pub exact: Option<LftMu>,
}

impl ClosedLoopAnalysis {
    /// Robust stability's margin, the fraction of the stated ranges certified: 1/upper of
    /// [`Self::certified_upper`]; None when the bound is 0 or the samples contradict it.
    pub fn stability_margin(&self) -> Option<f64> {
        let upper = self.certified_upper().0;
        (self.contradiction.is_none() && upper > 0.0).then(|| 1.0 / upper)
    }

    /// The upper bound on sup_ω μ(Q22·R) that holds, and what it covers: the axis
    /// certificate's where there is one, else the grid's peak (grid frequencies and refined
    /// peaks only).
    pub fn certified_upper(&self) -> (f64, CertifyOn) {
        match &self.axis {
            Some(Ok(c)) => (c.upper, CertifyOn::Axis),
            _ => (self.mu.peak.bounds.upper, CertifyOn::Grid),
        }
    }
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
    let (lft_exact, exact_unavailable) =
        match build_exact_lft(plant, &scaling, &ExactLftSettings::default()) {
            Ok(x) => (Some(x), None),
            Err(e @ UncertaintyError::NoExactLft(_)) if a.lft == LftChoice::FirstOrder => {
                (None, Some(e.to_string()))
            }
            Err(e) => return Err(e),
        };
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
            // rigid bounds, linearization errors and the non-square criteria all read
            // the same samples and nothing of each other: side by side (the non-square
            // chains alone leave a core idle for part of their run)
            let ((rigid, errors), nonsquare) = rayon::join(
                || {
                    rayon::join(
                        || {
                            rigid_bounds(
                                plant,
                                &problem.rigid_states,
                                &scaling,
                                &omega_rad_s,
                                &total_deltas,
                                a.control_power_uncertainty,
                            )
                        },
                        // both LFTs against the same G(δ) at the same samples: computed once
                        || {
                            let mut models = vec![&lft_separate];
                            models.extend(lft_exact.as_ref().map(|(m, _)| m));
                            linearization_errors(&models, plant, &total_deltas, &omega_rad_s)
                        },
                    )
                },
                || {
                    problem
                        .controller
                        .as_ref()
                        .map(|k| {
                            let grid: Vec<f64> = omega_rad_s
                                .iter()
                                .step_by(NONSQUARE_STRIDE)
                                .copied()
                                .collect();
                            nonsquare_criteria_sampled(
                                plant,
                                &scaling,
                                k,
                                &total_deltas,
                                &grid,
                                &NonsquareSettings::default(),
                            )
                            .map(|(nonsquare, _)| nonsquare)
                        })
                        .transpose()
                },
            );
            let rigid = rigid?;
            let mut errors = errors?.into_iter();
            let linearization = errors.next().ok_or(UncertaintyError::ZeroSamples)?;
            let exact_linearization = errors.next();
            let nonsquare = nonsquare?;
            Ok((
                additive,
                rigid,
                linearization,
                exact_linearization,
                nonsquare,
            ))
        },
        || {
            problem
                .controller
                .as_ref()
                .map(|k| {
                    // the axis certificate is for the LFT whose μ the analysis reports
                    let axis = a.certify == CertifyOn::Axis;
                    let exact_used = lft_exact.is_some() && a.lft == LftChoice::Exact;
                    let (first, exact) = rayon::join(
                        || structured_mu(problem, &scaling, k, &lft_joint, axis && !exact_used),
                        || {
                            lft_exact
                                .as_ref()
                                .map(|(m, _)| structured_mu(problem, &scaling, k, m, axis))
                                .transpose()
                        },
                    );
                    Ok::<_, UncertaintyError>((first?, exact?))
                })
                .transpose()
        },
    );
    let (additive, rigid, linearization, exact_linearization, nonsquare) = open_loop?;
    let structured = structured?;
    let closed_loop = structured
        .zip(nonsquare)
        .map(|((first, exact), nonsquare)| {
            let used = match (&exact, a.lft) {
                (Some(e), LftChoice::Exact) => e.lft_mu.clone(),
                _ => first.lft_mu.clone(),
            };
            ClosedLoopAnalysis {
                poles: first.poles,
                nonsquare,
                lft_used: used.factorization,
                structure: used.structure,
                mu: used.mu,
                worst_delta: used.worst_delta,
                worst_exact: used.worst_exact,
                axis: used.axis,
                contradiction: None,
                first_order: first.lft_mu,
                exact: exact.map(|e| e.lft_mu),
            }
        });
    let mut closed_loop = closed_loop;
    if let (Some(c), Some(k)) = (closed_loop.as_mut(), problem.controller.as_ref()) {
        let lft = match c.lft_used {
            Factorization::Exact => lft_exact.as_ref().map(|(m, _)| m).unwrap_or(&lft_joint),
            _ => &lft_joint,
        };
        let deltas: Vec<Vec<f64>> = additive.all_samples().map(|s| s.delta.clone()).collect();
        c.contradiction = sampled_contradiction(
            problem,
            &scaling,
            k,
            lft,
            &c.structure,
            c.certified_upper(),
            &deltas,
        )?;
    }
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
        lft_exact,
        exact_unavailable,
        linearization,
        exact_linearization,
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
    lft_mu: LftMu,
}

fn structured_mu(
    problem: &Problem,
    scaling: &SignalScaling,
    k: &crate::problem::Controller,
    lft: &LftModel,
    certify_axis: bool,
) -> Result<StructuredMu, UncertaintyError> {
    let a = &problem.analysis;
    let plant = &problem.plant;
    let ks = k.scaled(&scaling.input, &scaling.output);
    let poles = closed_loop_poles(&scaling.apply(plant.nominal())?, &ks.feedback())?;
    // δ_i = range_i·δ̃_i with |δ̃_i| ≤ 1: det(I − Q22 Δ) = det(I − (Q22 R) Δ̃) with
    // R = diag(range_i I_{k_i}), so μ(Q22 R) < 1 is robust stability on the box
    let (structure, column_range) = q22_structure(lft, plant.parameters())?;
    let used: Vec<_> = lft.blocks.iter().filter(|b| b.size > 0).collect();
    let q22_at = |grid: &[f64]| q22_scaled(lft, &ks, &column_range, grid);
    let mu_grid = log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.mu_points);
    let settings = MuSettings {
        sweep_chunk: a.mu_points.div_ceil(MU_CHAINS),
        ..MuSettings::default()
    };
    let mut mu = sweep(&mu_grid, &q22_at(&mu_grid)?, &structure, &settings, None)?;
    // between grid points every local peak within half of the highest is refined on the
    // same model (a real-μ kink second on the grid can be first between its points); a
    // frequency that cannot be evaluated there (on a pole) leaves the grid peak in place
    refine_peaks(
        &mut mu,
        |w| {
            q22_at(&[w]).map(|mut v| v.remove(0)).unwrap_or_else(|_| {
                crate::linalg::CMat::zeros(structure.q_shape().0, structure.q_shape().1)
            })
        },
        &structure,
        &settings,
        LOCAL_PEAK_SHARE,
        MAX_LOCAL_PEAKS,
    )?;
    // the lower bound's Δ̃ as parameter values δ_i = range_i·δ̃_i, and the exact
    // plant's closed loop there: is the first-order model's worst case real?
    let worst = mu.peak.bounds.perturbation.as_ref().map(|p| {
        let channels = used.iter().map(|b| {
            let range = plant.parameters()[b.parameter].range;
            (Some(b.parameter), b.size, range)
        });
        perturbation_delta(channels, plant.parameters().len(), p).1
    });
    let worst_exact = match &worst {
        Some(d) => Some(closed_loop_poles(
            &scaling.apply(&plant.at(d)?)?,
            &ks.feedback(),
        )?),
        None => None,
    };
    let crossing = match (&worst_exact, lft.factorization) {
        (Some(cl), Factorization::Exact) => {
            let w = mu.peak.omega_rad_s;
            cl.poles
                .iter()
                .map(|q| {
                    let d = q.re.hypot(q.im - w);
                    (d, q)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(d, q)| Crossing {
                    omega_peak_rad_s: w,
                    eigenvalue_re: q.re,
                    eigenvalue_im: q.im,
                    relative_distance: if w > 0.0 { d / w } else { d },
                })
        }
        _ => None,
    };
    // over the whole axis, from the sweep's scalings, on Q22(s) as a state space under
    // the static law u = −K y (a nominal loop that is not stable gets no certificate)
    let axis = certify_axis.then(|| -> Result<AxisCertificate, String> {
        let (q, _) = static_law(&ks.feedback())
            .and_then(|law| q22_scaled_realization(lft, plant.parameters(), &law))
            .map_err(|e| format!("Q22(s) has no state space: {e}"))?;
        AxisSystem::new(&q, &structure)
            .and_then(|system| axis_certificate(&system, &mu, &AxisSettings::default()))
            .map_err(|e| e.to_string())
    });
    Ok(StructuredMu {
        poles,
        lft_mu: LftMu {
            factorization: lft.factorization,
            structure,
            mu,
            worst_delta: worst,
            worst_exact,
            crossing,
            axis,
        },
    })
}

/// Q22·R of `lft` under the static law u = −(K1 + K2) y of the scaled controller `ks` on
/// `grid` (R = diag(range_i I_{k_i}) on the columns, `column_range`).
fn q22_scaled(
    lft: &LftModel,
    ks: &crate::problem::Controller,
    column_range: &[f64],
    grid: &[f64],
) -> Result<Vec<crate::linalg::CMat>, UncertaintyError> {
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
}

/// Bisection steps on the scale t of a sample's δ where its exact closed loop loses
/// stability (the bracket narrows to 2⁻⁴⁰ of the sample's scale).
const CROSSING_BISECTIONS: usize = 40;

/// An exact plant drawn inside the box that μ calls robustly stable, B(1/upper), whose
/// closed loop with the problem's controller is not stable: μ's certificate and the
/// samples contradict each other, so no margin is printed.
#[derive(Debug, Clone, Serialize)]
pub struct Contradiction {
    /// the upper bound that claimed robust stability, and what it covered
    pub claimed_upper: f64,
    pub claimed_on: CertifyOn,
    /// samples inside B(1/claimed_upper) whose exact closed loop is not stable, of `of`
    pub unstable: usize,
    pub of: usize,
    /// the first of them: its δ (relative variations, parameter order) and its scale
    /// max_i |δ_i| / range_i
    pub delta: Vec<f64>,
    pub scale: f64,
    /// along t·δ, the smallest t found not stable (bisection from the stable nominal loop)
    pub crossing_scale: f64,
    /// |Im λ| of the rightmost closed-loop pole there: where it crosses the imaginary axis
    pub crossing_omega_rad_s: f64,
    /// μ of Q22·R at that frequency (on the LFT used; on the exact LFT at least
    /// 1/crossing_scale)
    pub mu_lower_at_crossing: f64,
    pub mu_upper_at_crossing: f64,
}

/// The samples' exact closed loops under the problem's controller against the box μ
/// certifies: the first contradiction, if any (None also when μ certifies no box, upper
/// ≥ 1/smallest sample scale, or the nominal loop is unstable).
#[allow(clippy::too_many_arguments)]
fn sampled_contradiction(
    problem: &Problem,
    scaling: &SignalScaling,
    k: &crate::problem::Controller,
    lft: &LftModel,
    structure: &BlockStructure,
    claimed: (f64, CertifyOn),
    deltas: &[Vec<f64>],
) -> Result<Option<Contradiction>, UncertaintyError> {
    use rayon::prelude::*;
    let plant = &problem.plant;
    let ks = k.scaled(&scaling.input, &scaling.output);
    let feedback = ks.feedback();
    let params = plant.parameters();
    let stable_at = |d: &[f64]| -> Result<(bool, Vec<crate::model::Pole>), UncertaintyError> {
        let cl = closed_loop_poles(&scaling.apply(&plant.at(d)?)?, &feedback)?;
        Ok((cl.stable, cl.poles))
    };
    if !stable_at(&vec![0.0; params.len()])?.0 {
        return Ok(None);
    }
    let scale_of = |d: &[f64]| {
        d.iter()
            .zip(params)
            .map(|(x, p)| x.abs() / p.range)
            .fold(0.0, f64::max)
    };
    // inside B(1/upper): scale·upper < 1 (every sample when the upper bound is 0)
    let inside: Vec<&Vec<f64>> = deltas
        .iter()
        .filter(|d| scale_of(d) * claimed.0 < 1.0)
        .collect();
    let unstable: Vec<bool> = inside
        .par_iter()
        .map(|d| stable_at(d).map(|(s, _)| !s))
        .collect::<Result<_, _>>()?;
    let count = unstable.iter().filter(|&&u| u).count();
    let Some(first) = unstable.iter().position(|&u| u).map(|i| inside[i].clone()) else {
        return Ok(None);
    };
    let at = |t: f64| first.iter().map(|x| t * x).collect::<Vec<f64>>();
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..CROSSING_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if stable_at(&at(mid))?.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (_, poles) = stable_at(&at(hi))?;
    let crossing_omega_rad_s = poles
        .iter()
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .map_or(0.0, |p| p.im.abs());
    let (_, column_range) = q22_structure(lft, params)?;
    let q = q22_scaled(lft, &ks, &column_range, &[crossing_omega_rad_s])?;
    let bounds = crate::mu::mu_bounds(q[0].as_ref(), structure, &MuSettings::default(), None)?;
    let scale = scale_of(&first);
    Ok(Some(Contradiction {
        claimed_upper: claimed.0,
        claimed_on: claimed.1,
        unstable: count,
        of: inside.len(),
        delta: first,
        scale,
        crossing_scale: hi * scale,
        crossing_omega_rad_s,
        mu_lower_at_crossing: bounds.lower,
        mu_upper_at_crossing: bounds.upper,
    }))
}

/// A μ lower bound's destabilizing Δ̃ (σ̄ = 1/lower) in parameter order: its direction
/// Δ̃_i and the relative variations δ_i = range_i Δ̃_i, which on the LFT put a closed-loop
/// pole at jω_peak. `channels` are Δ's repeated real blocks in order, each as (the
/// parameter it stands for, if any; its size; its range); a parameter without a block
/// gets 0.
pub fn perturbation_delta(
    channels: impl IntoIterator<Item = (Option<usize>, usize, f64)>,
    parameters: usize,
    perturbation: &crate::linalg::CMat,
) -> (Vec<f64>, Vec<f64>) {
    let (mut direction, mut delta) = (vec![0.0; parameters], vec![0.0; parameters]);
    let mut row = 0;
    for (parameter, size, range) in channels {
        if let Some(i) = parameter {
            direction[i] = perturbation[(row, row)].re;
            delta[i] = range * direction[i];
        }
        row += size;
    }
    (direction, delta)
}
