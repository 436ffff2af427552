//! The K step's two objectives over the tuning coordinates x, both +∞ outside the domain
//! where the nominal closed loop has spectral abscissa below −margin:
//!
//! - [`BoundObjective`]: φ(x) = max_k μ̄_k(x)², μ̄_k the D–G bound of Q(jω_k, x) with its
//!   scalings optimized AT x, as the pieces of the max for the minimax SQP;
//! - [`HeldObjective`]: φ_held(x) = max_k h(Q(jω_k, x); D_k, G̃_k) with the D step's
//!   scalings held, for the nonsmooth BFGS.
//!
//! Any scalings prove h ≥ μ̄², so the last ones found at each frequency bound μ̄_k² cheaply,
//! and the bound objective runs the D–G search only where that held bound is above the
//! largest μ̄² found so far.

#![allow(non_snake_case)]

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use crate::linalg::CMat;
use crate::mu::scaling::HeldScaling;
use crate::mu::{mu_bounds, MuBounds, MuSettings, SweepResult, WarmStart};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::gradient::{bound_gradient, dual_gradient};
use crate::synthesis::dk::stabilize::abscissa_at;
use crate::synthesis::optim::minimax::Piece;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::q::scale_columns;
use crate::synthesis::{ClosedLoopPoint, GeneralizedPlant, SynthesisError};
use rayon::prelude::*;

/// The D–G searches of [`BoundObjective::pieces`] run in batches of this many, in
/// decreasing order of the held bound, and the best bound found is updated between
/// batches: a frequency whose held bound is below the best found before its batch is not
/// searched. Which frequencies are searched, and so the result, depends on the batch, so
/// it is fixed here (two keeps both cores of the reference machine busy) rather than taken
/// from the thread count: the result is the same on every machine.
const SEARCH_BATCH: usize = 2;

/// The K step's objective on a fixed grid with held scalings.
pub struct HeldObjective<'a> {
    pub model: &'a DesignModel,
    pub structure: &'a TunableStructure,
    pub plant: &'a GeneralizedPlant,
    pub held: &'a [HeldScaling],
    pub columns: Vec<f64>,
    pub nominal_margin_rad_s: f64,
}

impl HeldObjective<'_> {
    fn q(&self, k: usize, x: &[f64]) -> Result<(CMat, ClosedLoopPoint), SynthesisError> {
        scaled_point(self.plant, self.structure, &self.columns, k, x)
    }

    /// h_k at every grid frequency (+∞ where the loop is singular).
    pub fn bounds(&self, x: &[f64]) -> Result<Vec<f64>, SynthesisError> {
        (0..self.plant.len())
            .into_par_iter()
            .map(|k| match self.q(k, x) {
                Ok((Q, _)) => Ok(self.held[k].bound(&Q)?.0),
                Err(SynthesisError::SingularReturnDifference { .. }) => Ok(f64::INFINITY),
                Err(e) => Err(e),
            })
            .collect()
    }

    /// ∂h_k/∂x at frequency k (all coordinates).
    pub fn gradient(&self, k: usize, x: &[f64]) -> Result<Vec<f64>, SynthesisError> {
        let (Q, pt) = self.q(k, x)?;
        bound_gradient(
            self.structure,
            self.plant.omega_rad_s[k],
            x,
            &self.columns,
            &self.held[k],
            &Q,
            &pt,
        )
    }

    /// φ(x) = max_k h_k with its gradient (+∞ outside the nominally stable set).
    pub fn evaluate(&self, x: &[f64]) -> Result<(f64, Vec<f64>, usize), SynthesisError> {
        let n = self.structure.n_coordinates();
        if !in_domain(self.model, self.structure, x, self.nominal_margin_rad_s)? {
            return Ok((f64::INFINITY, vec![0.0; n], 0));
        }
        let h = self.bounds(x)?;
        let (k, &phi) = h
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("a nonempty grid");
        if !phi.is_finite() {
            return Ok((f64::INFINITY, vec![0.0; n], k));
        }
        Ok((phi, self.gradient(k, x)?, k))
    }
}

