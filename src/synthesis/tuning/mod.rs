//! Tuning to requirements (systune's formulation, Apkarian & Noll): with every stated
//! requirement's figures normalized so that ≤ 1 is met ([`super::requirement::check`]),
//!
//!   minimize  max_i s_i(x)   subject to  max_j h_j(x) ≤ 1,
//!
//! s_i the soft figures, h_j the hard ones, over the tuning coordinates x, from the D–K
//! iteration's design. Each figure is a piece of a max with its exact gradient
//! ([`Requirement::tuned`]): step and coupling figures from the responses' forward
//! sensitivities, disk margins from ∂S(jω), damping and decay from the eigenvector
//! derivatives of the poles, and robust stability as m·μ̄(Q(jω_k, x)) ≤ 1 on the design
//! grid (m the stated margin times [`TuningSettings::mu_headroom`]), with the D–G
//! scalings optimized at x (the K step's [`BoundObjective`]).
//!
//! One round is one run of the minimax SQP ([`minimize_max`]) from the current x:
//!
//! - **feasibility**, while some hard requirement is missed: minimize the largest figure
//!   of the missed ones, M, with the met hard ones held (below);
//! - **soft**, once every hard one holds: minimize the largest soft figure, M, with every
//!   hard one held.
//!
//! A held figure h enters the max as f + w (h − 1), f the largest minimized figure at
//! the round's start and w > 0 ([`HELD_WEIGHT`]). That max is f at the start, the
//! minimax never raises it, and f + w (h − 1) ≤ f is h ≤ 1: a hard requirement met stays
//! met at every point the round accepts (on the round's plants), and the freedom goes to
//! what is missed.
//!
//! Time-domain figures, disk margins and poles over the box are held on the nominal
//! plant and a **worst-plant set**: after each round, every such requirement is checked
//! at the new x on [`TuningSettings::search_samples`] sampled exact plants and by the
//! local search from the worst of them ([`super::requirement::check`]); a worst δ whose
//! figure is above the set's joins it. The rounds end when a round neither moved x nor
//! added a plant, or after [`TuningSettings::rounds`]. Nothing here certifies: the tuned
//! design is judged afterwards like any other.

use std::time::Instant;

use crate::model::StateSpace;
use crate::problem::requirements::{Over, RequirementKind, DEFAULT_ROBUST_STABILITY_MARGIN};
use crate::problem::Problem;
use crate::synthesis::certify::exact_plant::ExactClosedLoop;
use crate::synthesis::certify::CertifySettings;
use crate::synthesis::controller::box_map::BoxMap;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::d_step::d_step;
use crate::synthesis::dk::dense::{dense_peak_above, grow_around};
use crate::synthesis::dk::objective::BoundObjective;
use crate::synthesis::dk::round::Round;
use crate::synthesis::dk::{design_grid, DkSettings};
use crate::synthesis::optim::minimax::{minimize_max, MinimaxSettings, MinimaxStatus, Piece};
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::requirement::response::{Loops, TimeGrid};
use crate::synthesis::requirement::step::horizon_s;
use crate::synthesis::requirement::{Certification, Requirement, Requirements, Tuned, TuningPoint};
use crate::synthesis::SynthesisError;
use serde::Serialize;

/// Settings of [`tune`].
#[derive(Debug, Clone)]
pub struct TuningSettings {
    /// minimax runs at most (default 6)
    pub rounds: usize,
    /// each run's settings (default: 40 accepted steps)
    pub minimax: MinimaxSettings,
    /// sampled exact plants of each search for worst plants (default 200)
    pub search_samples: usize,
    /// plants of the worst-plant set at most, besides the nominal one (default 16)
    pub max_worst_plants: usize,
    /// μ is held below 1/(margin · this) on the design grid (default 1.1): a grid bound
    /// misses the peaks between its points, which the axis certificate finds
    pub mu_headroom: f64,
}

