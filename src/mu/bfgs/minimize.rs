//! BFGS with a weak Wolfe line search for the nonsmooth convex-like objectives of the D and
//! D–G upper bounds (σ̄ and λ_max are not differentiable where the top value is multiple).
//! Lewis & Overton's observation that BFGS with an inexact weak-Wolfe search still
//! converges on such functions (linearly, to the nonsmooth minimiser) is what we rely on;
//! termination is therefore by stalled decrease or a failed line search, not only by a small
//! gradient.

use crate::linalg::kernels::dot;
use crate::mu::{MuError, SolveStatus};

/// Stopping rules of the BFGS minimiser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfgsSettings {
    /// Maximum BFGS iterations (default 200).
    pub max_iter: usize,
    /// Stop when the objective decreased by less than this in `stall_iters` consecutive
    /// iterations (default 1e-10; the objective is ln σ̄, so this is relative in σ̄).
    pub f_tol: f64,
    /// Number of consecutive small decreases that count as converged (default 3).
    pub stall_iters: usize,
    /// Converged when ‖∇f‖∞ falls below this (default 1e-9; only reached at smooth minima).
    pub g_tol: f64,
    /// Maximum trial steps per line search (default 40).
    pub max_line_search: usize,
    /// Largest ‖step‖∞ tried first (default 1.0: a factor e on a scaling).
    pub max_step: f64,
    /// Parameters are confined to |x_i| ≤ max_abs (default 30, i.e. scalings within
    /// e^±30): where the infimum is approached only as D → ∞ (μ = 0 of a nilpotent Q) the
    /// search stops at this box instead of overflowing.
    pub max_abs: f64,
}

impl Default for BfgsSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            f_tol: 1e-10,
            stall_iters: 3,
            g_tol: 1e-9,
            max_line_search: 40,
            max_step: 1.0,
            max_abs: 30.0,
        }
    }
}

impl BfgsSettings {
    pub fn validate(&self, field: &'static str) -> Result<(), MuError> {
        let bad = |reason: &str| MuError::Settings {
            field,
            reason: reason.to_string(),
        };
        if self.max_iter == 0 {
            return Err(bad("max_iter must be at least 1"));
        }
        if !(self.f_tol.is_finite() && self.f_tol >= 0.0) {
            return Err(bad("f_tol must be finite and ≥ 0"));
        }
        if !(self.g_tol.is_finite() && self.g_tol >= 0.0) {
            return Err(bad("g_tol must be finite and ≥ 0"));
        }
        if self.stall_iters == 0 || self.max_line_search == 0 {
            return Err(bad("stall_iters and max_line_search must be at least 1"));
        }
        if !(self.max_abs.is_finite() && self.max_abs > 0.0) {
            return Err(bad("max_abs must be finite and > 0"));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return Err(bad("max_step must be finite and > 0"));
        }
        Ok(())
    }
}

pub(crate) struct BfgsResult {
    pub x: Vec<f64>,
    pub f: f64,
    pub iterations: usize,
    pub status: SolveStatus,
}

