//! The frequencies a certificate's μ bounds are computed on: a log grid at least ten times
//! denser than the design grid (and ω = 0 where K(0) is finite), every local peak of the
//! upper bound within [`LOCAL_PEAK_SHARE`] of the highest refined between grid points, and
//! single frequencies added where another check points (where the exact plant's
//! destabilizing pole crosses the axis).

use crate::model::log_grid;
use crate::mu::{
    refine_peak, refine_peaks, MuSettings, PeakInfo, SweepResult, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS,
};
use crate::synthesis::certify::certificate::CertifySettings;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::q::{mu_sweep, q_at};
use crate::synthesis::SynthesisError;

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
        &model.blocks,
        &mu,
        LOCAL_PEAK_SHARE,
        MAX_LOCAL_PEAKS,
    )?;
    Ok(sweep)
}

/// Adds ω to the sweep (all bounds) and refines the peak around it; the sweep's peak
/// becomes this one where it is higher.
pub fn add_frequency(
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
    refine_peak(sweep, q_at(model, structure, x), &model.blocks, &mu)?;
    if sweep.peak.bounds.upper <= before.bounds.upper {
        sweep.peak = before;
    }
    Ok(())
}
