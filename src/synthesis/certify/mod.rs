//! Certification of a designed controller on the FLEXIBLE uncertain plant, never on the
//! design grid alone:
//!
//! - μ of Q = Q22·R (seed Eq. (8) structure, R = diag(range_i I_{k_i})) on a grid at least
//!   ten times denser than the design grid, with every local peak within half of the
//!   highest refined between points, and at the frequency where the exact plant's
//!   destabilizing pole crosses the imaginary axis (on the exact LFT μ there is at least
//!   1/scale, so the margin cannot exceed the exact plant's destabilizing scale): mixed
//!   (D–G) upper and lower bounds, and the margin 1/μ_peak_upper, the fraction of the
//!   stated ranges over which the model is guaranteed robustly stable: on the exact LFT
//!   (`[analysis] lft = "exact"`, the default) that is the parametric plant itself, on
//!   the first-order one its linearization;
//! - the lower bound's destabilizing Δ̃ as parameter values δ_i = range_i Δ̃_i, and the
//!   EXACT plant's closed loop there;
//! - closed-loop poles of seeded sampled EXACT plants inside the margin box, and the
//!   smallest scale of the ranges at which the exact plant loses stability (along the
//!   lower bound's δ, the vertices and random directions; [`crate::synthesis::certify::exact_plant`]).
//!
//! An exact plant inside the certified box that is unstable is the linearization error
//! of the first-order LFT showing (on the exact LFT it would be a defect); it is reported,
//! not hidden.

pub mod exact_plant;

use crate::linalg::CMat;
use crate::model::log_grid;
use crate::mu::{
    refine_peak, refine_peaks, MuSettings, PeakInfo, SweepResult, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS,
};
use crate::problem::Problem;
use crate::synthesis::certify::exact_plant::{
    closed_loop_at, destabilizing_scale, sample_exact, DestabilizingScale, ExactLoop,
    ExactSettings, SampledPlants,
};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::q::{mu_sweep, q_at};
use crate::synthesis::requirement::robust_performance::PerformanceCertificate;
use crate::synthesis::SynthesisError;
use crate::uncertainty::SignalScaling;
use serde::Serialize;

/// Settings of [`certify`].
#[derive(Debug, Clone)]
pub struct CertifySettings {
    /// frequencies of the dense grid (default 400: ten times the default design grid)
    pub points: usize,
    pub omega_min_rad_s: f64,
    pub omega_max_rad_s: f64,
    /// add ω = 0 where K(0) is finite (default true)
    pub include_dc: bool,
    pub exact: ExactSettings,
    /// exact plants whose weighted performance is sampled, with performance channels
    /// (default 200: each is a frequency response on the whole dense grid)
    pub performance_samples: usize,
}

impl Default for CertifySettings {
    fn default() -> Self {
        Self {
            points: 400,
            omega_min_rad_s: 0.01,
            omega_max_rad_s: 1000.0,
            include_dc: true,
            exact: ExactSettings::default(),
            performance_samples: 200,
        }
    }
}

/// What the certification found.
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// the LFT the μ bounds are computed on (None: the rigid model's)
    pub lft: Option<crate::problem::LftChoice>,
    pub omega_rad_s: Vec<f64>,
    pub mu_upper: Vec<f64>,
    pub mu_lower: Vec<f64>,
    pub mu_peak_upper: f64,
    pub mu_peak_lower: f64,
    pub omega_peak: f64,
    /// 1/μ_peak_upper (None when the bound is 0: no destabilizing δ of any size)
    pub stability_margin: Option<f64>,
    /// lower ≤ upper at every point
    pub lower_below_upper: bool,
    /// frequencies the bounds were computed on: the dense grid and the frequency where
    /// the exact plant's destabilizing pole crosses the axis
    /// ([`DestabilizingScale::crossing_omega_rad_s`])
    pub certified_on_grid: usize,
    /// the nominal closed loop (δ = 0) of the exact plant
    pub nominal: ExactLoop,
    /// the lower bound's destabilizing δ, parameter by parameter (relative variations)
    pub worst_delta: Vec<(String, f64)>,
    /// the exact plant's closed loop at `worst_delta`
    pub worst_exact: Option<ExactLoop>,
    /// sampled exact plants inside the box scaled by min(margin, 1)
    pub sampled: SampledPlants,
    pub destabilizing: DestabilizingScale,
    /// robust performance on the same LFT, when the problem has performance channels
    /// and the structure tracks an output
    pub performance: Option<PerformanceCertificate>,
}

