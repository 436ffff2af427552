//! D–K iteration on the mixed-μ upper bound (Fan, Tits & Doyle): μ(Q) ≤ β when there are
//! D in the commutant of Δ = diag(δ̃_i I_{k_i}) and G = Gᴴ on the repeated real blocks with
//!
//!   Qᴴ DᴴD Q + j(G Q − Qᴴ G) − β² DᴴD ⪯ 0,
//!
//! so that for FIXED scalings the bound at one frequency is β² = h(Q) with
//!
//!   h(Q) = λ_max(Nᴴ N + j(G̃ N − Nᴴ G̃)),   N = D Q D⁻¹,  G̃ = D⁻ᴴ G D⁻¹.
//!
//! Q(jω, x) = N_cl(jω, x)·R is the closed loop of the design model with the tunable
//! controller, its columns scaled by the parameter ranges (see [`crate::synthesis::plant::design_model`]).
//!
//! - D step: the D–G scalings of the repeated-real mixed bound (full Hermitian D and G
//!   blocks) at every design frequency, by `mu::sweep`, warm-started from the previous
//!   iteration's centers.
//! - K step: minimize φ(x) = max_k μ̄_k(x)² over the tunable coordinates, μ̄_k the D–G
//!   bound of Q(jω_k, x) with its scalings optimized AT x ([`BoundObjective`]): any
//!   scalings prove h_k ≥ μ̄_k², so the last ones found at each frequency bound it
//!   cheaply, and the D–G search runs only where that bound is above the peak found so
//!   far. The step is the minimax SQP of [`crate::synthesis::optim::minimax`] over the frequencies within
//!   5 % of the peak. Gradients are exact at the active frequencies: with v the top
//!   eigenvector of the optimal scalings, a = N v − j G̃ v and ∂Q = L ∂K R·R
//!   (closed_loop), ∂h = 2 Re(aᴴ D ∂Q D⁻¹ v) (envelope theorem). Where that step is
//!   stationary, a step with the D step's scalings HELD, φ_held = max_k h_k by the
//!   nonsmooth BFGS of [`crate::synthesis::optim::bfgs`], is tried before the iteration stops. Points
//!   where the nominal closed loop is not stable with the margin are outside the domain
//!   (φ = +∞), so every K step keeps the nominal loop stable.
//!
//! The peak of the D step's bound is the iteration's figure; the loop stops when it no
//! longer drops. Real-μ peaks are sharp, so after convergence the bound is swept on a
//! grid ten times denser; where that finds a higher peak between design points, the
//! design grid grows there and the iteration goes on.

#![allow(non_snake_case)]

pub mod gradient;
pub mod stabilize;

use std::time::Instant;

use crate::linalg::{c64, CMat};
use crate::model::log_grid;
use crate::mu::{BlockStructure, MuBounds, MuSettings, SweepResult};
use crate::synthesis::controller::box_map::{minimize_in_box, BoxMap};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::gradient::{dual_gradient, envelope_gradient};
use crate::synthesis::dk::stabilize::abscissa_at;
use crate::synthesis::optim::bfgs::{BfgsStatus, NonsmoothBfgsSettings};
use crate::synthesis::optim::minimax::{minimize_max, MinimaxSettings, MinimaxStatus, Piece};
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::q::{q_on_grid, scale_columns, sweep_q};
use crate::synthesis::{GeneralizedPlant, SynthesisError};
use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;

/// Settings of [`dk_iteration`].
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
    /// see `quiet_scaling` (private): frequencies whose held bound may stay up to this fraction of
    /// the peak get a shrunk G (default 0.7)
    pub quiet_level: f64,
    /// the K step works on the design frequencies whose D-step bound is at least this
    /// fraction of the peak (default 0.5; once a K step on them raises the peak elsewhere,
    /// the step is undone and taken on every frequency for the rest of the grid round,
    /// with `quiet_level` keeping the far ones from walling it in). Where real μ is small because Q is nearly
    /// real-rank-deficient, the D–G bound is small only through a large G, and a held
    /// large G makes the held bound jump with the smallest change of K: such frequencies
    /// would wall the K step in without being near the peak. The next D step sees every
    /// frequency again.
    pub active_fraction: f64,
    /// the K step's optimizer (default: 60 iterations)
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
    /// ([`BoundObjective`], by [`minimize_max`]; default true), and falls back to the
    /// held scalings where that step is stationary; false: held scalings only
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

