//! Robust performance (seed "Performance Robustness"): the weighted tracking errors and
//! controls z_p = [W_e e; W_u u] and the references r close through a fictitious full
//! complex block Δ_p, r = Δ_p z_p, beside the parameters' Δ(δ̃). By the main loop theorem,
//!
//!   μ_Δ̂(Q(jω)) ≤ β at every ω, Δ̂ = diag(Δ(δ̃), Δ_p)
//!   ⟺ for every δ̃ in the box scaled by 1/β: stable, and ‖T_p(δ̃)‖_∞ ≤ β,
//!
//! with T_p(δ̃) = F_u(Q, Δ(δ̃)) the map r → z_p. So μ_peak_upper < 1 is robust performance
//! over the whole box, and every exact plant inside the box scaled by min(1, 1/β) has
//! ‖T_p‖ ≤ β; conversely the lower bound's δ̃ (σ̄ = 1/lower) leaves ‖T_p(jω_peak)‖ ≥ lower
//! (a Δ_p of σ̄ 1/lower closes a loop through it). On the exact LFT both claims are about
//! the parametric plant itself, and this module checks them there.

#![allow(non_snake_case)]

use crate::linalg::{sigma_max, CMat};
use crate::model::FrequencyResponder;
use crate::problem::Problem;
use crate::synthesis::certify::exact_plant::closed_loop_at;
use crate::synthesis::certify::{dense_grid, perturbation_delta, refined_sweep, CertifySettings};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::generalized::{GeneralizedPlant, PerformanceWeights};
use crate::synthesis::SynthesisError;
use crate::uncertainty::SignalScaling;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// The ChaCha8 stream of the performance samples (the stability samples use 0–2).
const STREAM_PERFORMANCE: u64 = 3;

/// Exact plants whose performance is sampled.
#[derive(Debug, Clone, Serialize)]
pub struct SampledPerformance {
    pub count: usize,
    /// s of the box B(s) sampled: min(1, 1/μ_peak_upper)
    pub box_scale: f64,
    /// samples whose exact closed loop is not stable (‖T_p‖ is then unbounded)
    pub unstable: usize,
    /// the largest ‖T_p(jω)‖ over the samples and the certification grid
    pub worst_norm: f64,
    /// the δ of `worst_norm` (relative variations, parameter order)
    pub worst_delta: Vec<f64>,
    /// every sample stable with ‖T_p‖ ≤ μ_peak_upper on the grid
    pub within_bound: bool,
}

/// What the robust-performance certification found.
#[derive(Debug, Clone, Serialize)]
pub struct PerformanceCertificate {
    pub omega_rad_s: Vec<f64>,
    pub mu_upper: Vec<f64>,
    pub mu_lower: Vec<f64>,
    pub mu_peak_upper: f64,
    pub mu_peak_lower: f64,
    pub omega_peak: f64,
    /// μ_peak_upper < 1: the weighted performance ‖T_p‖_∞ < 1 for every δ in the box
    pub robust_performance: bool,
    /// the lower bound's destabilizing δ (relative variations) and ‖T_p(jω_peak)‖ of the
    /// exact plant there (at least μ_peak_lower on the exact LFT)
    pub worst_delta: Vec<(String, f64)>,
    pub worst_norm: Option<f64>,
    pub sampled: SampledPerformance,
}

