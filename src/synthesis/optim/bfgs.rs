//! Minimization of nonsmooth, locally Lipschitz functions by BFGS with an inexact weak
//! Wolfe line search: the method of HIFOO and HANSO (Lewis & Overton).
//!
//! # Problem
//!
//! min f(x) over x ∈ ℝⁿ, unconstrained, where f is locally Lipschitz and differentiable
//! almost everywhere but typically not at its minimizers: a largest eigenvalue, a spectral
//! abscissa, a maximum over frequencies. The objective returns its value and one gradient;
//! where f is not differentiable any element of the Clarke subdifferential will do (the
//! gradient of one active piece). Bounds are the caller's business, through a change of
//! variables. Where f is undefined (an ill-posed loop) it may return +∞ or any non-finite
//! value; such points are never accepted.
//!
//! # Method
//!
//! BFGS on the inverse Hessian approximation H: the direction is d = −H g, the step t
//! satisfies the weak Wolfe conditions
//!
//! - f(x + t d) ≤ f(x) + c1 t gᵀd (Armijo: sufficient decrease),
//! - g(x + t d)ᵀd ≥ c2 gᵀd (weak curvature: the directional derivative has risen),
//!
//! with 0 < c1 < c2 < 1, and H is updated with s = t d and y = g(x + t d) − g(x). The weak
//! (not strong) curvature condition is what makes this work on nonsmooth functions: it
//! only asks the one-sided derivative to increase, which happens across a kink, and it
//! still guarantees sᵀy > 0, so H stays positive definite. The line search is the
//! bracketing/bisection scheme of Lewis & Overton: start at t = 1, keep an interval
//! [α, β] with α satisfying Armijo and β failing it (β = ∞ at first); a trial failing
//! Armijo (or returning a non-finite value) sets β = t, one failing curvature sets α = t;
//! the next trial is (α + β)/2 once β is finite and 2α before. On nonsmooth functions H
//! becomes very ill conditioned near a minimizer, and the method converges there, in
//! practice linearly, until rounding makes the line search fail.
//!
//! A failed search (the trial budget spent without a weak Wolfe point, or a direction
//! that is not one of descent) is retried once with H reset to its initial state, along
//! −H₀v where v is the minimum-norm element of the convex hull of the gradients at the
//! recent iterates and at the failed search's trials within the sampling radius: at a kink
//! the gradient of one piece need not give descent, but the trials next to x sample the
//! other active pieces, and −v is the gradient-sampling direction of that bundle. With no
//! such trial v = g, the plain reset to steepest descent. A second failure in a row ends
//! the run.
//!
//! # Stopping
//!
//! A gradient is no stationarity test at a kink (it never gets small), so, as in HANSO,
//! the measure is the norm of the minimum-norm element of the convex hull of the gradients
//! at the recent iterates within a sampling radius of the current one: an approximation of
//! the distance from 0 to the Clarke ε-subdifferential. The run stops when that falls
//! below a tolerance, when the step or (optionally) the decrease stalls, when f reaches a
//! target, when the line search fails twice in a row or when an iteration or evaluation
//! budget is spent. The result is always the best point evaluated. At a kink the measure
//! certifies x only to about the sampling radius: gradients from both sides of the kink
//! within that distance already combine to nearly 0.
//!
//! # References
//!
//! - A. S. Lewis, M. L. Overton, "Nonsmooth optimization via quasi-Newton methods",
//!   Mathematical Programming 141 (2013) 135–163.
//! - J. V. Burke, D. Henrion, A. S. Lewis, M. L. Overton, "HIFOO — a MATLAB package for
//!   fixed-order controller design and H∞ optimization", IFAC ROCOND 2006.
//! - P. Wolfe, "Finding the nearest point in a polytope", Mathematical Programming 11
//!   (1976) 128–149 (the minimum-norm point of [`min_norm_in_hull`]).

use std::collections::VecDeque;

use serde::Serialize;
use thiserror::Error;

/// What the objective returns at a point: the value and one gradient (any element of the
/// Clarke subdifferential where f is not differentiable, e.g. the gradient of one active
/// piece).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// f(x); +∞ (or any non-finite value) where f is undefined.
    pub value: f64,
    /// A gradient at x, of the same length as x (ignored where `value` is not finite).
    pub gradient: Vec<f64>,
}