/// The K step that ran, and how it ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KStepStatus {
    /// the minimax step on the bound with its scalings optimized at every point
    Reoptimized(MinimaxStatus),
    /// BFGS with the D step's scalings held
    Held(BfgsStatus),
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
    pub grid: Vec<f64>,
    pub status: DkStatus,
    /// the D step at `x` on `grid`
    pub sweep: SweepResult,
}

/// The held scalings of one frequency: D (block diagonal), D⁻¹ and G̃ = D⁻ᴴ G D⁻¹.
#[derive(Debug, Clone)]
pub struct HeldScaling {
    pub D: CMat,
    pub Dinv: CMat,
    pub Gt: CMat,
}

impl HeldScaling {
    /// From the bounds of one frequency (the D–G scalings when present, else D with G = 0).
    pub fn of(b: &MuBounds, s: &BlockStructure) -> Self {
        Self::relaxed(b, s, 1.0)
    }

    /// As [`Self::of`] with G scaled by `g_factor`.
    pub fn relaxed(b: &MuBounds, s: &BlockStructure, g_factor: f64) -> Self {
        let n = s.q_shape().0;
        let mut D = Mat::zeros(n, n);
        for (i, blk) in b.d.blocks.iter().enumerate() {
            let rows = s.q_rows(i);
            let r = blk.nrows();
            for a in 0..r {
                for c in 0..r {
                    D[(rows.start + a, rows.start + c)] = blk[(a, c)];
                }
            }
            if r == 1 && rows.len() > 1 {
                for a in rows.clone() {
                    D[(a, a)] = blk[(0, 0)];
                }
            }
        }
        let Dinv = D.partial_piv_lu().inverse();
        let G = match &b.g {
            Some(g) => g.embed(s),
            None => Mat::zeros(n, n),
        };
        let Gt = Dinv.adjoint() * &G * &Dinv * faer::Scale(c64::new(g_factor, 0.0));
        // Hermitian to round-off; make it exactly so
        let Gt = Mat::from_fn(n, n, |i, j| (Gt[(i, j)] + Gt[(j, i)].conj()) * 0.5);
        Self { D, Dinv, Gt }
    }

    /// The Hermitian matrix H = Nᴴ N + j(G̃ N − Nᴴ G̃) (its diagonal exactly real) and
    /// N = D Q D⁻¹.
    pub fn hermitian(&self, Q: &CMat) -> (CMat, CMat) {
        let N = &self.D * Q * &self.Dinv;
        let j = c64::new(0.0, 1.0);
        let GN = &self.Gt * &N;
        let n = N.nrows();
        let NN = N.adjoint() * &N;
        let H = Mat::from_fn(n, n, |a, b| {
            let h = NN[(a, b)] + j * GN[(a, b)] - j * GN[(b, a)].conj();
            if a == b {
                c64::new(h.re, 0.0)
            } else {
                h
            }
        });
        (H, N)
    }