/// The K step's objective with the scalings optimized at every point:
/// φ(x) = max_k μ̄_k(x)², μ̄_k the D–G bound of Q(jω_k, x). Every scaling proves a bound,
/// so the last scalings found at each frequency give h_k ≥ μ̄_k² cheaply: the D–G search
/// runs only where that held bound is above the largest μ̄ found so far (in decreasing
/// order of it), warm-started from those scalings. The gradient at the active frequencies
/// is that of the dual matrix ([`dual_gradient`]), else of h with the optimal scalings
/// held (envelope theorem).
pub struct BoundObjective<'a> {
    pub model: &'a DesignModel,
    pub structure: &'a TunableStructure,
    pub plant: &'a GeneralizedPlant,
    pub columns: Vec<f64>,
    pub nominal_margin_rad_s: f64,
    pub mu: MuSettings,
    /// the last bounds and scalings found at each frequency
    pub cache: Mutex<Vec<(MuBounds, HeldScaling)>>,
    /// D–G searches run so far
    pub searches: AtomicUsize,
}

/// Q at one design frequency with the closed-loop point it came from and the bound the
/// cached scalings prove there.
struct HeldPoint {
    Q: CMat,
    point: ClosedLoopPoint,
    held: f64,
}

/// The bound at each frequency after the searches: the best of the cached scalings and,
/// where searched, the new ones.
struct Searched {
    h: Vec<f64>,
    solved: Vec<bool>,
    /// the largest h among the searched frequencies
    best: f64,
}

/// The pieces' floor: values at least `best − tolerance·max(|best|, 1)` are active.
fn floor(best: f64, tolerance: f64) -> f64 {
    if best.is_finite() {
        best - tolerance * best.abs().max(1.0)
    } else {
        best
    }
}

impl<'a> BoundObjective<'a> {
    /// The bound on `round`'s grid, its scalings started from the sweep `d` of that grid
    /// (a D step).
    pub fn on(round: &'a crate::synthesis::dk::round::Round<'a>, d: &SweepResult) -> Self {
        Self {
            model: round.model,
            structure: round.structure,
            plant: &round.plant,
            columns: round.columns.clone(),
            nominal_margin_rad_s: round.settings.nominal_margin_rad_s,
            mu: round.settings.mu,
            cache: Mutex::new(
                d.bounds
                    .iter()
                    .map(|b| (b.clone(), HeldScaling::of(b, &round.model.blocks)))
                    .collect(),
            ),
            searches: Default::default(),
        }
    }
}