/// Settings of [`minimize`]. Every field has a default ([`NonsmoothBfgsSettings::default`]), checked
/// by [`NonsmoothBfgsSettings::validate`].
#[derive(Debug, Clone)]
pub struct NonsmoothBfgsSettings {
    /// Maximum number of accepted steps (default 500).
    pub max_iterations: usize,
    /// Maximum number of objective evaluations, the one at x0 and those of the line
    /// searches included (default 5000; at least 1).
    pub max_evaluations: usize,
    /// Stop as soon as an evaluation has f ≤ target, even inside a line search (default
    /// `None`: no target).
    pub target: Option<f64>,
    /// Stop when the minimum-norm element of the convex hull of the recent gradients
    /// (those of the last `gradient_memory` iterates within `sampling_radius` of the
    /// current one) is shorter than this (default 1e-6; 0 turns the test off).
    pub stationarity_tolerance: f64,
    /// Iterates x_j enter the stationarity measure at x_k when ‖x_j − x_k‖ ≤ this
    /// (default 1e-4; 0 keeps only the current gradient, i.e. the test becomes ‖g‖).
    pub sampling_radius: f64,
    /// How many recent iterates (the current one included) the stationarity measure looks
    /// at (default 10; at least 1).
    pub gradient_memory: usize,
    /// Stop when an accepted step has ‖x_{k+1} − x_k‖ ≤ step_tolerance · max(1, ‖x_k‖)
    /// (default 1e-12).
    pub step_tolerance: f64,
    /// Stop when f decreased by less than this · max(1, |f|) over the last
    /// `stall_iterations` iterations (default 0.0: off).
    pub relative_decrease_tolerance: f64,
    /// The window of `relative_decrease_tolerance` (default 10; at least 1).
    pub stall_iterations: usize,
    /// Armijo constant c1 of the weak Wolfe conditions (default 1e-4; 0 < c1 < c2).
    pub c1: f64,
    /// Curvature constant c2 of the weak Wolfe conditions (default 0.5, as HIFOO;
    /// c1 < c2 < 1).
    pub c2: f64,
    /// Maximum number of evaluations in one line search (default 50; at least 1).
    pub max_line_search_steps: usize,
    /// H0 = scale · I, kept as is (default `None`: H0 = I for the first step, then replaced
    /// by (sᵀy / yᵀy) I just before the first BFGS update, and likewise after a reset).
    pub initial_inverse_hessian_scale: Option<f64>,
}

impl Default for NonsmoothBfgsSettings {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            max_evaluations: 5000,
            target: None,
            stationarity_tolerance: 1e-6,
            sampling_radius: 1e-4,
            gradient_memory: 10,
            step_tolerance: 1e-12,
            relative_decrease_tolerance: 0.0,
            stall_iterations: 10,
            c1: 1e-4,
            c2: 0.5,
            max_line_search_steps: 50,
            initial_inverse_hessian_scale: None,
        }
    }
}

impl NonsmoothBfgsSettings {
    /// Checks every field; the error names the first invalid one.
    pub fn validate(&self) -> Result<(), NonsmoothError> {
        fn invalid(field: &'static str, value: f64, valid: &'static str) -> NonsmoothError {
            NonsmoothError::InvalidSetting {
                field,
                value,
                valid,
            }
        }
        let at_least_one = [
            ("max_evaluations", self.max_evaluations),
            ("gradient_memory", self.gradient_memory),
            ("stall_iterations", self.stall_iterations),
            ("max_line_search_steps", self.max_line_search_steps),
        ];
        for (field, value) in at_least_one {
            if value == 0 {
                return Err(invalid(field, 0.0, "an integer ≥ 1"));
            }
        }
        if let Some(target) = self.target {
            if target.is_nan() {
                return Err(invalid("target", target, "a number (not NaN)"));
            }
        }
        let non_negative = [
            ("stationarity_tolerance", self.stationarity_tolerance),
            ("sampling_radius", self.sampling_radius),
            ("step_tolerance", self.step_tolerance),
            (
                "relative_decrease_tolerance",
                self.relative_decrease_tolerance,
            ),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(field, value, "a finite number ≥ 0"));
            }
        }
        if !(self.c1 > 0.0 && self.c1 < 1.0) {
            return Err(invalid("c1", self.c1, "0 < c1 < c2 < 1"));
        }
        if !(self.c2 > self.c1 && self.c2 < 1.0) {
            return Err(invalid("c2", self.c2, "0 < c1 < c2 < 1"));
        }
        if let Some(scale) = self.initial_inverse_hessian_scale {
            if !(scale.is_finite() && scale > 0.0) {
                return Err(invalid(
                    "initial_inverse_hessian_scale",
                    scale,
                    "a finite number > 0",
                ));
            }
        }
        Ok(())
    }
}

