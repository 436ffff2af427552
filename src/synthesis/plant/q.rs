//! Q(jω, x) = N(jω, x)·R: the closed loop of a design model with the tunable controller
//! at x, its columns scaled by the parameter ranges (R = diag(range_i I_{k_i}), so that
//! μ(Q) < 1 is robust stability over the whole box), and its μ bounds on a grid.

use crate::linalg::CMat;
use crate::mu::{sweep, BlockStructure, MuSettings, SweepResult};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::{GeneralizedPlant, SynthesisError};
use faer::Mat;

/// Q(jω, x) = N·R of `model` closed by `x` (zero where it cannot be evaluated: on a pole).
pub fn q_at<'a>(
    model: &'a DesignModel,
    structure: &'a TunableStructure,
    x: &'a [f64],
) -> impl Fn(f64) -> CMat + Sync + 'a {
    let columns = model.column_ranges();
    let (nr, nc) = model.blocks.q_shape();
    move |w| {
        model
            .plant_on(structure, &[w])
            .and_then(|gp| gp.closed_loop(structure, x))
            .map(|n| scale_columns(&n[0], &columns))
            .unwrap_or_else(|_| CMat::zeros(nr, nc))
    }
}

/// Q = N·diag(columns): the closed loop with its columns scaled by the parameter ranges.
pub fn scale_columns(n: &CMat, columns: &[f64]) -> CMat {
    Mat::from_fn(n.nrows(), n.ncols(), |a, b| n[(a, b)] * columns[b])
}

pub fn q_on_grid(
    plant: &GeneralizedPlant,
    structure: &TunableStructure,
    x: &[f64],
    columns: &[f64],
) -> Result<Vec<CMat>, SynthesisError> {
    let n = plant.closed_loop(structure, x)?;
    Ok(n.iter().map(|q| scale_columns(q, columns)).collect())
}

/// μ upper bounds of the model's Q(jω, x) on a grid (D–G bound; lower bound per `mu`).
pub fn mu_sweep(
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    grid: &[f64],
    mu: &MuSettings,
    warm: Option<&SweepResult>,
) -> Result<SweepResult, SynthesisError> {
    let plant = model.plant_on(structure, grid)?;
    let q = q_on_grid(&plant, structure, x, &model.column_ranges())?;
    sweep_q(grid, &q, &model.blocks, mu, warm)
}

/// Warm-start chains of a μ sweep: enough for two cores, and fixed, so that the result
/// does not depend on the number of threads.
pub const SWEEP_CHAINS: usize = 4;

/// μ bounds of given Q on a grid, in [`SWEEP_CHAINS`] warm-start chains.
pub fn sweep_q(
    grid: &[f64],
    q: &[CMat],
    s: &BlockStructure,
    mu: &MuSettings,
    warm: Option<&SweepResult>,
) -> Result<SweepResult, SynthesisError> {
    let settings = MuSettings {
        sweep_chunk: grid.len().div_ceil(SWEEP_CHAINS),
        ..*mu
    };
    Ok(sweep(grid, q, s, &settings, warm)?)
}
