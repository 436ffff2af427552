//! The K step: new tuning coordinates x for the D step's scalings.
//!
//! First (with `reoptimize`) the minimax SQP on φ(x) = max_k μ̄_k(x)² with the scalings
//! optimized at every point ([`BoundObjective`]) over the frequencies within
//! `minimax.active_tolerance` of the peak. Where that step is stationary, the nonsmooth
//! BFGS on φ_held(x) = max_k h(Q(jω_k, x); D_k, t_k·G̃_k) with the D step's scalings held
//! ([`HeldObjective`]; t_k from `quiet_scaling`), on the frequencies of the
//! [`HeldScope`]: the envelope gradients of the re-optimized bound are not the whole
//! story, and the held step may still find a way down.

use crate::mu::scaling::HeldScaling;
use crate::mu::{BlockStructure, MuBounds, SweepResult};
use crate::synthesis::controller::box_map::{minimize_in_box, BoxMap};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::objective::{BoundObjective, HeldObjective};
use crate::synthesis::dk::round::Round;
use crate::synthesis::optim::bfgs::BfgsStatus;
use crate::synthesis::optim::minimax::{minimize_max, MinimaxStatus, Piece};
use crate::synthesis::plant::q::scale_columns;
use crate::synthesis::{GeneralizedPlant, SynthesisError};
use serde::Serialize;

/// A re-optimized step shorter than this (in the tuning coordinates, which are of order
/// 1: gains, log frequencies) counts as no step: the minimax SQP found no way down, and
/// the held step is tried from the same x.
const STATIONARY_STEP: f64 = 1e-8;
/// Bisection steps of [`quiet_scaling`]'s factor t: it ends within 2⁻¹² ≈ 2.4e-4 of the
/// smallest admissible factor, a change of G̃ too small to matter to the held step.
const QUIET_BISECTION_STEPS: usize = 12;

/// The K step that ran, and how it ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KStepStatus {
    /// the minimax step on the bound with its scalings optimized at every point
    Reoptimized(MinimaxStatus),
    /// BFGS with the D step's scalings held
    Held(BfgsStatus),
}

/// What a K step hands the next D step besides the new x.
pub struct KStep {
    /// ‖x_new − x‖
    pub step: f64,
    /// accepted steps of the step's optimizer (minimax SQP or BFGS)
    pub iterations: usize,
    pub status: KStepStatus,
    /// at each frequency the step worked on, the scalings it held or last found, with the
    /// bounds they came from
    pub held: Vec<(MuBounds, HeldScaling)>,
}

/// Which design frequencies the held step works on within a grid round: at first those
/// whose D-step bound is at least `active_fraction` of the peak; once a step on those
/// only raised the peak elsewhere, the iteration returns to where that step started
/// ([`Self::undo`]) and, like a step after a stationary re-optimized one, works on every
/// frequency for the rest of the round.
#[derive(Default)]
pub struct HeldScope {
    /// every frequency, for the rest of the grid round
    everywhere: bool,
    /// x and its D step where the last held step started, while that step worked on the
    /// near-peak frequencies only
    undo: Option<(Vec<f64>, SweepResult)>,
}

impl HeldScope {
    /// After a D step that did not improve on the round's best: the point to return to,
    /// if the K step before it was a held step on the near-peak frequencies only; the held
    /// step then works on every frequency.
    pub fn undo(&mut self) -> Option<(Vec<f64>, SweepResult)> {
        let undo = self.undo.take()?;
        self.everywhere = true;
        Some(undo)
    }

    /// The design frequencies whose bound in `d` is at least the scope's fraction of the
    /// peak.
    fn active(&self, d: &SweepResult, peak: f64, active_fraction: f64) -> Vec<usize> {
        let fraction = if self.everywhere {
            0.0
        } else {
            active_fraction
        };
        (0..d.bounds.len())
            .filter(|&k| d.bounds[k].upper >= fraction * peak)
            .collect()
    }
}

/// The K step from x, whose D step is `d` with peak `peak`: the new x and what the next
/// D step needs.
pub fn k_step(
    round: &Round,
    x: &[f64],
    d: &SweepResult,
    peak: f64,
    scope: &mut HeldScope,
) -> Result<(Vec<f64>, KStep), SynthesisError> {
    if round.settings.reoptimize {
        scope.undo = None;
        let (xn, step) = reoptimized_step(round, x, d)?;
        if step.step > STATIONARY_STEP {
            return Ok((xn, step));
        }
        scope.everywhere = true;
    }
    held_step(round, x, d, peak, scope)
}