    /// h(Q), the top eigenvector v of the Hermitian matrix and N = D Q D⁻¹.
    pub fn bound(&self, Q: &CMat) -> Result<(f64, Vec<c64>, CMat), SynthesisError> {
        let (H, N) = self.hermitian(Q);
        let n = N.nrows();
        let e = H.self_adjoint_eigen(faer::Side::Lower).map_err(|_| {
            SynthesisError::Linalg(crate::linalg::LinalgError::NoConvergence {
                what: "Hermitian eigendecomposition",
                rows: n,
                cols: n,
            })
        })?;
        let top = n - 1;
        let h = e.S()[top].re;
        let v = (0..n).map(|i| e.U()[(i, top)]).collect();
        Ok((h, v, N))
    }
}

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
    fn q(
        &self,
        k: usize,
        x: &[f64],
    ) -> Result<(CMat, crate::synthesis::ClosedLoopPoint), SynthesisError> {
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

/// ∂h/∂x of h(Q(jω, x); D, G̃) with the scalings held (envelope theorem: with v the top
/// eigenvector and a = N v − j G̃ v, ∂h = 2 Re(aᴴ D ∂Q D⁻¹ v), ∂Q = L ∂K R·diag(columns)).
fn bound_gradient(
    structure: &TunableStructure,
    omega_rad_s: f64,
    x: &[f64],
    columns: &[f64],
    hs: &HeldScaling,
    Q: &CMat,
    pt: &crate::synthesis::ClosedLoopPoint,
) -> Result<Vec<f64>, SynthesisError> {
    let (_, v, N) = hs.bound(Q)?;
    let V = Mat::from_fn(v.len(), 1, |i, _| v[i]);
    let W = Mat::from_fn(1, 1, |_, _| c64::new(1.0, 0.0));
    envelope_gradient(structure, omega_rad_s, x, columns, hs, &N, &V, &W, pt)
}

/// The K step's objective with the scalings optimized at every point:
/// φ(x) = max_k μ̄_k(x)², μ̄_k the D–G bound of Q(jω_k, x). Every scaling proves a bound,
/// so the last scalings found at each frequency give h_k ≥ μ̄_k² cheaply: the D–G search
/// runs only where that held bound is above the largest μ̄ found so far (in decreasing
/// order of it), warm-started from those scalings. The gradient at the active frequency
/// is that of h with its optimal scalings held (envelope theorem).
pub struct BoundObjective<'a> {
    pub model: &'a DesignModel,
    pub structure: &'a TunableStructure,
    pub plant: &'a GeneralizedPlant,
    pub columns: Vec<f64>,
    pub nominal_margin_rad_s: f64,
    pub mu: MuSettings,
    /// the last bounds and scalings found at each frequency
    pub cache: std::sync::Mutex<Vec<(MuBounds, HeldScaling)>>,
    /// D–G searches run so far
    pub searches: std::sync::atomic::AtomicUsize,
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
        let points: Vec<Option<(CMat, crate::synthesis::ClosedLoopPoint, f64)>> =
            (0..self.plant.len())
                .into_par_iter()
                .map(
                    |k| match scaled_point(self.plant, self.structure, &self.columns, k, x) {
                        Ok((Q, pt)) => {
                            let h = cache[k].1.bound(&Q)?.0;
                            Ok(Some((Q, pt, h)))
                        }
                        Err(SynthesisError::SingularReturnDifference { .. }) => Ok(None),
                        Err(e) => Err(e),
                    },
                )
                .collect::<Result<_, SynthesisError>>()?;
        if points.iter().any(|p| p.is_none()) {
            return Ok(None);
        }
        let points: Vec<_> = points.into_iter().map(|p| p.expect("checked")).collect();
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|&a, &b| points[b].2.total_cmp(&points[a].2));
        let mut h: Vec<f64> = points.iter().map(|p| p.2).collect();
        let mut solved = vec![false; h.len()];
        let mut best = f64::NEG_INFINITY;
        let floor = |best: f64| {
            if best.is_finite() {
                best - tolerance * best.abs().max(1.0)
            } else {
                best
            }
        };
        let mut next = 0;
        while next < order.len() {
            // the next two candidates whose held bound is above the floor: one per core
            let batch: Vec<usize> = order[next..]
                .iter()
                .copied()
                .take_while(|&k| h[k] > floor(best))
                .take(2)
                .collect();
            if batch.is_empty() {
                break;
            }
            next += batch.len();
            let bounds: Vec<Result<MuBounds, SynthesisError>> = batch
                .par_iter()
                .map(|&k| {
                    let warm = crate::mu::WarmStart::from(&cache[k].0);
                    Ok(crate::mu::mu_bounds(
                        points[k].0.as_ref(),
                        &self.model.structure,
                        &self.mu,
                        Some(&warm),
                    )?)
                })
                .collect();
            self.searches
                .fetch_add(batch.len(), std::sync::atomic::Ordering::Relaxed);
            for (&k, b) in batch.iter().zip(bounds) {
                let b = b?;
                let hs = HeldScaling::of(&b, &self.model.structure);
                let hk = hs.bound(&points[k].0)?.0;
                if hk < h[k] {
                    h[k] = hk;
                    cache[k] = (b, hs);
                }
                solved[k] = true;
                best = best.max(h[k]);
            }
        }
        if !best.is_finite() {
            return Ok(None);
        }
        let mut out = Vec::new();
        for k in 0..h.len() {
            if solved[k] && h[k] >= floor(best) {
                let (Q, pt, _) = &points[k];
                let (w, hs) = (self.plant.omega_rad_s[k], &cache[k].1);
                let gradient = match dual_gradient(
                    self.structure,
                    &self.model.structure,
                    w,
                    x,
                    &self.columns,
                    hs,
                    Q,
                    pt,
                )? {
                    Some(g) => g,
                    None => bound_gradient(self.structure, w, x, &self.columns, hs, Q, pt)?,
                };
                out.push(Piece {
                    index: k,
                    value: h[k],
                    gradient,
                });
            }
        }
        Ok(Some(out))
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
) -> Result<(CMat, crate::synthesis::ClosedLoopPoint), SynthesisError> {
    let K = structure.response(x, plant.omega_rad_s[k])?;
    let pt = plant.point(k, &K)?;
    Ok((scale_columns(&pt.N, columns), pt))
}