/// Why [`minimize`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BfgsStatus {
    /// An evaluation had f ≤ `target`.
    TargetReached,
    /// The stationarity measure fell below `stationarity_tolerance` (or there are no
    /// variables).
    Stationary,
    /// An accepted step was shorter than `step_tolerance` · max(1, ‖x‖).
    StepTooSmall,
    /// The decrease over `stall_iterations` iterations was below
    /// `relative_decrease_tolerance` · max(1, |f|).
    Stalled,
    /// No step satisfying the weak Wolfe conditions was found, also on the retry with H
    /// reset: usually rounding at a nonsmooth minimizer, or a gradient that does not match
    /// the function.
    LineSearchFailed,
    /// `max_iterations` steps were taken.
    MaxIterations,
    /// `max_evaluations` evaluations were spent.
    MaxEvaluations,
}

/// One accepted step, as passed to the callback of [`minimize_with`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationLog {
    /// Iteration number, 1 for the first accepted step.
    pub k: usize,
    /// f at the new iterate.
    pub value: f64,
    /// Length of the step, t‖d‖.
    pub step: f64,
    /// Evaluations spent so far (the one at x0 included).
    pub evaluations: usize,
    /// The stationarity measure at the new iterate.
    pub stationarity: f64,
}

/// Result of [`minimize`].
#[derive(Debug, Clone)]
pub struct Minimum {
    /// The best point evaluated (lowest finite value; the earliest on ties).
    pub x: Vec<f64>,
    /// f(x).
    pub value: f64,
    /// The gradient the objective returned at x.
    pub gradient: Vec<f64>,
    /// Why the run stopped.
    pub status: BfgsStatus,
    /// Accepted steps.
    pub iterations: usize,
    /// Objective evaluations, the one at x0 included.
    pub evaluations: usize,
    /// The stationarity measure at the last iterate (which is `x` except in rare cases
    /// where a rejected line-search trial was lower).
    pub stationarity: f64,
    /// Times H was reset to its initial state for a retry after a failed line search.
    pub hessian_resets: usize,
    /// One entry per accepted step.
    pub history: Vec<IterationLog>,
}

/// What [`minimize`] refuses to run on.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum NonsmoothError {
    /// A setting out of its range.
    #[error("invalid BFGS setting {field} = {value}: expected {valid}")]
    InvalidSetting {
        field: &'static str,
        value: f64,
        valid: &'static str,
    },
    /// f(x0) is not finite: there is no point to descend from.
    #[error("the objective is not finite at the starting point (f(x0) = {value})")]
    NonFiniteStart { value: f64 },
    /// The gradient at x0 has a non-finite entry while f(x0) is finite.
    #[error("the gradient at the starting point has a non-finite entry {index}")]
    NonFiniteStartGradient { index: usize },
    /// The objective returned a gradient of the wrong length.
    #[error("the objective returned a gradient of length {given}, expected {expected}")]
    GradientLength { given: usize, expected: usize },
}

/// Minimizes f from x0; see the module documentation for the method and [`NonsmoothBfgsSettings`]
/// for the stopping rules.
pub fn minimize(
    f: impl FnMut(&[f64]) -> Evaluation,
    x0: &[f64],
    settings: &NonsmoothBfgsSettings,
) -> Result<Minimum, NonsmoothError> {
    minimize_with(f, x0, settings, |_| {})
}

/// As [`minimize`], calling `on_iteration` after every accepted step (for progress and
/// logs); the calls see the same entries as [`Minimum::history`].
pub fn minimize_with(
    f: impl FnMut(&[f64]) -> Evaluation,
    x0: &[f64],
    settings: &NonsmoothBfgsSettings,
    mut on_iteration: impl FnMut(&IterationLog),
) -> Result<Minimum, NonsmoothError> {
    settings.validate()?;
    let n = x0.len();
    let mut objective = Objective {
        f,
        n,
        target: settings.target,
        evaluations: 0,
        best: None,
    };

    let start = objective.evaluate(x0)?;
    if !start.value.is_finite() {
        return Err(NonsmoothError::NonFiniteStart { value: start.value });
    }
    if let Some(index) = start.gradient.iter().position(|g| !g.is_finite()) {
        return Err(NonsmoothError::NonFiniteStartGradient { index });
    }

    let mut run = Run {
        settings,
        x: start.x,
        value: start.value,
        gradient: start.gradient,
        start_value: start.value,
        recent: VecDeque::with_capacity(settings.gradient_memory),
        iterations: 0,
        hessian_resets: 0,
        stationarity: 0.0,
        history: Vec::new(),
    };
    run.remember();
    run.stationarity = run.stationarity_measure();

    let status = if n == 0 {
        BfgsStatus::Stationary
    } else {
        run.iterate(&mut objective, &mut on_iteration)?
    };

    let best = objective
        .best
        .expect("x0 is finite, so some point is the best");
    Ok(Minimum {
        x: best.x,
        value: best.value,
        gradient: best.gradient,
        status,
        iterations: run.iterations,
        evaluations: objective.evaluations,
        stationarity: run.stationarity,
        hessian_resets: run.hessian_resets,
        history: run.history,
    })
}

