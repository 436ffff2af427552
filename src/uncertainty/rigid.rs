//! Neglected elastic dynamics and control-effectiveness uncertainty (seed section
//! "Analysis of the Uncertainty Models", second and third cases):
//!
//! - G_rigid: the flexible nominal model with the elastic states residualized
//!   (η̇ = η̈ = 0, DC gain preserved);
//! - Δ_rigid = Ḡ − G_rigid, the error of the rigid-body assumption alone;
//! - Δ*_{a+rigid} = Δa* + Δ_rigid, i.e. {G^i − G_rigid}, bounded by
//!   sup_i σ̄(G^i(jω) − G_rigid(jω)) (seed Fig. 6);
//! - Δ_cs = G_rigid·diag(±c, …, ±c) over all 2^m sign patterns, c the control-power
//!   uncertainty (0.2 in the seed), bounded by max over patterns of σ̄ (seed Fig. 7).
//!   Since diag(±1) is unitary, every pattern gives c·σ̄(G_rigid); all are computed
//!   anyway, so the bound is the seed's definition, not this identity.

use super::additive::{response, sup_over, sweep_samples};
use super::small::{sigma_max_gram, sub};
use super::{SignalScaling, UncertaintyError};
use crate::linalg::{c64, CMat};
use crate::model::{ParametricPlant, StateSpace};
use faer::Mat;
use serde::Serialize;

/// Rigid-body error bounds on one grid, in `scaling`'s signals.
#[derive(Debug, Clone, Serialize)]
pub struct RigidBounds {
    pub omega_rad_s: Vec<f64>,
    pub scaling: SignalScaling,
    /// the residualized states
    pub rigid_states: Vec<String>,
    /// G_rigid (scaled as requested)
    #[serde(skip)]
    pub rigid: StateSpace,
    /// σ̄(G_rigid(jω))
    pub sigma_rigid_plant: Vec<f64>,
    /// σ̄(Δ_rigid) = σ̄(Ḡ − G_rigid)
    pub sigma_rigid_error: Vec<f64>,
    /// sup over the given samples of σ̄(G^i − G_rigid)
    pub sigma_param_plus_rigid: Vec<f64>,
    /// number of samples in that sup
    pub samples: usize,
    /// c of Δ_cs
    pub control_power_uncertainty: f64,
    /// max over sign patterns of σ̄(G_rigid·diag(±c))
    pub sigma_control_power: Vec<f64>,
    /// number of sign patterns evaluated (2^m)
    pub sign_patterns: usize,
}

/// Δ_rigid, Δ*_{a+rigid} (over the parameter samples `deltas`, e.g. the total samples of
/// [`super::additive_bounds`]) and Δ_cs on `omega_rad_s`.
pub fn rigid_bounds(
    plant: &ParametricPlant,
    rigid_states: &[String],
    scaling: &SignalScaling,
    omega_rad_s: &[f64],
    deltas: &[Vec<f64>],
    control_power_uncertainty: f64,
) -> Result<RigidBounds, UncertaintyError> {
    if deltas.is_empty() {
        return Err(UncertaintyError::ZeroSamples);
    }
    if omega_rad_s.is_empty() {
        return Err(UncertaintyError::EmptyGrid);
    }
    let names: Vec<&str> = rigid_states.iter().map(|s| s.as_str()).collect();
    let nominal = scaling.apply(plant.nominal())?;
    // residualize the scaled model: scaling acts on B, C, D only, so it commutes
    let rigid = nominal.residualize(&names)?;
    let g_nom = response(&nominal, omega_rad_s)?;
    let g_rig = response(&rigid, omega_rad_s)?;
    let sigma_rigid_plant = g_rig.iter().map(sigma_max_gram).collect();
    let sigma_rigid_error = g_nom
        .iter()
        .zip(&g_rig)
        .map(|(a, b)| sigma_max_gram(&sub(a, b)))
        .collect();
    let sweeps = sweep_samples(plant, scaling, deltas, omega_rad_s, &[&g_rig], &|_| {})?;
    let rows: Vec<&[f64]> = sweeps.iter().map(|s| s.sigma[0].as_slice()).collect();
    let (sigma_param_plus_rigid, _) = sup_over(&rows, omega_rad_s.len());

    let m = rigid.n_inputs();
    let c = control_power_uncertainty;
    let patterns = 1usize << m;
    let sigma_control_power = g_rig
        .iter()
        .map(|g| {
            (0..patterns)
                .map(|bits| {
                    let s: Vec<f64> = (0..m)
                        .map(|j| if bits >> j & 1 == 1 { -c } else { c })
                        .collect();
                    let d: CMat =
                        Mat::from_fn(g.nrows(), m, |i, j| g[(i, j)] * c64::new(s[j], 0.0));
                    sigma_max_gram(&d)
                })
                .fold(0.0, f64::max)
        })
        .collect();
    Ok(RigidBounds {
        omega_rad_s: omega_rad_s.to_vec(),
        scaling: scaling.clone(),
        rigid_states: rigid_states.to_vec(),
        rigid,
        sigma_rigid_plant,
        sigma_rigid_error,
        sigma_param_plus_rigid,
        samples: deltas.len(),
        control_power_uncertainty,
        sigma_control_power,
        sign_patterns: patterns,
    })
}