/// Minimise `f` from `x0`. `f(x, g)` returns f(x) and writes ∇f(x) into g. `stop_below`:
/// stop as soon as f falls below it (used when any value below is as good, e.g. a D–G
/// objective that has become negative).
pub(crate) fn minimize<F>(
    mut f: F,
    x0: Vec<f64>,
    s: &BfgsSettings,
    stop_below: f64,
) -> Result<BfgsResult, MuError>
where
    F: FnMut(&[f64], &mut [f64]) -> Result<f64, MuError>,
{
    let n = x0.len();
    let max_abs = s.max_abs;
    let mut f = move |x: &[f64], g: &mut [f64]| -> Result<f64, MuError> {
        if x.iter().any(|v| v.is_nan() || v.abs() > max_abs) {
            g.iter_mut().for_each(|v| *v = 0.0);
            return Ok(f64::INFINITY);
        }
        f(x, g)
    };
    let mut x: Vec<f64> = x0.iter().map(|v| v.clamp(-max_abs, max_abs)).collect();
    let mut g = vec![0.0; n];
    let mut fx = f(&x, &mut g)?;
    if n == 0 {
        return Ok(BfgsResult {
            x,
            f: fx,
            iterations: 0,
            status: SolveStatus::Converged,
        });
    }
    // inverse Hessian approximation, dense row-major
    let mut h = vec![0.0; n * n];
    let reset = |h: &mut Vec<f64>| {
        h.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n {
            h[i * n + i] = 1.0;
        }
    };
    reset(&mut h);
    let mut fresh = true;
    let mut stall = 0;
    let mut status = SolveStatus::IterationLimit;
    let mut it = 0;
    let mut xt = vec![0.0; n];
    let mut gt = vec![0.0; n];
    let mut d = vec![0.0; n];
    while it < s.max_iter {
        it += 1;
        if fx < stop_below {
            status = SolveStatus::Converged;
            break;
        }
        let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if gmax <= s.g_tol {
            status = SolveStatus::Converged;
            break;
        }
        for i in 0..n {
            d[i] = -(0..n).map(|j| h[i * n + j] * g[j]).sum::<f64>();
        }
        let mut slope = dot(&g, &d);
        if slope.is_nan() || slope >= 0.0 {
            // H lost positive definiteness through round-off: steepest descent
            reset(&mut h);
            for i in 0..n {
                d[i] = -g[i];
            }
            slope = dot(&g, &d);
            fresh = true;
        }
        let dmax = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut t = if dmax > s.max_step || fresh {
            (s.max_step / dmax).min(1.0)
        } else {
            1.0
        };
        // weak Wolfe bracketing (Lewis–Overton)
        let (c1, c2) = (1e-4, 0.9);
        let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
        let mut accepted = false;
        let mut best: Option<(f64, f64)> = None; // (f, t) of the best decreasing trial
        let mut ft = fx;
        for _ in 0..s.max_line_search {
            for i in 0..n {
                xt[i] = x[i] + t * d[i];
            }
            ft = f(&xt, &mut gt)?;
            if ft < fx && best.is_none_or(|(bf, _)| ft < bf) {
                best = Some((ft, t));
            }
            if !ft.is_finite() || ft > fx + c1 * t * slope {
                hi = t;
            } else if dot(&gt, &d) < c2 * slope {
                lo = t;
            } else {
                accepted = true;
                break;
            }
            t = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * lo
            };
            if hi.is_finite() && (hi - lo) <= 1e-14 * hi.max(1e-300) {
                break;
            }
        }
        if !accepted {
            match best {
                Some((_, tb)) => {
                    t = tb;
                    for i in 0..n {
                        xt[i] = x[i] + t * d[i];
                    }
                    ft = f(&xt, &mut gt)?;
                }
                None => {
                    if fresh {
                        // even steepest descent cannot decrease f: a (nonsmooth) minimum
                        status = SolveStatus::Converged;
                        break;
                    }
                    reset(&mut h);
                    fresh = true;
                    continue;
                }
            }
        }
        let decrease = fx - ft;
        // BFGS update with s = t d, y = gt − g
        let sv: Vec<f64> = d.iter().map(|v| t * v).collect();
        let yv: Vec<f64> = gt.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&sv, &yv);
        if sy > 1e-300 && accepted {
            if fresh {
                // Shanno–Phua initial scaling
                let yy = dot(&yv, &yv);
                let sc = sy / yy;
                for i in 0..n {
                    for j in 0..n {
                        h[i * n + j] = if i == j { sc } else { 0.0 };
                    }
                }
            }
            let rho = 1.0 / sy;
            let hy: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| h[i * n + j] * yv[j]).sum())
                .collect();
            let yhy = dot(&yv, &hy);
            for i in 0..n {
                for j in 0..n {
                    h[i * n + j] += -rho * (sv[i] * hy[j] + hy[i] * sv[j])
                        + (rho * rho * yhy + rho) * sv[i] * sv[j];
                }
            }
            fresh = false;
        }
        x.copy_from_slice(&xt);
        g.copy_from_slice(&gt);
        fx = ft;
        if decrease <= s.f_tol * fx.abs().max(1.0) {
            stall += 1;
            if stall >= s.stall_iters {
                status = SolveStatus::Converged;
                break;
            }
        } else {
            stall = 0;
        }
    }
    Ok(BfgsResult {
        x,
        f: fx,
        iterations: it,
        status,
    })
}