/// The objective with its evaluation count and the best point seen.
struct Objective<F> {
    f: F,
    n: usize,
    target: Option<f64>,
    evaluations: usize,
    best: Option<Point>,
}

/// An evaluated point.
#[derive(Clone)]
struct Point {
    x: Vec<f64>,
    value: f64,
    gradient: Vec<f64>,
}

impl Point {
    /// Whether the line search may use it: a non-finite gradient with a finite value is as
    /// useless as a non-finite value.
    fn is_usable(&self) -> bool {
        self.value.is_finite() && self.gradient.iter().all(|g| g.is_finite())
    }
}

impl<F: FnMut(&[f64]) -> Evaluation> Objective<F> {
    fn evaluate(&mut self, x: &[f64]) -> Result<Point, NonsmoothError> {
        let Evaluation { value, gradient } = (self.f)(x);
        self.evaluations += 1;
        if gradient.len() != self.n {
            return Err(NonsmoothError::GradientLength {
                given: gradient.len(),
                expected: self.n,
            });
        }
        let point = Point {
            x: x.to_vec(),
            value,
            gradient,
        };
        if point.is_usable() && self.best.as_ref().is_none_or(|b| value < b.value) {
            self.best = Some(point.clone());
        }
        Ok(point)
    }

    fn reached_target(&self, point: &Point) -> bool {
        self.target
            .is_some_and(|target| point.is_usable() && point.value <= target)
    }
}

/// The state of one run between accepted steps.
struct Run<'a> {
    settings: &'a NonsmoothBfgsSettings,
    x: Vec<f64>,
    value: f64,
    gradient: Vec<f64>,
    /// f(x0), the reference of the first stall window.
    start_value: f64,
    /// (x_j, g_j) of the last `gradient_memory` iterates, newest last.
    recent: VecDeque<(Vec<f64>, Vec<f64>)>,
    iterations: usize,
    hessian_resets: usize,
    stationarity: f64,
    history: Vec<IterationLog>,
}

/// How a line search ended.
enum LineSearch {
    /// Both weak Wolfe conditions hold at x + t d.
    Wolfe(Point),
    /// A trial reached the target.
    Target(Point),
    /// The trial budget ran out: the last trial satisfying Armijo, if any, and every
    /// usable trial.
    Failed {
        armijo: Option<Point>,
        trials: Vec<Point>,
    },
    /// The evaluation budget ran out; the last trial satisfying Armijo, if any.
    Exhausted(Option<Point>),
}

/// The inverse Hessian approximation, n × n row-major, and the rule that rescales it.
struct InverseHessian {
    n: usize,
    h: Vec<f64>,
    /// Replace H by (sᵀy / yᵀy) I before the next update (after a start or a reset).
    rescale_pending: bool,
    /// Updates since the last start or reset: retrying a failed search from a fresh H
    /// that has not been updated would repeat it exactly.
    updates: usize,
    resets: usize,
}

impl InverseHessian {
    fn new(n: usize, settings: &NonsmoothBfgsSettings) -> Self {
        let mut h = Self {
            n,
            h: vec![0.0; n * n],
            rescale_pending: false,
            updates: 0,
            resets: 0,
        };
        h.reset(settings);
        h.resets = 0;
        h
    }

    fn reset(&mut self, settings: &NonsmoothBfgsSettings) {
        let scale = settings.initial_inverse_hessian_scale.unwrap_or(1.0);
        self.set_scaled_identity(scale);
        self.rescale_pending = settings.initial_inverse_hessian_scale.is_none();
        self.updates = 0;
        self.resets += 1;
    }

    fn set_scaled_identity(&mut self, scale: f64) {
        self.h.fill(0.0);
        for i in 0..self.n {
            self.h[i * self.n + i] = scale;
        }
    }

    /// d = −H g.
    fn direction(&self, g: &[f64], d: &mut [f64]) {
        for (i, di) in d.iter_mut().enumerate() {
            *di = -dot(&self.h[i * self.n..(i + 1) * self.n], g);
        }
    }

