//! D–K iteration on the mixed-μ upper bound (Fan, Tits & Doyle): μ(Q) ≤ β when there are
//! D in the commutant of Δ = diag(δ̃_i I_{k_i}) and G = Gᴴ on the repeated real blocks with
//!
//!   Qᴴ DᴴD Q + j(G Q − Qᴴ G) − β² DᴴD ⪯ 0,
//!
//! so that for FIXED scalings the bound at one frequency is β² = h(Q) with
//!
//!   h(Q) = λ_max(Nᴴ N + j(G̃ N − Nᴴ G̃)),   N = D Q D⁻¹,  G̃ = D⁻ᴴ G D⁻¹
//!
//! ([`HeldScaling`]). Q(jω, x) = N_cl(jω, x)·R is the closed loop of the design model with
//! the tunable controller, its columns scaled by the parameter ranges (see
//! [`crate::synthesis::plant::q`]). On a design grid ([`round`]), from a nominally
//! stabilizing x ([`stabilize`]):
//!
//! - D step ([`mod@d_step`]): the D–G scalings at every design frequency, by `mu::sweep`,
//!   warm-started from the previous D step.
//! - K step ([`mod@k_step`]): minimize φ(x) = max_k μ̄_k(x)² over the tuning coordinates, μ̄_k
//!   the D–G bound of Q(jω_k, x) with its scalings optimized AT x ([`objective`]), by the
//!   minimax SQP over the frequencies near the peak, with the gradient of the LMI's dual
//!   matrix ([`gradient`]). Where that step is stationary, a step with the D step's
//!   scalings HELD, φ_held = max_k h_k by the nonsmooth BFGS, is tried before the
//!   iteration stops. Points where the nominal closed loop is not stable with the margin
//!   are outside the domain (φ = +∞), so every K step keeps the nominal loop stable.
//! - Dense check ([`dense`]): the peak of the D step's bound is the iteration's figure,
//!   and the loop stops when it no longer drops. Real-μ peaks are sharp, so the bound is
//!   then checked on a denser grid; where that finds a higher peak between design points,
//!   the design grid grows there and the iteration goes on.
//!
//! [`HeldScaling`]: crate::mu::scaling::HeldScaling

pub mod d_step;
pub mod dense;
pub mod gradient;
pub mod k_step;
pub mod objective;
pub mod round;
pub mod settings;
pub mod stabilize;

pub use k_step::KStepStatus;
pub use settings::DkSettings;

use std::time::Instant;

use crate::model::log_grid;
use crate::mu::SweepResult;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::d_step::d_step;
use crate::synthesis::dk::dense::{dense_peak_above, grow_around};
use crate::synthesis::dk::k_step::{k_step, HeldScope, KStep};
use crate::synthesis::dk::round::Round;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::SynthesisError;
use serde::Serialize;

/// One D–K iteration, as logged.
#[derive(Debug, Clone, Serialize)]
pub struct DkIteration {
    /// 0 for the start (a D step only), then 1, 2, …
    pub k: usize,
    /// peak over the design grid of the D step's mixed-μ upper bound
    pub mu_peak: f64,
    pub omega_peak: f64,
    /// ‖x_k − x_{k−1}‖ of the K step before this D step
    pub step: f64,
    /// design-grid frequencies
    pub grid_points: usize,
    /// BFGS iterations of the K step before this D step
    pub k_step_iterations: usize,
    /// which K step ran before this D step and how it ended (None for the start)
    pub k_step_status: Option<KStepStatus>,
    /// seconds since the iteration started
    pub time_s: f64,
}

/// How the D–K iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DkStatus {
    /// the peak stopped dropping and the dense check found no higher peak off the grid
    Converged,
    /// the iteration limit was reached
    MaxIterations,
    /// the first K step did not improve on the start
    NoImprovement,
}

/// The result: the best coordinates found and the log.
#[derive(Debug, Clone)]
pub struct DkResult {
    pub x: Vec<f64>,
    /// the best design-grid peak (at `x`)
    pub mu_peak: f64,
    pub iterations: Vec<DkIteration>,
    pub status: DkStatus,
}

/// The lowest peak so far on the current grid, with its x and D step.
struct Best {
    mu_peak: f64,
    x: Vec<f64>,
    sweep: SweepResult,
}

/// What a run keeps across grid rounds: the log, the best D step, how it ended.
struct Run<F> {
    start: Instant,
    log: Vec<DkIteration>,
    best: Option<Best>,
    status: DkStatus,
    on_iteration: F,
}