impl Certificate {
    /// The smallest scale of the ranges at which the search found the exact plant unstable,
    /// when that lies inside the box the margin certifies (the sampled box,
    /// min(margin, 1)): the LFT's linearization error showing, as an unstable sample does.
    /// None when the search found nothing that small.
    pub fn exact_unstable_inside(&self) -> Option<f64> {
        self.destabilizing
            .smallest
            .as_ref()
            .and_then(|d| d.scale)
            .filter(|&s| s < self.sampled.box_scale)
    }
}

/// The certification grid: `points` log-spaced frequencies, and ω = 0 where K(0) is
/// finite.
pub fn dense_grid(settings: &CertifySettings, structure: &TunableStructure) -> Vec<f64> {
    let mut grid = log_grid(
        settings.omega_min_rad_s,
        settings.omega_max_rad_s,
        settings.points,
    );
    if settings.include_dc && !structure.has_integrator() {
        grid.insert(0, 0.0);
    }
    grid
}

/// All bounds of Q(jω, x) = N·R on `grid`, every local peak of the upper bound within
/// [`LOCAL_PEAK_SHARE`] of the highest refined between points
/// ([`crate::mu::refine_peaks`]): a real-μ peak is a sharp kink, and one that is second on
/// the grid can be first between its points.
pub fn refined_sweep(
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    grid: &[f64],
) -> Result<SweepResult, SynthesisError> {
    let mu = MuSettings::default();
    let mut sweep = mu_sweep(model, structure, x, grid, &mu, None)?;
    refine_peaks(
        &mut sweep,
        q_at(model, structure, x),
        &model.structure,
        &mu,
        LOCAL_PEAK_SHARE,
        MAX_LOCAL_PEAKS,
    )?;
    Ok(sweep)
}

/// Adds ω to the sweep (all bounds) and refines the peak around it; the sweep's peak
/// becomes this one where it is higher.
fn add_frequency(
    sweep: &mut SweepResult,
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    omega_rad_s: f64,
) -> Result<(), SynthesisError> {
    let at = sweep.omega_rad_s.partition_point(|&w| w < omega_rad_s);
    if sweep.omega_rad_s.get(at) == Some(&omega_rad_s) {
        return Ok(());
    }
    let mu = MuSettings::default();
    let point = mu_sweep(model, structure, x, &[omega_rad_s], &mu, None)?;
    sweep.omega_rad_s.insert(at, omega_rad_s);
    sweep.bounds.insert(at, point.bounds[0].clone());
    let mut before = sweep.peak.clone();
    if before.grid_index >= at {
        before.grid_index += 1;
    }
    sweep.peak = PeakInfo {
        grid_index: at,
        omega_rad_s,
        bounds: point.bounds[0].clone(),
        refined: false,
    };
    refine_peak(sweep, q_at(model, structure, x), &model.structure, &mu)?;
    if sweep.peak.bounds.upper <= before.bounds.upper {
        sweep.peak = before;
    }
    Ok(())
}