    /// The BFGS update ([`update_inverse_hessian`]), skipped unless sᵀy > 0, which keeps
    /// H positive definite.
    fn update(&mut self, s: &[f64], y: &[f64]) {
        let sy = dot(s, y);
        if !(sy > 0.0 && sy.is_finite()) {
            return;
        }
        if self.rescale_pending {
            let yy = dot(y, y);
            self.set_scaled_identity(sy / yy);
            self.rescale_pending = false;
        }
        if update_inverse_hessian(&mut self.h, s, y, sy) {
            self.updates += 1;
        }
    }
}

/// The BFGS update of an inverse Hessian approximation H (n × n, row-major) with the step
/// s and the gradient change y, sy = sᵀy > 0:
///
///   H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ,   ρ = 1/(sᵀy),
///
/// in place as H − ρ (s (Hy)ᵀ + (Hy) sᵀ) + (ρ² yᵀHy + ρ) s sᵀ. Returns false, with H
/// untouched, where ρ² yᵀHy + ρ overflows (sᵀy too small for the update to mean anything).
pub fn update_inverse_hessian(h: &mut [f64], s: &[f64], y: &[f64], sy: f64) -> bool {
    let n = s.len();
    let hy: Vec<f64> = (0..n).map(|i| dot(&h[i * n..(i + 1) * n], y)).collect();
    let rho = 1.0 / sy;
    let yhy = dot(y, &hy);
    let c = rho * rho * yhy + rho;
    if !c.is_finite() {
        return false;
    }
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] += c * s[i] * s[j] - rho * (s[i] * hy[j] + hy[i] * s[j]);
        }
    }
    true
}

