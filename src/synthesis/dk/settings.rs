//! The settings of the D–K iteration ([`super::dk_iteration`]): the design grid and its
//! growth, the stopping rule, and how the D step and the two K steps run.

use crate::mu::MuSettings;
use crate::synthesis::optim::bfgs::NonsmoothBfgsSettings;
use crate::synthesis::optim::minimax::MinimaxSettings;
use crate::synthesis::SynthesisError;

/// Settings of [`super::dk_iteration`]; every field has a default, checked by
/// [`DkSettings::validate`].
#[derive(Debug, Clone)]
pub struct DkSettings {
    /// design grid: this many log-spaced frequencies over [omega_min, omega_max]
    /// (default 40 over 0.01–1000 rad/s)
    pub grid_points: usize,
    pub omega_min_rad_s: f64,
    pub omega_max_rad_s: f64,
    /// put ω = 0 on the design grid where K(0) is finite (no integrator; default true):
    /// a real root crossing the origin is a real-μ peak at DC that no ω > 0 sees, since
    /// real μ of a nearly real Q can drop to 0 off the axis
    pub include_dc: bool,
    /// D–K iterations at most per grid (default 10)
    pub max_iterations: usize,
    /// stop when the peak drops by less than this, relative (default 1e-3)
    pub improvement_tolerance: f64,
    /// the K step keeps the nominal abscissa below −this (rad/s; default 1e-3)
    pub nominal_margin_rad_s: f64,
    /// the held K step gives each frequency the smallest multiple t·G (t ∈ [0, 1]) of its
    /// D step's G whose bound at the step's start stays below max(its D-step bound,
    /// (this·peak)²) (default 0.7): a small real μ proved only through a large G gives a
    /// held bound that rises steeply as soon as K moves, and would wall the step in far
    /// from the peak; the smaller G proves a bound there that is less steep
    pub quiet_level: f64,
    /// the held K step works on the design frequencies whose D-step bound is at least this
    /// fraction of the peak (default 0.5); when a step on them raises the peak elsewhere,
    /// it is undone and taken on every frequency for the rest of the grid round. The next
    /// D step sees every frequency again.
    pub active_fraction: f64,
    /// the held K step's optimizer (default: 60 iterations)
    pub k_step: NonsmoothBfgsSettings,
    /// the D step's bound settings (default: D–G bound only, no lower bound)
    pub mu: MuSettings,
    /// times the grid may grow where the dense check finds a higher peak (default 3)
    pub grid_growth_rounds: usize,
    /// the dense check's grid is this many times denser (default 10)
    pub dense_factor: usize,
    /// a dense peak higher than the grid's by this (relative) grows the grid (default 0.01)
    pub growth_threshold: f64,
    /// the K step minimizes the bound with its scalings optimized at every point
    /// ([`super::objective::BoundObjective`], by the minimax SQP; default true), and falls
    /// back to the held scalings where that step is stationary; false: held scalings only
    pub reoptimize: bool,
    /// the K step with re-optimized scalings
    pub minimax: MinimaxSettings,
}

impl Default for DkSettings {
    fn default() -> Self {
        Self {
            grid_points: 40,
            omega_min_rad_s: 0.01,
            omega_max_rad_s: 1000.0,
            include_dc: true,
            max_iterations: 10,
            improvement_tolerance: 1e-3,
            nominal_margin_rad_s: 1e-3,
            active_fraction: 0.5,
            quiet_level: 0.7,
            k_step: NonsmoothBfgsSettings {
                max_iterations: 60,
                ..NonsmoothBfgsSettings::default()
            },
            mu: MuSettings {
                skip_lower: true,
                skip_complex: true,
                ..MuSettings::default()
            },
            grid_growth_rounds: 3,
            dense_factor: 10,
            growth_threshold: 0.01,
            reoptimize: true,
            minimax: Default::default(),
        }
    }
}

impl DkSettings {
    /// Checks every field (the optimizers' and the bound's settings too); the error names
    /// the first invalid one.
    pub fn validate(&self) -> Result<(), SynthesisError> {
        let bad = |name, value: f64, valid| Err(SynthesisError::bad_setting(name, value, valid));
        for (name, value) in [
            ("dk.grid_points", self.grid_points),
            ("dk.dense_factor", self.dense_factor),
        ] {
            if value == 0 {
                return bad(name, 0.0, "an integer ≥ 1");
            }
        }
        if !(self.omega_min_rad_s.is_finite() && self.omega_min_rad_s > 0.0) {
            return bad(
                "dk.omega_min_rad_s",
                self.omega_min_rad_s,
                "a finite frequency > 0 (rad/s)",
            );
        }
        if !(self.omega_max_rad_s.is_finite() && self.omega_max_rad_s > self.omega_min_rad_s) {
            return bad(
                "dk.omega_max_rad_s",
                self.omega_max_rad_s,
                "a finite frequency above omega_min_rad_s (rad/s)",
            );
        }
        if !(self.improvement_tolerance >= 0.0 && self.improvement_tolerance < 1.0) {
            return bad(
                "dk.improvement_tolerance",
                self.improvement_tolerance,
                "0 ≤ tolerance < 1",
            );
        }
        for (name, value) in [
            ("dk.nominal_margin_rad_s", self.nominal_margin_rad_s),
            ("dk.quiet_level", self.quiet_level),
            ("dk.growth_threshold", self.growth_threshold),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(name, value, "a finite number ≥ 0");
            }
        }
        if !(0.0..=1.0).contains(&self.active_fraction) {
            return bad(
                "dk.active_fraction",
                self.active_fraction,
                "0 ≤ fraction ≤ 1",
            );
        }
        self.k_step.validate()?;
        self.mu.validate()?;
        self.minimax.validate()
    }
}
