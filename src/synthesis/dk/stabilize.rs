//! Stabilization: find coordinates x within their bounds for which the nominal closed
//! loop is stable with a margin,
//!
//!   α(x) = max_k Re λ_k(A_cl(x)) < −margin,
//!
//! by minimizing the spectral abscissa α with the nonsmooth BFGS method
//! ([`crate::synthesis::optim::bfgs`], as HIFOO does), from the initial values and then from seeded
//! random starts, stopping at the first point below −margin. α is nonsmooth where
//! eigenvalues coalesce and undefined (+∞ here) where the loop is ill posed.

use crate::model::StateSpace;
use crate::synthesis::controller::box_map::{minimize_in_box, BoxMap};
use crate::synthesis::controller::elements::Coordinate;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::optim::bfgs::{BfgsStatus, NonsmoothBfgsSettings};
use crate::synthesis::plant::poles::{abscissa, closed_loop_matrix, ActiveEigenvalue};
use crate::synthesis::SynthesisError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// The BFGS target sits this far below −aim, relative to max(aim, [`AIM_FLOOR_RAD_S`]),
/// so that reaching it means α < −aim strictly and not merely to rounding.
const TARGET_BELOW_AIM: f64 = 1e-9;
/// The scale of [`TARGET_BELOW_AIM`] for an aim near 0 (rad/s).
const AIM_FLOOR_RAD_S: f64 = 1e-3;

/// Settings of [`stabilize`]; checked by [`StabilizeSettings::validate`].
#[derive(Debug, Clone)]
pub struct StabilizeSettings {
    /// stop once α < −margin (rad/s; default 0.01)
    pub margin_rad_s: f64,
    /// random starts after the initial values (default 20)
    pub random_starts: usize,
    /// seed of the random starts (default 0)
    pub seed: u64,
    /// standard deviation of a random start around the initial value, in coordinates, for
    /// a coordinate without two finite bounds (default 1; a coordinate with both bounds is
    /// drawn uniformly between them)
    pub spread: f64,
    /// aim for α < −aim (rad/s, at least the margin; default `None`: the margin): the
    /// starts go on until one reaches it, and the best stands; the loop is called stable
    /// when the best is below −margin
    pub aim_rad_s: Option<f64>,
    /// the optimizer's settings (`target` is set from the aim)
    pub bfgs: NonsmoothBfgsSettings,
}

impl Default for StabilizeSettings {
    fn default() -> Self {
        Self {
            margin_rad_s: 0.01,
            random_starts: 20,
            seed: 0,
            spread: 1.0,
            aim_rad_s: None,
            bfgs: NonsmoothBfgsSettings {
                max_iterations: 200,
                ..NonsmoothBfgsSettings::default()
            },
        }
    }
}

impl StabilizeSettings {
    /// Checks every field (the optimizer's too); the error names the first invalid one.
    pub fn validate(&self) -> Result<(), SynthesisError> {
        let bad = |name, value: f64, valid| Err(SynthesisError::bad_setting(name, value, valid));
        for (name, value) in [
            ("stabilize.margin_rad_s", self.margin_rad_s),
            ("stabilize.spread", self.spread),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(name, value, "a finite number ≥ 0");
            }
        }
        if let Some(aim) = self.aim_rad_s {
            if !aim.is_finite() {
                return bad("stabilize.aim_rad_s", aim, "a finite number (rad/s)");
            }
        }
        Ok(self.bfgs.validate()?)
    }
}

/// The outcome of one start.
#[derive(Debug, Clone, Serialize)]
pub struct StartOutcome {
    /// 0 for the initial values, k for the k-th random start
    pub start: usize,
    pub initial_abscissa: f64,
    pub abscissa: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub status: BfgsStatus,
}

/// The result of [`stabilize`]: the best point found, stable or not.
#[derive(Debug, Clone, Serialize)]
pub struct Stabilization {
    pub x: Vec<f64>,
    /// α at x (rad/s)
    pub abscissa: f64,
    /// α < −margin
    pub stable: bool,
    pub margin_rad_s: f64,
    /// which start produced x
    pub start: usize,
    pub starts: Vec<StartOutcome>,
    /// the eigenvalues at the abscissa at x
    pub active: Vec<ActiveEigenvalue>,
}