impl Run<'_> {
    /// The BFGS loop from the current point; returns why it stopped.
    fn iterate<F: FnMut(&[f64]) -> Evaluation>(
        &mut self,
        objective: &mut Objective<F>,
        on_iteration: &mut impl FnMut(&IterationLog),
    ) -> Result<BfgsStatus, NonsmoothError> {
        let settings = self.settings;
        let n = self.x.len();
        if let Some(target) = settings.target {
            if self.value <= target {
                return Ok(BfgsStatus::TargetReached);
            }
        }
        let mut h = InverseHessian::new(n, settings);
        let mut d = vec![0.0; n];
        // After a failed search: the vector whose negative (times the reset H) is the one
        // retry's direction.
        let mut retry_from: Option<Vec<f64>> = None;
        let status = loop {
            if let Some(status) = self.budget_status(objective) {
                break status;
            }
            if self.stationarity <= settings.stationarity_tolerance {
                break BfgsStatus::Stationary;
            }
            let retrying = retry_from.is_some();
            h.direction(retry_from.as_deref().unwrap_or(&self.gradient), &mut d);
            retry_from = None;
            let gd = dot(&self.gradient, &d);
            // gᵀd ≥ 0 means H has lost positive definiteness to rounding: treat it as a
            // failed search, so that H is reset.
            let search = if gd < 0.0 && gd.is_finite() {
                self.line_search(objective, &d, gd)?
            } else {
                LineSearch::Failed {
                    armijo: None,
                    trials: Vec::new(),
                }
            };
            match search {
                LineSearch::Wolfe(point) => {
                    let s: Vec<f64> = point.x.iter().zip(&self.x).map(|(a, b)| a - b).collect();
                    let y: Vec<f64> = point
                        .gradient
                        .iter()
                        .zip(&self.gradient)
                        .map(|(a, b)| a - b)
                        .collect();
                    h.update(&s, &y);
                    if let Some(status) = self.accept(point, objective, on_iteration, true) {
                        break status;
                    }
                }
                LineSearch::Target(point) => {
                    self.accept(point, objective, on_iteration, false);
                    break BfgsStatus::TargetReached;
                }
                LineSearch::Exhausted(armijo) => {
                    if let Some(point) = armijo {
                        self.accept(point, objective, on_iteration, false);
                    }
                    break BfgsStatus::MaxEvaluations;
                }
                LineSearch::Failed { armijo, trials } => {
                    // The step to the last sufficient-decrease trial of a failed search is
                    // typically tiny (a bracket collapsed onto a kink) and says nothing
                    // about convergence, so the step-length rule is not applied to it.
                    let moved = armijo.is_some();
                    if let Some(point) = armijo {
                        if let Some(status) = self.accept(point, objective, on_iteration, false) {
                            break status;
                        }
                    }
                    if retrying {
                        break BfgsStatus::LineSearchFailed;
                    }
                    // A search fails mostly at a kink, where −g of one piece is barely a
                    // descent direction. The trials next to x carry the gradients of the
                    // other active pieces; the min-norm element v of their hull with the
                    // recent gradients is the steepest-descent direction of the sampled
                    // model (gradient sampling), and gᵀv ≥ ‖v‖² makes −v a descent
                    // direction for the Armijo test. With no trial near x, v = g.
                    let v = self.bundle_direction(&trials);
                    let length = norm(&v);
                    if length <= settings.stationarity_tolerance {
                        self.stationarity = self.stationarity.min(length);
                        break BfgsStatus::Stationary;
                    }
                    // The same direction from the same point with the same fresh H would
                    // repeat the search exactly.
                    if h.updates == 0 && !moved && v == self.gradient {
                        break BfgsStatus::LineSearchFailed;
                    }
                    h.reset(settings);
                    retry_from = Some(v);
                }
            }
        };
        self.hessian_resets = h.resets;
        Ok(status)
    }

    fn budget_status<F>(&self, objective: &Objective<F>) -> Option<BfgsStatus> {
        if self.iterations >= self.settings.max_iterations {
            Some(BfgsStatus::MaxIterations)
        } else if objective.evaluations >= self.settings.max_evaluations {
            Some(BfgsStatus::MaxEvaluations)
        } else {
            None
        }
    }

    /// Moves to `point`, logs the step and applies the stopping rules that look at it (the
    /// step-length rule only if `wolfe_step`).
    fn accept<F>(
        &mut self,
        point: Point,
        objective: &Objective<F>,
        on_iteration: &mut impl FnMut(&IterationLog),
        wolfe_step: bool,
    ) -> Option<BfgsStatus> {
        let settings = self.settings;
        let step = distance(&point.x, &self.x);
        let scale = norm(&self.x).max(1.0);
        self.x = point.x;
        self.value = point.value;
        self.gradient = point.gradient;
        self.iterations += 1;
        self.remember();
        self.stationarity = self.stationarity_measure();
        let log = IterationLog {
            k: self.iterations,
            value: self.value,
            step,
            evaluations: objective.evaluations,
            stationarity: self.stationarity,
        };
        on_iteration(&log);
        self.history.push(log);

        if self.stationarity <= settings.stationarity_tolerance {
            return Some(BfgsStatus::Stationary);
        }
        if wolfe_step && step <= settings.step_tolerance * scale {
            return Some(BfgsStatus::StepTooSmall);
        }
        let window = settings.stall_iterations;
        let k = self.iterations;
        if settings.relative_decrease_tolerance > 0.0 && k >= window {
            // history[j − 1] is iteration j; iteration 0 is x0.
            let before = if k == window {
                self.start_value
            } else {
                self.history[k - window - 1].value
            };
            let decrease = before - self.value;
            if decrease < settings.relative_decrease_tolerance * self.value.abs().max(1.0) {
                return Some(BfgsStatus::Stalled);
            }
        }
        None
    }

    fn remember(&mut self) {
        if self.recent.len() == self.settings.gradient_memory {
            self.recent.pop_front();
        }
        self.recent
            .push_back((self.x.clone(), self.gradient.clone()));
    }

    /// ‖min-norm element of conv{g_j : x_j recent, ‖x_j − x‖ ≤ radius}‖.
    fn stationarity_measure(&self) -> f64 {
        let near: Vec<Vec<f64>> = self
            .recent
            .iter()
            .filter(|(xj, _)| distance(xj, &self.x) <= self.settings.sampling_radius)
            .map(|(_, gj)| gj.clone())
            .collect();
        if near.len() <= 1 {
            return norm(&self.gradient);
        }
        min_norm_in_hull(&near).2
    }

    /// The min-norm element of the hull of the gradients at the recent iterates and at the
    /// `trials`, those within `sampling_radius` of x.
    fn bundle_direction(&self, trials: &[Point]) -> Vec<f64> {
        let radius = self.settings.sampling_radius;
        let near: Vec<Vec<f64>> = self
            .recent
            .iter()
            .map(|(xj, gj)| (xj, gj))
            .chain(trials.iter().map(|p| (&p.x, &p.gradient)))
            .filter(|(xj, _)| distance(xj, &self.x) <= radius)
            .map(|(_, gj)| gj.clone())
            .collect();
        if near.len() <= 1 {
            return self.gradient.clone();
        }
        min_norm_in_hull(&near).1
    }

    /// The weak Wolfe bracketing/bisection search along d from the current point, with
    /// gd = gᵀd < 0.
    fn line_search<F: FnMut(&[f64]) -> Evaluation>(
        &self,
        objective: &mut Objective<F>,
        d: &[f64],
        gd: f64,
    ) -> Result<LineSearch, NonsmoothError> {
        let settings = self.settings;
        let (c1, c2) = (settings.c1, settings.c2);
        let mut alpha = 0.0;
        let mut beta = f64::INFINITY;
        let mut t = 1.0;
        let mut armijo: Option<Point> = None;
        let mut trials = Vec::new();
        let mut x = vec![0.0; d.len()];
        for _ in 0..settings.max_line_search_steps {
            if objective.evaluations >= settings.max_evaluations {
                return Ok(LineSearch::Exhausted(armijo));
            }
            for ((xi, x0i), di) in x.iter_mut().zip(&self.x).zip(d) {
                *xi = x0i + t * di;
            }
            let point = objective.evaluate(&x)?;
            if objective.reached_target(&point) {
                return Ok(LineSearch::Target(point));
            }
            // A non-finite value (or gradient) fails Armijo: the search backtracks from it.
            if !point.is_usable() || point.value > self.value + c1 * t * gd {
                beta = t;
            } else if dot(&point.gradient, d) <= c2 * gd {
                alpha = t;
                armijo = Some(point.clone());
            } else {
                return Ok(LineSearch::Wolfe(point));
            }
            if point.is_usable() {
                trials.push(point);
            }
            t = if beta.is_finite() {
                0.5 * (alpha + beta)
            } else {
                2.0 * alpha
            };
        }
        Ok(LineSearch::Failed { armijo, trials })
    }
}