/// The dense check of the D–K iteration: the index in `dense` of the highest D–G bound at
/// x when some dense frequency's bound exceeds `threshold`, else None. `design` is the D
/// step at x on the design grid. Its scalings prove a bound anywhere (h(Q; D, G̃) ≥ μ̄²
/// for every D, G): a dense frequency where the held scalings of a neighbouring design
/// frequency (or, once every other dense frequency of its stretch is searched, those
/// found at a neighbouring dense frequency) already prove at most `threshold` cannot
/// exceed it and is not searched, nor is one where the optimal complex-D bound (G = 0,
/// searched at the frequency itself at a sixth of the cost) is at most `threshold`; so
/// the D–G search runs only where a peak between design points can hide, and the answer
/// is the one a search at every dense frequency would give.
pub fn dense_peak_above(
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    design: &SweepResult,
    dense: &[f64],
    threshold: f64,
    mu: &MuSettings,
) -> Result<Option<usize>, SynthesisError> {
    let plant = model.plant_on(structure, dense)?;
    let q = q_on_grid(&plant, structure, x, &model.column_ranges())?;
    let grid = &design.omega_rad_s;
    let held: Vec<HeldScaling> = design
        .bounds
        .iter()
        .map(|b| HeldScaling::of(b, &model.structure))
        .collect();
    // whether the held scalings `by` prove the bound at dense frequency j at most the threshold
    let proves_below = |by: [&HeldScaling; 2], j: usize| -> Result<bool, SynthesisError> {
        let mut proved = f64::INFINITY;
        for hs in by {
            proved = proved.min(hs.bound(&q[j])?.0);
        }
        Ok(proved.is_finite() && proved.max(0.0).sqrt() <= threshold)
    };
    let mut screened: Vec<bool> = (0..dense.len())
        .into_par_iter()
        .map(|j| {
            let above = grid.partition_point(|&w| w < dense[j]).min(grid.len() - 1);
            proves_below([&held[above.saturating_sub(1)], &held[above]], j)
        })
        .collect::<Result<_, SynthesisError>>()?;
    // then the optimal complex-D bound at the frequency itself (the D–G bound with G = 0,
    // a sixth of the cost of the D–G search): where it is at most the threshold, so is
    // the D–G bound
    let complex_only = MuSettings {
        mixed: crate::mu::MixedSettings {
            enabled: false,
            ..mu.mixed
        },
        skip_lower: true,
        skip_complex: false,
        ..*mu
    };
    // the bounds at the dense frequencies `js`, paired with them
    let search =
        |js: &[usize], mu: &MuSettings| -> Result<Vec<(usize, MuBounds)>, SynthesisError> {
            if js.is_empty() {
                return Ok(Vec::new());
            }
            let omega: Vec<f64> = js.iter().map(|&j| dense[j]).collect();
            let qs: Vec<CMat> = js.iter().map(|&j| q[j].clone()).collect();
            let ds = sweep_q(&omega, &qs, &model.structure, mu, None)?;
            Ok(js.iter().copied().zip(ds.bounds).collect())
        };
    let left: Vec<usize> = (0..dense.len()).filter(|&j| !screened[j]).collect();
    for (j, b) in search(&left, &complex_only)? {
        screened[j] = b.upper <= threshold;
    }
    // first the ends and every other frequency of each run of unscreened ones; then the
    // rest, each screened again by the scalings its two searched neighbours found (a
    // tenth of a design interval away, they prove more) and searched only where those
    // prove too little
    let mut run_position = vec![0usize; dense.len()];
    for j in 1..dense.len() {
        if !screened[j - 1] {
            run_position[j] = run_position[j - 1] + 1;
        }
    }
    let inner = |j: usize| j > 0 && j + 1 < dense.len() && !screened[j - 1] && !screened[j + 1];
    let unscreened = || (0..dense.len()).filter(|&j| !screened[j]);
    let first: Vec<usize> = unscreened()
        .filter(|&j| !inner(j) || run_position[j] % 2 == 0)
        .collect();
    if first.is_empty() {
        return Ok(None);
    }
    let mut found = search(&first, mu)?;
    let mut at: Vec<Option<HeldScaling>> = vec![None; dense.len()];
    for (j, b) in &found {
        at[*j] = Some(HeldScaling::of(b, &model.structure));
    }
    let searched_at = |k: usize| at[k].as_ref().expect("a second-pass neighbour is searched");
    let second: Vec<usize> = unscreened()
        .filter(|&j| at[j].is_none())
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|j| Ok((!proves_below([searched_at(j - 1), searched_at(j + 1)], j)?).then_some(j)))
        .collect::<Result<Vec<Option<usize>>, SynthesisError>>()?
        .into_iter()
        .flatten()
        .collect();
    found.extend(search(&second, mu)?);
    let (j, b) = found
        .iter()
        .max_by(|a, b| a.1.upper.total_cmp(&b.1.upper))
        .expect("at least one search");
    Ok((b.upper > threshold).then_some(*j))
}