/// The D–K iteration from `x0` (a nominally stabilizing point), calling `on_iteration`
/// after each D step.
pub fn dk_iteration(
    model: &DesignModel,
    structure: &TunableStructure,
    x0: &[f64],
    settings: &DkSettings,
    on_iteration: impl FnMut(&DkIteration),
) -> Result<DkResult, SynthesisError> {
    settings.validate()?;
    let mut grid = design_grid(settings, structure, settings.grid_points);
    let dense_points = settings.grid_points * settings.dense_factor;
    let dense = design_grid(settings, structure, dense_points);
    let mut run = Run::new(on_iteration);
    let mut x = x0.to_vec();
    for growth in 0..=settings.grid_growth_rounds {
        let round = Round::new(model, structure, settings, &grid)?;
        x = iterate_on_grid(&round, x, growth == 0, &mut run)?;
        if growth == settings.grid_growth_rounds {
            break;
        }
        // the dense check: a peak between design points grows the grid there
        let b = run.best.as_ref().expect("at least one D step");
        let threshold = b.mu_peak * (1.0 + settings.growth_threshold);
        let mu = &settings.mu;
        let Some(j) = dense_peak_above(model, structure, &x, &b.sweep, &dense, threshold, mu)?
        else {
            break;
        };
        grow_around(&mut grid, &dense, j);
        // the best point so far is judged again on the grown grid
        run.best = None;
    }
    Ok(run.result())
}

/// D steps and K steps on one grid from x until the peak stops dropping (or the
/// iteration limit); returns the best x so far.
fn iterate_on_grid(
    round: &Round,
    mut x: Vec<f64>,
    first_round: bool,
    run: &mut Run<impl FnMut(&DkIteration)>,
) -> Result<Vec<f64>, SynthesisError> {
    let settings = round.settings;
    let (mut warm, mut last, mut scope) = (None, None::<KStep>, HeldScope::default());
    let mut round_best = f64::INFINITY;
    for it in 0..=settings.max_iterations {
        crate::interrupt::checkpoint().map_err(crate::mu::MuError::from)?;
        let held = last.as_ref().map(|k| k.held.as_slice());
        let mut d = d_step(round, &x, warm.as_ref(), held)?;
        let mut peak = d.peak.bounds.upper;
        run.record(&x, &d, round.grid.len(), last.as_ref());
        let improved = peak < round_best * (1.0 - settings.improvement_tolerance);
        if !improved {
            // a held step on the near-peak frequencies only raised the peak elsewhere:
            // back to where it started, and the step again on every frequency
            let Some((xp, dp)) = scope.undo() else {
                if first_round && it == 1 {
                    run.status = DkStatus::NoImprovement;
                }
                break;
            };
            (x, d, peak) = (xp, dp, round_best);
        }
        round_best = peak;
        if it == settings.max_iterations {
            run.status = DkStatus::MaxIterations;
            break;
        }
        let (xn, step) = k_step(round, &x, &d, peak, &mut scope)?;
        (x, last, warm) = (xn, Some(step), Some(d));
    }
    Ok(run.best.as_ref().expect("at least one D step").x.clone())
}

impl<F: FnMut(&DkIteration)> Run<F> {
    fn new(on_iteration: F) -> Self {
        Self {
            start: Instant::now(),
            log: Vec::new(),
            best: None,
            status: DkStatus::Converged,
            on_iteration,
        }
    }

    /// Logs the D step `d` at x after the K step `last`, and keeps it if its peak is the
    /// lowest on this grid.
    fn record(&mut self, x: &[f64], d: &SweepResult, grid_points: usize, last: Option<&KStep>) {
        let entry = DkIteration {
            k: self.log.len(),
            mu_peak: d.peak.bounds.upper,
            omega_peak: d.peak.omega_rad_s,
            step: last.map_or(0.0, |k| k.step),
            grid_points,
            k_step_iterations: last.map_or(0, |k| k.iterations),
            k_step_status: last.map(|k| k.status),
            time_s: self.start.elapsed().as_secs_f64(),
        };
        (self.on_iteration)(&entry);
        self.log.push(entry);
        let peak = d.peak.bounds.upper;
        if self.best.as_ref().is_none_or(|b| peak < b.mu_peak) {
            self.best = Some(Best {
                mu_peak: peak,
                x: x.to_vec(),
                sweep: d.clone(),
            });
        }
    }

    fn result(self) -> DkResult {
        let best = self.best.expect("at least one D step");
        DkResult {
            x: best.x,
            mu_peak: best.mu_peak,
            iterations: self.log,
            status: self.status,
        }
    }
}

/// `points` log-spaced frequencies over the settings' range, with ω = 0 first where the
/// settings ask for it and K(0) is finite.
pub fn design_grid(settings: &DkSettings, structure: &TunableStructure, points: usize) -> Vec<f64> {
    let mut grid = log_grid(settings.omega_min_rad_s, settings.omega_max_rad_s, points);
    if settings.include_dc && !structure.has_integrator() {
        grid.insert(0, 0.0);
    }
    grid
}