/// The minimum-norm element of the convex hull of `vectors`, by Wolfe's algorithm on their
/// Gram matrix (exact up to rounding, finitely many steps), returned as (weights on the
/// simplex, the vector Σ w_i v_i, its Euclidean norm). An empty list gives empty results
/// and norm 0.
///
/// # Panics
///
/// If the vectors do not all have the same length.
pub fn min_norm_in_hull(vectors: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>, f64) {
    let m = vectors.len();
    if m == 0 {
        return (Vec::new(), Vec::new(), 0.0);
    }
    let n = vectors[0].len();
    assert!(
        vectors.iter().all(|v| v.len() == n),
        "min_norm_in_hull: vectors of different lengths"
    );
    let weights = wolfe_min_norm(vectors);
    let mut point = vec![0.0; n];
    for (w, v) in weights.iter().zip(vectors) {
        if *w != 0.0 {
            for (p, vi) in point.iter_mut().zip(v) {
                *p += w * vi;
            }
        }
    }
    let length = norm(&point);
    (weights, point, length)
}

/// Wolfe's minimum-norm-point algorithm. Major cycle: the vertex most opposed to the
/// current point x joins the corral S unless it improves x by less than rounding. Minor
/// cycle: move x to the affine minimizer of S, or, if that lies outside conv S, as far as
/// possible towards it, dropping the vertices whose weight reaches 0.
fn wolfe_min_norm(vectors: &[Vec<f64>]) -> Vec<f64> {
    let m = vectors.len();
    let mut gram = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let q = dot(&vectors[i], &vectors[j]);
            gram[i * m + j] = q;
            gram[j * m + i] = q;
        }
    }
    let scale = (0..m).map(|i| gram[i * m + i]).fold(0.0, f64::max);
    let mut weights = vec![0.0; m];
    let first = (0..m)
        .min_by(|&a, &b| gram[a * m + a].total_cmp(&gram[b * m + b]))
        .expect("m > 0");
    weights[first] = 1.0;
    if !(scale > 0.0 && scale.is_finite()) {
        return weights;
    }
    // The affine minimizer is invariant under scaling all vectors, and a Gram matrix of
    // order 1 lets the pivot threshold below be absolute.
    for q in &mut gram {
        *q /= scale;
    }
    // Relative rounding level of ‖x‖² − xᵀv_j (scaled); Wolfe suggests ~1e-12.
    const IMPROVEMENT_TOLERANCE: f64 = 1e-13;
    const WEIGHT_FLOOR: f64 = 1e-15;

    let mut corral = vec![first];
    let mut w = vec![0.0; m];
    // Rounding can make a cycle end no better than it began; the best weights seen are
    // the answer then.
    let mut best = (f64::INFINITY, weights.clone());
    // Each major cycle lowers ‖x‖² strictly, and in exact arithmetic the corrals never
    // repeat; the cap only ends a run that rounding keeps cycling.
    for _ in 0..(MAJOR_CYCLES_PER_VECTOR * m + MAJOR_CYCLES_EXTRA) {
        // w_j = xᵀv_j for every j, and ‖x‖² = Σ_i λ_i w_i.
        for (j, wj) in w.iter_mut().enumerate() {
            *wj = corral.iter().map(|&i| weights[i] * gram[i * m + j]).sum();
        }
        let xx: f64 = corral.iter().map(|&i| weights[i] * w[i]).sum();
        if xx >= best.0 {
            break;
        }
        best = (xx, weights.clone());
        let entering = (0..m)
            .min_by(|&a, &b| w[a].total_cmp(&w[b]))
            .expect("m > 0");
        if xx - w[entering] <= IMPROVEMENT_TOLERANCE || corral.contains(&entering) {
            break;
        }
        corral.push(entering);
        loop {
            let Some(affine) = affine_minimizer(&gram, m, &corral) else {
                // Affinely dependent corral (rounding): the entering vertex, still at
                // weight 0, leaves and the next major cycle sees no progress.
                corral.pop();
                break;
            };
            if affine.iter().all(|&mu| mu > WEIGHT_FLOOR) {
                for (&i, &mu) in corral.iter().zip(&affine) {
                    weights[i] = mu;
                }
                break;
            }
            // Largest θ ∈ [0, 1] keeping (1 − θ) λ + θ μ ≥ 0.
            let mut theta: f64 = 1.0;
            for (&i, &mu) in corral.iter().zip(&affine) {
                if mu <= WEIGHT_FLOOR {
                    let gap = weights[i] - mu;
                    theta = theta.min(if gap > 0.0 { weights[i] / gap } else { 0.0 });
                }
            }
            let mut smallest = (f64::INFINITY, 0);
            for (k, (&i, &mu)) in corral.iter().zip(&affine).enumerate() {
                weights[i] = ((1.0 - theta) * weights[i] + theta * mu).max(0.0);
                if weights[i] < smallest.0 {
                    smallest = (weights[i], k);
                }
            }
            // At least the vertex that stopped the move leaves, so the minor cycle ends.
            weights[corral[smallest.1]] = 0.0;
            corral.remove(smallest.1);
            corral.retain(|&i| weights[i] > WEIGHT_FLOOR);
            for (i, wi) in weights.iter_mut().enumerate() {
                if !corral.contains(&i) {
                    *wi = 0.0;
                }
            }
            let total: f64 = corral.iter().map(|&i| weights[i]).sum();
            if total.is_nan() || total <= 0.0 {
                return best.1; // cannot happen in exact arithmetic
            }
            for &i in &corral {
                weights[i] /= total;
            }
            if corral.len() == 1 {
                break;
            }
        }
    }
    best.1
}