/// Replaces the D step's bound at every frequency where the K step's held scalings
/// (kept with the bounds they came from) prove less at the new x, and recomputes the peak.
fn keep_held(
    d: &mut SweepResult,
    held: &[(MuBounds, HeldScaling)],
    q: &[CMat],
    s: &BlockStructure,
) -> Result<(), SynthesisError> {
    if held.len() != q.len() {
        return Ok(());
    }
    for (k, (b0, h)) in held.iter().enumerate() {
        let beta = h.bound(&q[k])?.0.max(0.0).sqrt();
        if beta < d.bounds[k].upper {
            let b = &mut d.bounds[k];
            b.upper = beta;
            b.d = b0.d.clone();
            // G in the LMI's coordinates: G = Dᴴ G̃ D
            let g = h.D.adjoint() * &h.Gt * &h.D;
            b.g = b0.g.as_ref().map(|g0| crate::mu::GScalings {
                blocks: g0
                    .blocks
                    .iter()
                    .enumerate()
                    .map(|(i, blk)| {
                        let rows = s.q_rows(real_block_index(s, i));
                        Mat::from_fn(blk.nrows(), blk.ncols(), |a, c| {
                            g[(rows.start + a, rows.start + c)]
                        })
                    })
                    .collect(),
            });
            b.center = None;
            b.mixed_bound = true;
            // `status.upper` is that of the search that produced the scalings now proving
            // `upper`: the held ones came from b0's
            b.status.upper = b0.status.upper;
            b.status.upper_mixed = b0.status.upper_mixed;
        }
    }
    let k = (0..d.bounds.len())
        .max_by(|&a, &b| d.bounds[a].upper.total_cmp(&d.bounds[b].upper))
        .unwrap_or(0);
    d.peak = crate::mu::PeakInfo {
        grid_index: k,
        omega_rad_s: d.omega_rad_s[k],
        bounds: d.bounds[k].clone(),
        refined: false,
    };
    Ok(())
}

/// The structure index of the i-th real block.
fn real_block_index(s: &BlockStructure, i: usize) -> usize {
    (0..s.len())
        .filter(|&j| s.blocks()[j].is_real())
        .nth(i)
        .expect("a real block")
}