impl Default for TuningSettings {
    fn default() -> Self {
        Self {
            rounds: 6,
            minimax: MinimaxSettings {
                max_iterations: 40,
                ..MinimaxSettings::default()
            },
            search_samples: 200,
            max_worst_plants: 16,
            mu_headroom: 1.1,
        }
    }
}

/// A held figure h enters the max as f + w (h − 1) with w this times max(f, 1): the
/// held figures far from their bound then sit far below the max and put no floor under
/// the minimized ones (with w = 1, a held h = 0.9 would stop the max at f − 0.1).
pub const HELD_WEIGHT: f64 = 10.0;
/// A worst δ joins the set when its figure is above the set's by more than this.
const NEW_WORST_ABOVE: f64 = 1e-3;
/// A round that moved x by less than this (coordinates of order 1) did not move it.
const NO_MOVE: f64 = 1e-8;

/// What a round minimized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// some hard figure was above 1: the largest hard one
    Feasibility,
    /// every hard figure held: the largest soft one, the hard ones kept ≤ 1
    Soft,
}

/// One round, as logged.
#[derive(Debug, Clone, Serialize)]
pub struct TuningRound {
    pub phase: Phase,
    /// the largest hard and soft figures (normalized) on the round's plants, before and
    /// after it (0 where there is none)
    pub hard_before: f64,
    pub hard_after: f64,
    pub soft_before: f64,
    pub soft_after: f64,
    /// plants of the worst-plant set during the round, and how many the search after it
    /// added
    pub worst_plants: usize,
    pub added: usize,
    /// design frequencies of robust stability's μ after the round (grown where the dense
    /// check found a peak between them)
    pub grid_points: usize,
    pub iterations: usize,
    pub status: MinimaxStatus,
    /// seconds since tuning started
    pub time_s: f64,
}

/// The tuning's result.
#[derive(Debug, Clone, Serialize)]
pub struct Tuning {
    pub x: Vec<f64>,
    pub rounds: Vec<TuningRound>,
    /// the worst-plant set at the end (relative variations δ, parameter order)
    pub worst_plants: Vec<Vec<f64>>,
    pub time_s: f64,
}

/// Where the requirements are held: the plants (the nominal one first) and, for the
/// flexible model, the exact plant that new worst plants are searched on.
pub struct Plants<'a> {
    pub nominal: StateSpace,
    /// the exact flexible plant, and the problem and settings its search checks with
    pub exact: Option<ExactSearch<'a>>,
}

/// The search for worst plants: the requirements' own check on fewer samples.
pub struct ExactSearch<'a> {
    pub problem: &'a Problem,
    pub model: &'a DesignModel,
    pub scaling: &'a crate::uncertainty::SignalScaling,
    pub settings: CertifySettings,
}

/// The index robust stability's μ figures carry (no requirement of the file has it).
const ROBUST_STABILITY: usize = usize::MAX;

/// Halvings of a round's step back toward its start where the dense check finds μ above
/// the held level; after the last, the round's start is kept.
const DENSE_BACKTRACKS: usize = 5;

/// Decades below the D–K's lowest design frequency that the tuner's μ grids reach.
const TUNING_LOW_DECADES: i32 = 2;

/// The margin the file's robust-stability requirement asks.
fn stated_margin(problem: &Problem) -> f64 {
    problem
        .design
        .iter()
        .flat_map(|d| d.requirements.iter())
        .find_map(|s| match s.kind {
            RequirementKind::RobustStability { margin } => Some(margin),
            _ => None,
        })
        .unwrap_or(DEFAULT_ROBUST_STABILITY_MARGIN)
}

