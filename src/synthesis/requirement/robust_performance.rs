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
//!
//! Stated by `[design.performance]` for a structure that tracks an output (Δ_p's outputs
//! are the references r). Its channels join the design model, so the K step minimizes
//! μ_RP. Its rule: every sampled exact plant inside the box is stable with ‖T_p‖ within
//! the bound.

#![allow(non_snake_case)]

use crate::linalg::{sigma_max, CMat};
use crate::model::FrequencyResponder;
use crate::problem::Problem;
use crate::synthesis::certify::certificate::{
    Certified, Failure, Findings, PerformanceCertificate, RequirementCheck, SampledPerformance,
};
use crate::synthesis::certify::exact_plant::{uniform_in_box, ExactClosedLoop, INSIDE_BOX};
use crate::synthesis::certify::grid::refined_sweep;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::generalized::{GeneralizedPlant, PerformanceWeights};
use crate::synthesis::requirement::contract::{Certification, Objective, Requirement};
use crate::synthesis::SynthesisError;
use rayon::prelude::*;

/// The name of this requirement.
pub const NAME: &str = "robust_performance";

/// The ChaCha8 stream of the performance samples (the stability samples use 0–2).
const STREAM_PERFORMANCE: u64 = 3;

/// A sampled ‖T_p‖ counts as within μ_RP upper when above it by less than this, relative:
/// the norm and the bound are computed by different methods, each to round-off.
pub const NORM_ROUND_OFF: f64 = 1e-9;

/// Robust performance with the weights of `[design.performance]`.
pub struct RobustPerformance {
    weights: PerformanceWeights,
}

/// Stated where the file has `[design.performance]` and the structure tracks an output.
pub fn stated(
    problem: &Problem,
    structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    Ok(performance_weights(problem, structure)?
        .map(|weights| Box::new(RobustPerformance { weights }) as Box<dyn Requirement>))
}

/// The weights of the file's `[design.performance]` for `structure`: None without the
/// section, or when the structure tracks no output (no reference r for Δ_p to drive).
pub fn performance_weights(
    problem: &Problem,
    structure: &TunableStructure,
) -> Result<Option<PerformanceWeights>, SynthesisError> {
    match problem.design.as_ref().and_then(|d| d.performance.as_ref()) {
        Some(spec) if !structure.tracked.is_empty() => {
            Ok(Some(PerformanceWeights::new(spec, structure)?))
        }
        _ => Ok(None),
    }
}

impl Requirement for RobustPerformance {
    fn name(&self) -> &'static str {
        NAME
    }

    fn channels(
        &self,
        model: DesignModel,
        structure: &TunableStructure,
    ) -> Result<DesignModel, SynthesisError> {
        model.with_performance(self.weights.clone(), structure)
    }

    fn objective(&self) -> Option<Objective> {
        Some(Objective::RobustPerformance)
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let model = self.channels(on.model.clone(), on.structure)?;
        let found = certify_performance(on, &model, &self.weights)?;
        let mut failures = Vec::new();
        let p = &found;
        if !p.sampled.within_bound {
            failures.push(Failure {
                requirement: NAME,
                finding: "robust performance does not hold as certified".into(),
                consequence: format!(
                    "of {} sampled exact plants in the box scaled by {:.3}, {} are unstable and the largest weighted ‖T_p‖ is {:.4} against μ_RP upper {:.4}",
                    p.sampled.count, p.sampled.box_scale, p.sampled.unstable, p.sampled.worst_norm, p.mu_peak_upper
                ),
            });
        }
        Ok(Certified {
            check: RequirementCheck {
                name: NAME,
                failures,
            },
            findings: Findings::Performance(Box::new(found)),
            targets: Vec::new(),
        })
    }
}

/// ‖T_p(jω)‖ of the exact plant at δ on `grid`, None where its closed loop is unstable.
pub fn exact_performance(
    exact: &ExactClosedLoop<'_>,
    weights: &PerformanceWeights,
    structure: &TunableStructure,
    x: &[f64],
    delta: &[f64],
    grid: &[f64],
) -> Result<Option<Vec<f64>>, SynthesisError> {
    let g = exact.plant_at(delta)?;
    if !exact.loop_of(&g, delta)?.stable {
        return Ok(None);
    }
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

/// Certifies the robust performance of the structure at x on `model` (the flexible model
/// with the performance channels of `weights`, [`DesignModel::with_performance`]).
fn certify_performance(
    on: &Certification<'_>,
    model: &DesignModel,
    weights: &PerformanceWeights,
) -> Result<PerformanceCertificate, SynthesisError> {
    let (structure, x, grid) = (on.structure, on.x, &on.grid);
    let sweep = refined_sweep(model, structure, x, grid)?;
    let peak = sweep.peak.bounds.clone();
    let params = on.problem.plant.parameters();
    let (delta, worst_norm) = match &peak.perturbation {
        Some(p) => {
            let delta = model.perturbation_delta(params.len(), p).1;
            let at = [sweep.peak.omega_rad_s];
            let norm = exact_performance(on.exact, weights, structure, x, &delta, &at)?;
            (delta, norm.map(|t| t[0]))
        }
        None => (vec![0.0; params.len()], None),
    };

    let box_scale = if peak.upper > 1.0 {
        (1.0 - INSIDE_BOX) / peak.upper
    } else {
        1.0
    };
    let deltas = uniform_in_box(
        &on.exact.ranges(),
        box_scale,
        on.settings.performance_samples,
        on.settings.exact.seed,
        STREAM_PERFORMANCE,
    );
    let norms = deltas
        .par_iter()
        .map(|d| {
            Ok(exact_performance(on.exact, weights, structure, x, d, grid)?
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
            within_bound: unstable == 0 && worst <= peak.upper * (1.0 + NORM_ROUND_OFF),
        },
    })
}