/// A lower bound's Δ̃ (σ̄ = 1/lower) in parameter order: its direction Δ̃_i and the
/// relative variations δ_i = range_i Δ̃_i, which on the model's LFT put a closed-loop
/// pole at jω_peak (0 for parameters without a block).
pub fn perturbation_delta(
    model: &DesignModel,
    parameters: usize,
    perturbation: &CMat,
) -> (Vec<f64>, Vec<f64>) {
    let (mut direction, mut delta) = (vec![0.0; parameters], vec![0.0; parameters]);
    let mut row = 0;
    for c in &model.channels {
        if let Some(i) = c.parameter {
            direction[i] = perturbation[(row, row)].re;
            delta[i] = c.range * direction[i];
        }
        row += c.size;
    }
    (direction, delta)
}

/// Certifies `x` on the flexible model `model` of `problem`.
pub fn certify(
    problem: &Problem,
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    settings: &CertifySettings,
) -> Result<Certificate, SynthesisError> {
    let grid = dense_grid(settings, structure);
    let mut sweep = refined_sweep(model, structure, x, &grid)?;
    let scaling = SignalScaling::scaled(problem);
    let params = problem.plant.parameters();
    let nominal = closed_loop_at(
        &problem.plant,
        &scaling,
        structure,
        x,
        &vec![0.0; params.len()],
    )?;
    let destabilizing = destabilizing_scale(
        &problem.plant,
        &scaling,
        structure,
        x,
        sweep
            .peak
            .bounds
            .perturbation
            .as_ref()
            .map(|p| perturbation_delta(model, params.len(), p).0)
            .as_deref(),
        &settings.exact,
    )?;
    // where the exact plant's pole crosses the axis, μ on the exact LFT is at least
    // 1/scale: that frequency joins the sweep, so that the margin never claims a box
    // in which the search has already found an unstable exact plant (a kink between
    // grid points, or a peak the grid did not resolve)
    if let Some(w) = destabilizing.crossing_omega_rad_s {
        if w > 0.0 || grid.first() == Some(&0.0) {
            add_frequency(&mut sweep, model, structure, x, w)?;
        }
    }
    let peak = &sweep.peak.bounds;
    let margin = (peak.upper > 0.0).then(|| 1.0 / peak.upper);
    let mu_upper: Vec<f64> = sweep.bounds.iter().map(|b| b.upper).collect();
    let mu_lower: Vec<f64> = sweep.bounds.iter().map(|b| b.lower).collect();
    let lower_below_upper = sweep
        .bounds
        .iter()
        .chain(std::iter::once(peak))
        .all(|b| b.lower <= b.upper * (1.0 + 1e-6) + 1e-12);

    // the lower bound's Δ̃ (σ̄ = 1/lower) as δ_i = range_i Δ̃_i: on the model's LFT it
    // puts a closed-loop pole at jω_peak
    let delta = match &peak.perturbation {
        Some(p) => perturbation_delta(model, params.len(), p).1,
        None => vec![0.0; params.len()],
    };
    let worst_exact = match peak.perturbation {
        Some(_) => Some(closed_loop_at(
            &problem.plant,
            &scaling,
            structure,
            x,
            &delta,
        )?),
        None => None,
    };
    let box_scale = margin.unwrap_or(1.0).min(1.0) * (1.0 - 1e-6);
    let sampled = sample_exact(
        &problem.plant,
        &scaling,
        structure,
        x,
        box_scale,
        &settings.exact,
    )?;
    Ok(Certificate {
        lft: model.lft_kind,
        mu_peak_upper: peak.upper,
        mu_peak_lower: peak.lower,
        omega_peak: sweep.peak.omega_rad_s,
        stability_margin: margin,
        lower_below_upper,
        certified_on_grid: sweep.omega_rad_s.len(),
        omega_rad_s: sweep.omega_rad_s.clone(),
        mu_upper,
        mu_lower,
        nominal,
        worst_delta: params
            .iter()
            .zip(&delta)
            .map(|(p, &d)| (p.name.clone(), d))
            .collect(),
        worst_exact,
        sampled,
        destabilizing,
        performance: None,
    })
}