/// The structure's requirements that the tuner holds on plants (those with figures at
/// x0); None when there is none (the design is μ alone, as before).
pub fn tunable<'r>(
    requirements: &'r Requirements,
    structure: &TunableStructure,
    x0: &[f64],
    nominal: &StateSpace,
    problem: &Problem,
    omega_rad_s: [f64; 2],
) -> Result<Vec<&'r dyn Requirement>, SynthesisError> {
    let loops = Loops::with_derivatives(structure, x0)?;
    let time = TimeGrid::new(horizon_s(problem));
    let plants = [nominal.clone()];
    let at = TuningPoint {
        loops: &loops,
        plants: &plants,
        time: &time,
        omega_rad_s,
    };
    let mut out = Vec::new();
    for r in requirements.iter() {
        if !r.tuned(&at)?.is_empty() {
            out.push(r);
        }
    }
    Ok(out)
}

/// Tunes `structure` from x0 (the D–K design) to the requirements `tunable` and robust
/// stability on the μ problem of `model` (module documentation).
#[allow(clippy::too_many_arguments)]
pub fn tune(
    problem: &Problem,
    tunable: &[&dyn Requirement],
    model: &DesignModel,
    structure: &TunableStructure,
    dk: &DkSettings,
    plants: &Plants<'_>,
    x0: &[f64],
    omega_rad_s: [f64; 2],
    settings: &TuningSettings,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Tuning, SynthesisError> {
    settings.minimax.validate()?;
    let start = Instant::now();
    let held = Held {
        tunable,
        structure,
        time: TimeGrid::new(horizon_s(problem)),
        omega_rad_s,
        margin: stated_margin(problem) * settings.mu_headroom,
    };
    // two decades below the design grid too: the tuner moves the slow poles (decay,
    // phugoid), and μ's peak can follow them below the D–K's lowest frequency
    // (4 points a decade, times the dense factor for the dense grid), after ω = 0
    let grid_with_low = |points: usize, per_decade: usize| {
        let w0 = dk.omega_min_rad_s;
        let mut low = crate::model::log_grid(
            w0 * 10f64.powi(-TUNING_LOW_DECADES),
            w0,
            per_decade * TUNING_LOW_DECADES as usize + 1,
        );
        low.pop();
        let mut g = design_grid(dk, structure, points);
        let at = usize::from(g.first() == Some(&0.0));
        g.splice(at..at, low);
        g
    };
    let mut grid = grid_with_low(dk.grid_points, 4);
    let dense = grid_with_low(dk.grid_points * dk.dense_factor, 4 * dk.dense_factor);
    let mut worst: Vec<Vec<f64>> = Vec::new();
    let mut set = vec![plants.nominal.clone()];
    let mut x = x0.to_vec();
    let mut log = Vec::new();
    for k in 0..settings.rounds {
        crate::interrupt::checkpoint().map_err(crate::mu::MuError::from)?;
        let round = Round::new(model, structure, dk, &grid)?;
        let mu = bound_objective(&round, &x)?;
        let Some(now) = held.figures(&mu, &x, &set, 0.0)? else {
            break;
        };
        let (hard, soft) = (largest(&now, true), largest(&now, false));
        let phase = if hard > 1.0 {
            Phase::Feasibility
        } else {
            Phase::Soft
        };
        // what the round minimizes: the soft figures, or the hard requirements missed;
        // the hard requirements met are held at ≤ 1 beside them, as f + h − 1 with f the
        // largest minimized figure at the start
        let missed: Vec<usize> = now
            .iter()
            .filter(|t| t.hard && t.value > 1.0)
            .map(|t| t.index)
            .collect();
        // robust stability is always held, never traded against the other hard figures:
        // minimized beside them by their largest, a slightly missed μ could rise up to it
        let minimized = |t: &Tuned| match phase {
            Phase::Soft => !t.hard,
            Phase::Feasibility => {
                t.hard && t.index != ROBUST_STABILITY && missed.contains(&t.index)
            }
        };
        let level = match phase {
            Phase::Soft => soft,
            Phase::Feasibility => hard,
        };
        let weight = HELD_WEIGHT * level.max(1.0);
        progress(&format!(
            "tuning round {}: largest hard {hard:.3}, soft {soft:.3}, {} worst plants",
            k + 1,
            worst.len()
        ));
        let map = BoxMap::new(&structure.coordinates(), &x);
        let pieces = |z: &[f64], tol: f64| -> Result<Option<Vec<Piece>>, SynthesisError> {
            let (xz, slopes) = map.to_x(z);
            let Some(f) = held.figures(&mu, &xz, &set, tol)? else {
                return Ok(None);
            };
            let ps: Vec<Piece> = f
                .into_iter()
                .filter(|t| t.hard || minimized(t))
                .enumerate()
                .map(|(i, t)| Piece {
                    index: i,
                    value: if minimized(&t) {
                        t.value
                    } else {
                        level + weight * (t.value - 1.0)
                    },
                    gradient: map.chain(
                        &t.gradient
                            .iter()
                            .map(|g| if minimized(&t) { *g } else { weight * g })
                            .collect::<Vec<_>>(),
                        &slopes,
                    ),
                })
                .collect();
            let top = ps.iter().map(|p| p.value).fold(f64::NEG_INFINITY, f64::max);
            let floor = top - tol * top.abs().max(1.0);
            Ok(Some(ps.into_iter().filter(|p| p.value >= floor).collect()))
        };
        let r = minimize_max(pieces, &map.to_z(&x), &settings.minimax)?;
        // the round held μ at the design frequencies only: back toward its start until
        // the dense check finds no μ above the held level between them either
        let mut xn = map.to_x(&r.z).0;
        let mut d = d_step(&round, &xn, None, None)?;
        for halving in 0..=DENSE_BACKTRACKS {
            let above =
                dense_peak_above(model, structure, &xn, &d, &dense, 1.0 / held.margin, &dk.mu)?;
            if above.is_none() {
                break;
            }
            xn = if halving == DENSE_BACKTRACKS {
                x.clone()
            } else {
                xn.iter().zip(&x).map(|(a, b)| b + 0.5 * (a - b)).collect()
            };
            d = d_step(&round, &xn, None, None)?;
        }
        let moved = xn
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        x = xn;
        let after = held.figures(&mu, &x, &set, 0.0)?.unwrap_or_default();
        // a μ peak between the design frequencies grows the grid there (the D–K rule), d
        // being the D step at x
        let threshold = d.peak.bounds.upper * (1.0 + dk.growth_threshold);
        let grown = match dense_peak_above(model, structure, &x, &d, &dense, threshold, &dk.mu)? {
            Some(j) => {
                grow_around(&mut grid, &dense, j);
                true
            }
            None => false,
        };
        let added = match &plants.exact {
            Some(search) if worst.len() < settings.max_worst_plants => {
                let found = search_worst(search, tunable, structure, &x, &after)?;
                let mut added = 0;
                for delta in found {
                    if worst.len() >= settings.max_worst_plants || worst.contains(&delta) {
                        continue;
                    }
                    set.push(
                        ExactClosedLoop::new(&search.problem.plant, search.scaling, structure, &x)?
                            .plant_at(&delta)?,
                    );
                    worst.push(delta);
                    added += 1;
                }
                added
            }
            _ => 0,
        };
        log.push(TuningRound {
            phase,
            hard_before: hard,
            hard_after: largest(&after, true),
            soft_before: soft,
            soft_after: largest(&after, false),
            worst_plants: set.len() - 1 - added,
            added,
            grid_points: grid.len(),
            iterations: r.iterations,
            status: r.status,
            time_s: start.elapsed().as_secs_f64(),
        });
        if added == 0 && !grown && moved < NO_MOVE {
            break;
        }
    }
    Ok(Tuning {
        x,
        rounds: log,
        worst_plants: worst,
        time_s: start.elapsed().as_secs_f64(),
    })
}

/// The largest hard (or soft) figure, 0 for none.
fn largest(f: &[Tuned], hard: bool) -> f64 {
    f.iter()
        .filter(|t| t.hard == hard)
        .map(|t| t.value)
        .fold(0.0, f64::max)
}

/// The K step's μ objective on the round's grid, its scalings started from a D step at x.
fn bound_objective<'r>(
    round: &'r Round<'r>,
    x: &[f64],
) -> Result<BoundObjective<'r>, SynthesisError> {
    Ok(BoundObjective::on(round, &d_step(round, x, None, None)?))
}