/// ‖T_p(jω)‖ of the exact plant at δ on `grid`, None where its closed loop is unstable.
pub fn exact_performance(
    problem: &Problem,
    weights: &PerformanceWeights,
    structure: &TunableStructure,
    x: &[f64],
    delta: &[f64],
    grid: &[f64],
) -> Result<Option<Vec<f64>>, SynthesisError> {
    let scaling = SignalScaling::scaled(problem);
    if !closed_loop_at(&problem.plant, &scaling, structure, x, delta)?.stable {
        return Ok(None);
    }
    let g = scaling.apply(&problem.plant.at(delta)?)?;
    let fr = FrequencyResponder::new(&g)?;
    let G = grid
        .iter()
        .map(|&w| fr.eval(w))
        .collect::<Result<Vec<_>, _>>()?;
    let (p, m, n) = (g.n_outputs(), g.n_inputs(), grid.len());
    // no uncertainty channel: w = r, z = z_p
    let plant = GeneralizedPlant::from_blocks(
        grid,
        &G,
        &vec![CMat::zeros(p, 0); n],
        &vec![CMat::zeros(0, m); n],
        &vec![CMat::zeros(0, 0); n],
        structure,
        Some(weights),
    )?;
    let t = plant.closed_loop(structure, x)?;
    Ok(Some(
        t.iter()
            .map(|t| Ok(sigma_max(t.as_ref())?))
            .collect::<Result<_, SynthesisError>>()?,
    ))
}

/// Certifies the robust performance of `x` on `model` (a flexible model with its
/// performance channels, [`DesignModel::with_performance`]).
pub fn certify_performance(
    problem: &Problem,
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    settings: &CertifySettings,
) -> Result<PerformanceCertificate, SynthesisError> {
    let weights =
        model
            .performance
            .as_ref()
            .ok_or_else(|| SynthesisError::NoPerformanceChannel {
                structure: structure.name.clone(),
            })?;
    let grid = dense_grid(settings, structure);
    let sweep = refined_sweep(model, structure, x, &grid)?;
    let peak = sweep.peak.bounds.clone();
    let params = problem.plant.parameters();
    let (delta, worst_norm) = match &peak.perturbation {
        Some(p) => {
            let delta = perturbation_delta(model, params.len(), p).1;
            let at = [sweep.peak.omega_rad_s];
            let norm = exact_performance(problem, weights, structure, x, &delta, &at)?;
            (delta, norm.map(|t| t[0]))
        }
        None => (vec![0.0; params.len()], None),
    };

    let box_scale = if peak.upper > 1.0 {
        (1.0 - 1e-6) / peak.upper
    } else {
        1.0
    };
    let mut rng = ChaCha8Rng::seed_from_u64(settings.exact.seed);
    rng.set_stream(STREAM_PERFORMANCE);
    let deltas: Vec<Vec<f64>> = (0..settings.performance_samples)
        .map(|_| {
            params
                .iter()
                .map(|p| box_scale * p.range * (2.0 * rng.gen::<f64>() - 1.0))
                .collect()
        })
        .collect();
    let norms = deltas
        .par_iter()
        .map(|d| {
            Ok(exact_performance(problem, weights, structure, x, d, &grid)?
                .map(|t| t.into_iter().fold(0.0, f64::max)))
        })
        .collect::<Result<Vec<Option<f64>>, SynthesisError>>()?;
    let unstable = norms.iter().filter(|n| n.is_none()).count();
    let (worst_i, worst) = norms
        .iter()
        .enumerate()
        .filter_map(|(i, n)| n.map(|n| (i, n)))
        .fold(
            (None, 0.0),
            |(bi, b), (i, n)| {
                if n > b {
                    (Some(i), n)
                } else {
                    (bi, b)
                }
            },
        );
    Ok(PerformanceCertificate {
        mu_upper: sweep.bounds.iter().map(|b| b.upper).collect(),
        mu_lower: sweep.bounds.iter().map(|b| b.lower).collect(),
        omega_rad_s: sweep.omega_rad_s.clone(),
        mu_peak_upper: peak.upper,
        mu_peak_lower: peak.lower,
        omega_peak: sweep.peak.omega_rad_s,
        robust_performance: peak.upper < 1.0,
        worst_delta: params
            .iter()
            .zip(&delta)
            .map(|(p, &d)| (p.name.clone(), d))
            .collect(),
        worst_norm,
        sampled: SampledPerformance {
            count: deltas.len(),
            box_scale,
            unstable,
            worst_norm: worst,
            worst_delta: worst_i.map(|i| deltas[i].clone()).unwrap_or_default(),
            within_bound: unstable == 0 && worst <= peak.upper * (1.0 + 1e-9),
        },
    })
}