/// The held scaling of one frequency with G shrunk as far as the bound allows: the
/// smallest t ∈ [0, 1] (bisection, 12 steps) with h(Q(x); D, t·G) ≤ max(h(Q(x); D, G), level).
#[allow(clippy::too_many_arguments)]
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
    let with = |t: f64| HeldScaling {
        D: full.D.clone(),
        Dinv: full.Dinv.clone(),
        Gt: &full.Gt * faer::Scale(c64::new(t, 0.0)),
    };
    if with(0.0).bound(&Q)?.0 <= target {
        return Ok(with(0.0));
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..12 {
        let t = 0.5 * (lo + hi);
        if with(t).bound(&Q)?.0 <= target {
            hi = t;
        } else {
            lo = t;
        }
    }
    Ok(with(hi))
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The D–K iteration from `x0` (a nominally stabilizing point), calling `on_iteration`
/// after each D step.
pub fn dk_iteration(
    model: &DesignModel,
    structure: &TunableStructure,
    x0: &[f64],
    settings: &DkSettings,
    mut on_iteration: impl FnMut(&DkIteration),
) -> Result<DkResult, SynthesisError> {
    let start = Instant::now();
    let coords = structure.coordinates();
    let columns = model.column_ranges();
    let dc = settings.include_dc && !structure.has_integrator();
    let with_dc = |mut g: Vec<f64>| {
        if dc {
            g.insert(0, 0.0);
        }
        g
    };
    let mut grid = with_dc(log_grid(
        settings.omega_min_rad_s,
        settings.omega_max_rad_s,
        settings.grid_points,
    ));
    let mut log: Vec<DkIteration> = Vec::new();
    let mut x = x0.to_vec();
    let mut best: Option<(f64, Vec<f64>, SweepResult)> = None;
    let mut status = DkStatus::Converged;
    let mut k_total = 0;
    for round in 0..=settings.grid_growth_rounds {
        let plant = model.plant_on(structure, &grid)?;
        let mut warm: Option<SweepResult> = None;
        let mut held_last: Option<Vec<(MuBounds, HeldScaling)>> = None;
        let (mut partial, mut all_frequencies) = (false, false);
        let mut previous: Option<(Vec<f64>, SweepResult)> = None;
        let (mut step, mut k_iters, mut k_status) = (0.0, 0, None);
        let mut round_best = f64::INFINITY;
        for it in 0..=settings.max_iterations {
            // D step; where its search ends above what the K step's held scalings prove
            // at the new K, those scalings stand (both are certificates: the iteration's
            // figure never rises because a search stalled)
            let q = q_on_grid(&plant, structure, &x, &columns)?;
            let mut d = sweep_q(&grid, &q, &model.structure, &settings.mu, warm.as_ref())?;
            if let Some(h) = &held_last {
                keep_held(&mut d, h, &q, &model.structure)?;
            }
            let mut peak = d.peak.bounds.upper;
            let entry = DkIteration {
                k: k_total,
                mu_peak: peak,
                omega_peak: d.peak.omega_rad_s,
                step,
                grid_points: grid.len(),
                k_step_iterations: k_iters,
                k_step_status: k_status,
                time_s: start.elapsed().as_secs_f64(),
            };
            on_iteration(&entry);
            log.push(entry);
            k_total += 1;
            let improved = peak < round_best * (1.0 - settings.improvement_tolerance);
            if best.as_ref().is_none_or(|b| peak < b.0) {
                best = Some((peak, x.clone(), d.clone()));
            }
            if !improved {
                match (partial, previous.take()) {
                    // a K step on the near-peak frequencies only raised the peak elsewhere:
                    // back to where it started, and the step again on every frequency
                    (true, Some((xp, dp))) => {
                        x = xp;
                        d = dp;
                        peak = round_best;
                        all_frequencies = true;
                    }
                    _ => {
                        if round == 0 && it == 1 {
                            status = DkStatus::NoImprovement;
                        }
                        break;
                    }
                }
            }
            round_best = peak;
            if it == settings.max_iterations {
                status = DkStatus::MaxIterations;
                break;
            }
            // K step with the scalings held, on the active frequencies (all of them once
            // the near-peak ones alone have failed in this round)
            if settings.reoptimize {
                previous = None;
                partial = false;
                let objective = BoundObjective {
                    model,
                    structure,
                    plant: &plant,
                    columns: columns.clone(),
                    nominal_margin_rad_s: settings.nominal_margin_rad_s,
                    mu: settings.mu,
                    cache: std::sync::Mutex::new(
                        d.bounds
                            .iter()
                            .map(|b| (b.clone(), HeldScaling::of(b, &model.structure)))
                            .collect(),
                    ),
                    searches: Default::default(),
                };
                let map = BoxMap::new(&coords, &x);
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
                    &map.to_z(&x),
                    &settings.minimax,
                )?;
                let xn = map.to_x(&r.z).0;
                held_last = Some(objective.cache.into_inner().expect("the cache lock"));
                k_iters = r.iterations;
                k_status = Some(KStepStatus::Reoptimized(r.status));
                step = distance(&xn, &x);
                if step > 1e-8 {
                    x = xn;
                    warm = Some(d);
                    continue;
                }
                // stationary for the bound itself: the held scalings' step may still
                // find a way down where the envelope gradients are not the whole story
                all_frequencies = true;
            }
            let fraction = if all_frequencies {
                0.0
            } else {
                settings.active_fraction
            };
            let active: Vec<usize> = (0..grid.len())
                .filter(|&k| d.bounds[k].upper >= fraction * peak)
                .collect();
            partial = active.len() < grid.len();
            previous = Some((x.clone(), d.clone()));
            let kplant = plant.select(&active);
            // every design frequency holds the D step's D and the smallest multiple t·G
            // (t ∈ [0, 1]) whose bound at the current K stays below
            // max(its own D-step bound, (settings.quiet_level·peak)²): where real μ is
            // small only through a large G, the held bound with that G rises steeply as
            // soon as K moves, and would wall the K step in without being near the peak;
            // a smaller G gives a valid bound there that is less steep. Near the peak t = 1.
            let held: Vec<HeldScaling> = active
                .iter()
                .enumerate()
                .map(|(i, &k)| {
                    quiet_scaling(
                        &kplant,
                        i,
                        structure,
                        &x,
                        &columns,
                        &d.bounds[k],
                        &model.structure,
                        (settings.quiet_level * peak).powi(2),
                    )
                })
                .collect::<Result<_, _>>()?;
            let objective = HeldObjective {
                model,
                structure,
                plant: &kplant,
                held: &held,
                columns: columns.clone(),
                nominal_margin_rad_s: settings.nominal_margin_rad_s,
            };
            let map = BoxMap::new(&coords, &x);
            let (xn, r) = minimize_in_box(&map, &x, &settings.k_step, |x| {
                objective.evaluate(x).map(|(v, g, _)| (v, g))
            })?;
            held_last = Some(
                active
                    .iter()
                    .map(|&k| d.bounds[k].clone())
                    .zip(held.iter().cloned())
                    .collect::<Vec<_>>(),
            );
            k_iters = r.iterations;
            k_status = Some(KStepStatus::Held(r.status));
            step = distance(&xn, &x);
            x = xn;
            warm = Some(d);
        }
        let (peak, bx, _) = best.clone().expect("at least one D step");
        x = bx;
        if round == settings.grid_growth_rounds {
            break;
        }
        // the dense check: a peak between design points grows the grid there
        let dense = with_dc(log_grid(
            settings.omega_min_rad_s,
            settings.omega_max_rad_s,
            settings.grid_points * settings.dense_factor,
        ));
        let design_sweep = &best.as_ref().expect("at least one D step").2;
        let threshold = peak * (1.0 + settings.growth_threshold);
        let Some(k) = dense_peak_above(
            model,
            structure,
            &x,
            design_sweep,
            &dense,
            threshold,
            &settings.mu,
        )?
        else {
            break;
        };
        grid.extend_from_slice(&dense[k.saturating_sub(1)..=(k + 1).min(dense.len() - 1)]);
        grid.sort_by(|a, b| a.total_cmp(b));
        grid.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
        // the best point so far is judged again on the grown grid
        best = None;
    }
    let (mu_peak, x, sweep) = best.expect("at least one D step");
    Ok(DkResult {
        x,
        mu_peak,
        iterations: log,
        grid,
        status,
        sweep,
    })
}