/// α and its gradient at x, restricted to the free coordinates of `map`; +∞ where the loop
/// is ill posed.
pub fn abscissa_at(
    plant: &StateSpace,
    structure: &TunableStructure,
    x: &[f64],
    free: &[usize],
) -> Result<(f64, Vec<f64>, Vec<ActiveEigenvalue>), SynthesisError> {
    let k = structure.feedback_realization(x)?;
    let cl = match closed_loop_matrix(plant, &k) {
        Ok(cl) => cl,
        Err(SynthesisError::IllPosedLoop) => {
            return Ok((f64::INFINITY, vec![0.0; free.len()], Vec::new()))
        }
        Err(e) => return Err(e),
    };
    let all = structure.realization_derivatives(x)?;
    let d: Vec<_> = free
        .iter()
        .map(|&i| structure.feedback_of(&all[i]))
        .collect();
    let a = abscissa(&cl, &d)?;
    Ok((a.value, a.gradient, a.active))
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller
    let u1: f64 = rng.gen::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn random_start(coords: &[&Coordinate], x0: &[f64], spread: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    coords
        .iter()
        .zip(x0)
        .map(|(c, &v)| {
            if c.fixed {
                v
            } else if c.lower.is_finite() && c.upper.is_finite() {
                c.lower + (c.upper - c.lower) * rng.gen::<f64>()
            } else {
                (v + spread * gaussian(rng)).clamp(c.lower, c.upper)
            }
        })
        .collect()
}

/// Minimizes the nominal closed-loop spectral abscissa of `plant` (scaled signals, as
/// the structure) from `x0`, then from seeded random starts, until α < −margin.
pub fn stabilize(
    plant: &StateSpace,
    structure: &TunableStructure,
    x0: &[f64],
    settings: &StabilizeSettings,
) -> Result<Stabilization, SynthesisError> {
    settings.validate()?;
    let coords = structure.coordinates();
    if x0.len() != coords.len() {
        return Err(SynthesisError::CoordinateLength {
            given: x0.len(),
            expected: coords.len(),
        });
    }
    let target = -settings.margin_rad_s;
    let aim = -settings
        .aim_rad_s
        .unwrap_or(settings.margin_rad_s)
        .max(settings.margin_rad_s);
    let bfgs = NonsmoothBfgsSettings {
        target: Some(aim - TARGET_BELOW_AIM * aim.abs().max(AIM_FLOOR_RAD_S)),
        ..settings.bfgs.clone()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut starts = Vec::new();
    let mut best: Option<(f64, Vec<f64>, usize)> = None;
    for start in 0..=settings.random_starts {
        let xs = if start == 0 {
            x0.to_vec()
        } else {
            random_start(&coords, x0, settings.spread, &mut rng)
        };
        let map = BoxMap::new(&coords, &xs);
        let free: Vec<usize> = map.free_coordinates().collect();
        let (a0, _, _) = abscissa_at(plant, structure, &xs, &free)?;
        let (x, value, outcome) = if !a0.is_finite() {
            // an ill-posed start: nothing to descend from
            (xs.clone(), a0, None)
        } else if a0 <= bfgs.target.unwrap_or(f64::NEG_INFINITY) || map.is_empty() {
            (xs.clone(), a0, None)
        } else {
            let (x, r) = minimize_in_box(&map, &xs, &bfgs, |x| {
                let (v, g, _) = abscissa_at(plant, structure, x, &free)?;
                let mut full = vec![0.0; coords.len()];
                for (k, &i) in free.iter().enumerate() {
                    full[i] = g[k];
                }
                Ok((v, full))
            })?;
            (x, r.value, Some(r))
        };
        starts.push(StartOutcome {
            start,
            initial_abscissa: a0,
            abscissa: value,
            iterations: outcome.as_ref().map(|r| r.iterations).unwrap_or(0),
            evaluations: outcome.as_ref().map(|r| r.evaluations).unwrap_or(1),
            status: outcome.as_ref().map(|r| r.status).unwrap_or(if a0 < aim {
                BfgsStatus::TargetReached
            } else {
                BfgsStatus::Stationary
            }),
        });
        if best.as_ref().is_none_or(|b| value < b.0) {
            best = Some((value, x, start));
        }
        if value < aim {
            break;
        }
    }
    let (value, x, start) = best.expect("at least the initial start runs");
    let free: Vec<usize> = (0..coords.len()).collect();
    let (_, _, active) = abscissa_at(plant, structure, &x, &free)?;
    Ok(Stabilization {
        x,
        abscissa: value,
        stable: value < target,
        margin_rad_s: settings.margin_rad_s,
        start,
        starts,
        active,
    })
}