/// Wolfe's algorithm takes at most this many major cycles per vector of the hull, plus
/// [`MAJOR_CYCLES_EXTRA`].
const MAJOR_CYCLES_PER_VECTOR: usize = 10;
const MAJOR_CYCLES_EXTRA: usize = 50;
/// A pivot of the affine minimizer's system at most this (on the Gram matrix scaled to
/// order 1) means an affinely dependent corral, up to rounding.
const MIN_PIVOT: f64 = 1e-14;

/// The weights μ (Σ μ = 1) of the point of least norm in the affine hull of the corral:
/// the solution of [Q_S 1; 1ᵀ 0] [μ; ν] = [0; 1], or `None` if that is singular.
fn affine_minimizer(gram: &[f64], m: usize, corral: &[usize]) -> Option<Vec<f64>> {
    let k = corral.len();
    let size = k + 1;
    let mut a = vec![0.0; size * (size + 1)];
    let cols = size + 1;
    for (r, &i) in corral.iter().enumerate() {
        for (c, &j) in corral.iter().enumerate() {
            a[r * cols + c] = gram[i * m + j];
        }
        a[r * cols + k] = 1.0;
        a[k * cols + r] = 1.0;
    }
    a[k * cols + size] = 1.0;
    // Gaussian elimination with partial pivoting on the augmented matrix.
    for col in 0..size {
        let pivot_row = (col..size)
            .max_by(|&p, &q| a[p * cols + col].abs().total_cmp(&a[q * cols + col].abs()))
            .expect("non-empty range");
        if a[pivot_row * cols + col].abs() <= MIN_PIVOT {
            return None;
        }
        if pivot_row != col {
            for c in 0..cols {
                a.swap(pivot_row * cols + c, col * cols + c);
            }
        }
        let pivot = a[col * cols + col];
        for r in (col + 1)..size {
            let factor = a[r * cols + col] / pivot;
            if factor != 0.0 {
                for c in col..cols {
                    a[r * cols + c] -= factor * a[col * cols + c];
                }
            }
        }
    }
    let mut solution = vec![0.0; size];
    for r in (0..size).rev() {
        let mut v = a[r * cols + size];
        for c in (r + 1)..size {
            v -= a[r * cols + c] * solution[c];
        }
        solution[r] = v / a[r * cols + r];
    }
    solution.truncate(k);
    solution.iter().all(|v| v.is_finite()).then_some(solution)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}