impl BoundObjective<'_> {
    /// φ(x) with its gradient (+∞ outside the nominally stable set).
    pub fn evaluate(&self, x: &[f64]) -> Result<(f64, Vec<f64>, usize), SynthesisError> {
        let n = self.structure.n_coordinates();
        Ok(match self.pieces(x, 0.0)? {
            None => (f64::INFINITY, vec![0.0; n], 0),
            Some(p) => {
                let top = p
                    .into_iter()
                    .max_by(|a, b| a.value.total_cmp(&b.value))
                    .expect("at least one piece");
                (top.value, top.gradient, top.index)
            }
        })
    }

    /// The frequencies whose μ̄_k² is within `tolerance`·max(φ, 1) of φ(x), each with
    /// its gradient (None outside the nominally stable set or where the loop is singular).
    pub fn pieces(&self, x: &[f64], tolerance: f64) -> Result<Option<Vec<Piece>>, SynthesisError> {
        if !in_domain(self.model, self.structure, x, self.nominal_margin_rad_s)? {
            return Ok(None);
        }
        let mut cache = self.cache.lock().expect("the cache lock");
        let Some(points) = self.held_points(x, &cache)? else {
            return Ok(None);
        };
        let searched = self.search_above_floor(&points, tolerance, &mut cache)?;
        if !searched.best.is_finite() {
            return Ok(None);
        }
        Ok(Some(self.active_pieces(
            x,
            &points,
            &searched,
            floor(searched.best, tolerance),
            &cache,
        )?))
    }

    /// Q and the cached scalings' bound at every frequency; None where the loop is singular.
    fn held_points(
        &self,
        x: &[f64],
        cache: &[(MuBounds, HeldScaling)],
    ) -> Result<Option<Vec<HeldPoint>>, SynthesisError> {
        let points: Vec<Option<HeldPoint>> = (0..self.plant.len())
            .into_par_iter()
            .map(
                |k| match scaled_point(self.plant, self.structure, &self.columns, k, x) {
                    Ok((Q, point)) => {
                        let held = cache[k].1.bound(&Q)?.0;
                        Ok(Some(HeldPoint { Q, point, held }))
                    }
                    Err(SynthesisError::SingularReturnDifference { .. }) => Ok(None),
                    Err(e) => Err(e),
                },
            )
            .collect::<Result<_, SynthesisError>>()?;
        Ok(points.into_iter().collect())
    }

    /// The D–G searches, in batches of [`SEARCH_BATCH`] in decreasing order of the held
    /// bound, at the frequencies whose held bound is above the floor of the best bound
    /// found before their batch; each new scaling that proves less is cached.
    fn search_above_floor(
        &self,
        points: &[HeldPoint],
        tolerance: f64,
        cache: &mut [(MuBounds, HeldScaling)],
    ) -> Result<Searched, SynthesisError> {
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|&a, &b| points[b].held.total_cmp(&points[a].held));
        let mut h: Vec<f64> = points.iter().map(|p| p.held).collect();
        let mut solved = vec![false; h.len()];
        let mut best = f64::NEG_INFINITY;
        let mut next = 0;
        while next < order.len() {
            let batch: Vec<usize> = order[next..]
                .iter()
                .copied()
                .take_while(|&k| h[k] > floor(best, tolerance))
                .take(SEARCH_BATCH)
                .collect();
            if batch.is_empty() {
                break;
            }
            next += batch.len();
            let bounds: Vec<Result<MuBounds, SynthesisError>> = batch
                .par_iter()
                .map(|&k| {
                    let warm = WarmStart::from(&cache[k].0);
                    Ok(mu_bounds(
                        points[k].Q.as_ref(),
                        &self.model.blocks,
                        &self.mu,
                        Some(&warm),
                    )?)
                })
                .collect();
            self.searches.fetch_add(batch.len(), Ordering::Relaxed);
            for (&k, b) in batch.iter().zip(bounds) {
                let b = b?;
                let hs = HeldScaling::of(&b, &self.model.blocks);
                let hk = hs.bound(&points[k].Q)?.0;
                if hk < h[k] {
                    h[k] = hk;
                    cache[k] = (b, hs);
                }
                solved[k] = true;
                best = best.max(h[k]);
            }
        }
        Ok(Searched { h, solved, best })
    }

    /// The searched frequencies at or above the floor, each with its gradient.
    fn active_pieces(
        &self,
        x: &[f64],
        points: &[HeldPoint],
        searched: &Searched,
        floor: f64,
        cache: &[(MuBounds, HeldScaling)],
    ) -> Result<Vec<Piece>, SynthesisError> {
        let mut out = Vec::new();
        for (k, p) in points.iter().enumerate() {
            if !(searched.solved[k] && searched.h[k] >= floor) {
                continue;
            }
            let (w, hs) = (self.plant.omega_rad_s[k], &cache[k].1);
            let dual = dual_gradient(
                self.structure,
                &self.model.blocks,
                w,
                x,
                &self.columns,
                hs,
                &p.Q,
                &p.point,
            )?;
            let gradient = match dual {
                Some(g) => g,
                None => bound_gradient(self.structure, w, x, &self.columns, hs, &p.Q, &p.point)?,
            };
            out.push(Piece {
                index: k,
                value: searched.h[k],
                gradient,
            });
        }
        Ok(out)
    }
}

/// The K step's domain: the nominal closed loop of the design model has spectral
/// abscissa below −margin (rad/s).
fn in_domain(
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    margin_rad_s: f64,
) -> Result<bool, SynthesisError> {
    let (alpha, _, _) = abscissa_at(&model.nominal, structure, x, &[])?;
    Ok(alpha < -margin_rad_s)
}

/// Q(jω_k, x) = N·diag(columns) at design frequency k, with the closed-loop point it
/// came from (for the gradient).
fn scaled_point(
    plant: &GeneralizedPlant,
    structure: &TunableStructure,
    columns: &[f64],
    k: usize,
    x: &[f64],
) -> Result<(CMat, ClosedLoopPoint), SynthesisError> {
    let K = structure.response(x, plant.omega_rad_s[k])?;
    let pt = plant.point(k, &K)?;
    Ok((scale_columns(&pt.N, columns), pt))
}