/// What every round holds: the requirements, their grids and the μ margin.
struct Held<'a> {
    tunable: &'a [&'a dyn Requirement],
    structure: &'a TunableStructure,
    time: TimeGrid,
    omega_rad_s: [f64; 2],
    /// the stated robust-stability margin times the headroom
    margin: f64,
}

impl Held<'_> {
    /// Every figure at x on the plants `set`, robust stability's as margin · μ̄ at the
    /// design frequencies whose bound is within `tolerance` of the peak; None outside the
    /// domain (the nominal loop not stable with the margin, or a figure that does not
    /// exist).
    fn figures(
        &self,
        mu: &BoundObjective<'_>,
        x: &[f64],
        set: &[StateSpace],
        tolerance: f64,
    ) -> Result<Option<Vec<Tuned>>, SynthesisError> {
        let Some(mu_pieces) = mu.pieces(x, tolerance)? else {
            return Ok(None);
        };
        let loops = Loops::with_derivatives(self.structure, x)?;
        let at = TuningPoint {
            loops: &loops,
            plants: set,
            time: &self.time,
            omega_rad_s: self.omega_rad_s,
        };
        let margin = self.margin;
        let mut out: Vec<Tuned> = mu_pieces
            .into_iter()
            .map(|p| {
                // φ_k = μ̄_k²: margin · μ̄_k, ∂ = margin ∂φ_k / (2 μ̄_k)
                let m = p.value.max(0.0).sqrt();
                Tuned {
                    index: ROBUST_STABILITY,
                    hard: true,
                    value: margin * m,
                    gradient: p
                        .gradient
                        .iter()
                        .map(|g| if m > 0.0 { margin * g / (2.0 * m) } else { 0.0 })
                        .collect(),
                }
            })
            .collect();
        for r in self.tunable {
            out.extend(r.tuned(&at)?);
        }
        Ok(out.iter().all(|t| t.value.is_finite()).then_some(out))
    }
}