/// The minimax SQP on the bound with its scalings optimized at every point, starting
/// from the D step's.
fn reoptimized_step(
    round: &Round,
    x: &[f64],
    d: &SweepResult,
) -> Result<(Vec<f64>, KStep), SynthesisError> {
    let settings = round.settings;
    let objective = BoundObjective::on(round, d);
    let map = BoxMap::new(&round.structure.coordinates(), x);
    let r = minimize_max(
        |z, tol| {
            let (xz, slopes) = map.to_x(z);
            Ok(objective.pieces(&xz, tol)?.map(|ps| {
                ps.into_iter()
                    .map(|p| Piece {
                        gradient: map.chain(&p.gradient, &slopes),
                        ..p
                    })
                    .collect()
            }))
        },
        &map.to_z(x),
        &settings.minimax,
    )?;
    let xn = map.to_x(&r.z).0;
    let step = KStep {
        step: distance(&xn, x),
        iterations: r.iterations,
        status: KStepStatus::Reoptimized(r.status),
        held: objective.cache.into_inner().expect("the cache lock"),
    };
    Ok((xn, step))
}

/// The nonsmooth BFGS with the D step's scalings held (G shrunk by [`quiet_scaling`]) on
/// the scope's frequencies.
fn held_step(
    round: &Round,
    x: &[f64],
    d: &SweepResult,
    peak: f64,
    scope: &mut HeldScope,
) -> Result<(Vec<f64>, KStep), SynthesisError> {
    let settings = round.settings;
    let active = scope.active(d, peak, settings.active_fraction);
    scope.undo = (active.len() < round.grid.len()).then(|| (x.to_vec(), d.clone()));
    let kplant = round.plant.select(&active);
    let held: Vec<HeldScaling> = active
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            quiet_scaling(
                &kplant,
                i,
                round.structure,
                x,
                &round.columns,
                &d.bounds[k],
                &round.model.blocks,
                (settings.quiet_level * peak).powi(2),
            )
        })
        .collect::<Result<_, _>>()?;
    let objective = HeldObjective {
        model: round.model,
        structure: round.structure,
        plant: &kplant,
        held: &held,
        columns: round.columns.clone(),
        nominal_margin_rad_s: settings.nominal_margin_rad_s,
    };
    let map = BoxMap::new(&round.structure.coordinates(), x);
    let (xn, r) = minimize_in_box(&map, x, &settings.k_step, |x| {
        objective.evaluate(x).map(|(v, g, _)| (v, g))
    })?;
    let step = KStep {
        step: distance(&xn, x),
        iterations: r.iterations,
        status: KStepStatus::Held(r.status),
        held: active
            .iter()
            .map(|&k| d.bounds[k].clone())
            .zip(held)
            .collect(),
    };
    Ok((xn, step))
}

/// The held scaling of one frequency with G shrunk as far as the bound allows: the
/// smallest t ∈ [0, 1] ([`QUIET_BISECTION_STEPS`] of bisection) with
/// h(Q(x); D, t·G) ≤ max(h(Q(x); D, G), level). Where real μ is small only through a
/// large G, the held bound with that G rises steeply as soon as K moves; a smaller G
/// gives a valid bound there that is less steep. Near the peak t = 1.
#[allow(clippy::too_many_arguments, non_snake_case)]
fn quiet_scaling(
    plant: &GeneralizedPlant,
    k: usize,
    structure: &TunableStructure,
    x: &[f64],
    columns: &[f64],
    b: &MuBounds,
    s: &BlockStructure,
    level: f64,
) -> Result<HeldScaling, SynthesisError> {
    let full = HeldScaling::of(b, s);
    if b.g.is_none() {
        return Ok(full);
    }
    let K = structure.response(x, plant.omega_rad_s[k])?;
    let n = match plant.point(k, &K) {
        Ok(pt) => pt.N,
        Err(_) => return Ok(full),
    };
    let Q = scale_columns(&n, columns);
    let h1 = full.bound(&Q)?.0;
    let target = h1.max(level);
    if full.with_g_scaled(0.0).bound(&Q)?.0 <= target {
        return Ok(full.with_g_scaled(0.0));
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..QUIET_BISECTION_STEPS {
        let t = 0.5 * (lo + hi);
        if full.with_g_scaled(t).bound(&Q)?.0 <= target {
            hi = t;
        } else {
            lo = t;
        }
    }
    Ok(full.with_g_scaled(hi))
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}