/// The worst δ of every box requirement checked at x (its own check, on the search's
/// samples and the local search) whose figure is above the largest of that requirement
/// on the current set (`now`) and whose exact loop is stable.
fn search_worst(
    search: &ExactSearch<'_>,
    tunable: &[&dyn Requirement],
    structure: &TunableStructure,
    x: &[f64],
    now: &[Tuned],
) -> Result<Vec<Vec<f64>>, SynthesisError> {
    let exact = ExactClosedLoop::new(&search.problem.plant, search.scaling, structure, x)?;
    let nominal = exact.at(&vec![0.0; exact.ranges().len()])?;
    if !nominal.stable {
        return Ok(Vec::new());
    }
    let on = Certification::new(
        search.problem,
        search.model,
        structure,
        x,
        &search.settings,
        &exact,
        &nominal,
    );
    let mut out = Vec::new();
    for r in tunable {
        for t in r.certify(&on)?.targets {
            if t.spec.over != Over::Box {
                continue;
            }
            let held = now
                .iter()
                .filter(|f| f.index == t.index)
                .map(|f| f.value)
                .fold(f64::NEG_INFINITY, f64::max);
            let w = t.worst();
            // a pole figure stays finite on an unstable loop, where the other figures do
            // not exist: such a plant is robust stability's, not a worst plant to hold
            if w.normalized.is_finite()
                && w.normalized > held + NEW_WORST_ABOVE
                && !out.contains(&w.delta)
                && exact.at(&w.delta)?.stable
            {
                out.push(w.delta.clone());
            }
        }
    }
    Ok(out)
}
