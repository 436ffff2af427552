//! Minimax SQP for φ(z) = max_k φ_k(z), the peak over design frequencies of a smooth
//! bound: the step of hinfstruct's nonsmooth descent (Apkarian & Noll) and of Polak's
//! outer approximations. At z, with the ε-active pieces A = {k : φ_k ≥ φ − ε|φ|}, the step
//! d solves the quadratic program
//!
//!   min_d  max_{k ∈ A} (φ_k + g_kᵀ d) + ½ dᵀ W⁻¹ d,
//!
//! through its dual over the simplex, max_λ Σ λ_k φ_k − ½ (Σ λ_k g_k)ᵀ W (Σ λ_k g_k),
//! d = −W Σ λ_k g_k. The predicted change θ = max_{k∈A}(φ_k + g_kᵀ d) − φ ≤ 0 measures
//! stationarity (θ = 0 exactly when 0 lies in the convex hull of the active gradients in
//! the metric W); a backtracking line search asks φ(z + t d) ≤ φ + c₁ t θ. W is the BFGS
//! inverse of the Hessian of the Lagrangian Σ λ_k φ_k, updated with the change of its
//! gradient over the step.
//!
//! - P. Apkarian, D. Noll, "Nonsmooth H∞ synthesis", IEEE TAC 51 (2006) 71–86.
//! - E. Polak, "Optimization: Algorithms and Consistent Approximations", Springer 1997,
//!   §2.5.

use crate::synthesis::optim::bfgs::update_inverse_hessian;
use crate::synthesis::optim::fista::{minimize_projected, Fista};
use crate::synthesis::optim::simplex::project_simplex;
use crate::synthesis::SynthesisError;
use serde::Serialize;

/// The metric W is updated only with a curvature pair whose cosine sᵀy/(‖s‖‖y‖) exceeds
/// this: across a kink of the max the Lagrangian's gradient can turn nearly orthogonal to
/// the step, and such a pair says nothing about curvature.
const MIN_CURVATURE_COSINE: f64 = 1e-12;
/// ... and only when the pieces present at both ends of the step carry more than this
/// share of the multipliers' weight: otherwise y is the gradient change of a different
/// Lagrangian.
const MIN_MATCHED_WEIGHT: f64 = 0.5;
/// `relative_decrease_tolerance` looks this many accepted steps back.
const STALL_WINDOW: usize = 5;
/// Steps at most of the dual QP's projected gradient: the active sets have a few pieces,
/// and it reaches its fixed point in far fewer; the cap only ends a cycling run.
const DUAL_QP_ITERATIONS: usize = 2000;
/// The dual QP has converged when a step moves λ by less than this (1-norm): λ is a set of
/// convex weights, and this is well below what changes the step d.
const DUAL_QP_FIXED_POINT: f64 = 1e-12;
/// The smallest Lipschitz constant the dual QP divides by (all active gradients zero).
const MIN_LIPSCHITZ: f64 = 1e-300;

/// One piece of the max at a point: its index (e.g. the design frequency), value and
/// gradient.
#[derive(Debug, Clone)]
pub struct Piece {
    pub index: usize,
    pub value: f64,
    pub gradient: Vec<f64>,
}

/// Settings of [`minimize_max`].
#[derive(Debug, Clone)]
pub struct MinimaxSettings {
    /// accepted steps at most (default 60)
    pub max_iterations: usize,
    /// pieces within this fraction of max(|φ|, 1) of the max are active (default 0.05)
    pub active_tolerance: f64,
    /// Armijo constant of the line search (default 0.1)
    pub c1: f64,
    /// halvings of the step before the search gives up (default 20)
    pub max_backtracks: usize,
    /// stop when the predicted decrease −θ is below this · max(1, |φ|) (default 1e-7)
    pub stationarity_tolerance: f64,
    /// stop when φ dropped by less than this, relative, over the last 5 steps
    /// (default 1e-4)
    pub relative_decrease_tolerance: f64,
}

impl MinimaxSettings {
    /// Checks every field; the error names the first invalid one.
    pub fn validate(&self) -> Result<(), SynthesisError> {
        let non_negative = [
            ("minimax.active_tolerance", self.active_tolerance),
            (
                "minimax.stationarity_tolerance",
                self.stationarity_tolerance,
            ),
            (
                "minimax.relative_decrease_tolerance",
                self.relative_decrease_tolerance,
            ),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SynthesisError::bad_setting(
                    name,
                    value,
                    "a finite number ≥ 0",
                ));
            }
        }
        if !(self.c1 > 0.0 && self.c1 < 1.0) {
            return Err(SynthesisError::bad_setting(
                "minimax.c1",
                self.c1,
                "0 < c1 < 1",
            ));
        }
        Ok(())
    }
}

impl Default for MinimaxSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            active_tolerance: 0.05,
            c1: 0.1,
            max_backtracks: 20,
            stationarity_tolerance: 1e-7,
            relative_decrease_tolerance: 1e-4,
        }
    }
}

/// Why [`minimize_max`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MinimaxStatus {
    /// the predicted decrease fell below the tolerance
    Stationary,
    /// φ stopped dropping
    Stalled,
    /// no step along d decreased φ enough
    LineSearchFailed,
    MaxIterations,
}

/// The result of [`minimize_max`].
#[derive(Debug, Clone)]
pub struct MinimaxResult {
    pub z: Vec<f64>,
    pub value: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub status: MinimaxStatus,
}

/// Minimizes max_k φ_k from z0. `pieces(z, tolerance)` returns the pieces at z whose value
/// is at least max − tolerance·max(|max|, 1) (the max among them), or `None` outside the domain
/// (φ = +∞); z0 must be inside it.
pub fn minimize_max(
    mut pieces: impl FnMut(&[f64], f64) -> Result<Option<Vec<Piece>>, SynthesisError>,
    z0: &[f64],
    settings: &MinimaxSettings,
) -> Result<MinimaxResult, SynthesisError> {
    settings.validate()?;
    let n = z0.len();
    let mut z = z0.to_vec();
    let mut evaluations = 1;
    let Some(mut active) = pieces(&z, settings.active_tolerance)? else {
        return Ok(MinimaxResult {
            z,
            value: f64::INFINITY,
            iterations: 0,
            evaluations,
            status: MinimaxStatus::LineSearchFailed,
        });
    };
    let mut phi = peak(&active);
    let mut w: Option<Vec<f64>> = None; // W, row-major n×n (None: a multiple of I)
    let mut w_scale = 1.0;
    let mut history = vec![phi];
    let mut status = MinimaxStatus::MaxIterations;
    let mut iterations = 0;
    while iterations < settings.max_iterations {
        let apply_w = |v: &[f64]| -> Vec<f64> {
            match &w {
                Some(m) => (0..n)
                    .map(|i| (0..n).map(|j| m[i * n + j] * v[j]).sum())
                    .collect(),
                None => v.iter().map(|x| w_scale * x).collect(),
            }
        };
        let wg: Vec<Vec<f64>> = active.iter().map(|p| apply_w(&p.gradient)).collect();
        let lambda = dual_simplex_qp(&active, &wg);
        let d: Vec<f64> = (0..n)
            .map(|i| -lambda.iter().zip(&wg).map(|(l, v)| l * v[i]).sum::<f64>())
            .collect();
        let theta = active
            .iter()
            .map(|p| p.value + dot(&p.gradient, &d))
            .fold(f64::NEG_INFINITY, f64::max)
            - phi;
        if -theta <= settings.stationarity_tolerance * phi.abs().max(1.0) {
            status = MinimaxStatus::Stationary;
            break;
        }
        // backtracking on φ(z + t d) ≤ φ + c₁ t θ
        let mut t = 1.0;
        let mut accepted = None;
        for _ in 0..=settings.max_backtracks {
            let zt: Vec<f64> = z.iter().zip(&d).map(|(a, b)| a + t * b).collect();
            evaluations += 1;
            if let Some(p) = pieces(&zt, settings.active_tolerance)? {
                let v = peak(&p);
                if v <= phi + settings.c1 * t * theta {
                    accepted = Some((zt, p, v));
                    break;
                }
            }
            t *= 0.5;
        }
        let Some((zn, new_active, v)) = accepted else {
            // the BFGS metric of a nonsmooth Lagrangian can grow badly scaled; once per
            // failure, the step again in the scaled identity it started from
            if w.is_some() {
                w = None;
                continue;
            }
            status = MinimaxStatus::LineSearchFailed;
            break;
        };
        // BFGS on W with the Lagrangian's gradient change over the pieces present at both
        // points, weighted by the multipliers
        let s: Vec<f64> = zn.iter().zip(&z).map(|(a, b)| a - b).collect();
        let mut y = vec![0.0; n];
        let mut matched = 0.0;
        for (p, l) in active.iter().zip(&lambda) {
            if let Some(q) = new_active.iter().find(|q| q.index == p.index) {
                for ((yi, qi), pi) in y.iter_mut().zip(&q.gradient).zip(&p.gradient) {
                    *yi += l * (qi - pi);
                }
                matched += l;
            }
        }
        let sy = dot(&s, &y);
        if matched > MIN_MATCHED_WEIGHT && sy > MIN_CURVATURE_COSINE * norm(&s) * norm(&y) {
            if w.is_none() {
                w_scale = sy / dot(&y, &y);
                let mut m = vec![0.0; n * n];
                for i in 0..n {
                    m[i * n + i] = w_scale;
                }
                w = Some(m);
            }
            update_inverse_hessian(w.as_mut().expect("set above"), &s, &y, sy);
        }
        z = zn;
        active = new_active;
        phi = v;
        iterations += 1;
        history.push(phi);
        if history.len() > STALL_WINDOW {
            let old = history[history.len() - 1 - STALL_WINDOW];
            if old - phi <= settings.relative_decrease_tolerance * old.abs() {
                status = MinimaxStatus::Stalled;
                break;
            }
        }
    }
    Ok(MinimaxResult {
        z,
        value: phi,
        iterations,
        evaluations,
        status,
    })
}

fn peak(p: &[Piece]) -> f64 {
    p.iter().map(|p| p.value).fold(f64::NEG_INFINITY, f64::max)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// The dual of the step's QP: min over the simplex of ½ λᵀ H λ − cᵀ λ with
/// H_kl = g_kᵀ W g_l and c_k = φ_k, by accelerated projected gradient (FISTA; the
/// active sets are small).
fn dual_simplex_qp(active: &[Piece], wg: &[Vec<f64>]) -> Vec<f64> {
    let m = active.len();
    if m == 1 {
        return vec![1.0];
    }
    let h: Vec<f64> = (0..m * m)
        .map(|kl| dot(&active[kl / m].gradient, &wg[kl % m]))
        .collect();
    let c: Vec<f64> = active.iter().map(|p| p.value).collect();
    let lipschitz = (0..m).map(|k| h[k * m + k]).sum::<f64>().max(MIN_LIPSCHITZ);
    minimize_projected(
        vec![1.0 / m as f64; m],
        &Fista {
            lipschitz,
            iterations: DUAL_QP_ITERATIONS,
            fixed_point_tolerance: Some(DUAL_QP_FIXED_POINT),
        },
        |y| {
            (0..m)
                .map(|k| (0..m).map(|l| h[k * m + l] * y[l]).sum::<f64>() - c[k])
                .collect()
        },
        project_simplex,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// max(|z₁ − 1| + …): the minimax of two planes and a bowl, solved by hand.
    #[test]
    fn minimizes_a_max_of_smooth_pieces_to_its_kink() {
        // φ1 = (z1 − 1)² + z2,  φ2 = (z1 − 1)² − z2,  φ3 = z1² + z2² − 4:
        // the min of max is at z = (1, 0) with value 0
        let f = |z: &[f64], tol: f64| -> Result<Option<Vec<Piece>>, SynthesisError> {
            let all = [
                ((z[0] - 1.0).powi(2) + z[1], vec![2.0 * (z[0] - 1.0), 1.0]),
                ((z[0] - 1.0).powi(2) - z[1], vec![2.0 * (z[0] - 1.0), -1.0]),
                (
                    z[0] * z[0] + z[1] * z[1] - 4.0,
                    vec![2.0 * z[0], 2.0 * z[1]],
                ),
            ];
            let m = all.iter().map(|a| a.0).fold(f64::NEG_INFINITY, f64::max);
            Ok(Some(
                all.iter()
                    .enumerate()
                    .filter(|(_, a)| a.0 >= m - tol * m.abs().max(1.0))
                    .map(|(i, a)| Piece {
                        index: i,
                        value: a.0,
                        gradient: a.1.clone(),
                    })
                    .collect(),
            ))
        };
        let r = minimize_max(
            f,
            &[-2.0, 1.5],
            &MinimaxSettings {
                max_iterations: 200,
                relative_decrease_tolerance: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.value.abs() < 1e-6, "{r:?}");
        assert!((r.z[0] - 1.0).abs() < 1e-3 && r.z[1].abs() < 1e-6, "{r:?}");
    }

    /// Two pieces: the dual over the simplex is one-dimensional, λ₁ = clip((‖b‖² − aᵀb +
    /// c₁ − c₂) / ‖a − b‖², 0, 1) by hand. A steep piece nearly opposed to a shallow one
    /// puts the optimum a hair inside the face λ₁ = 0, where momentum once carried the
    /// iteration onto the face and the fixed-point test stopped it there.
    #[test]
    fn dual_qp_of_two_pieces_matches_its_closed_form() {
        for (a, b, c1, c2) in [
            ([-25.408, 192.84], [4.408, 0.0], 1.031187, 1.031754),
            ([1.0, 2.0], [-3.0, 0.5], 0.2, 0.1),
            ([10.0, 0.0], [9.0, 0.1], 0.0, 0.5),
        ] {
            let pieces = [
                Piece {
                    index: 0,
                    value: c1,
                    gradient: a.to_vec(),
                },
                Piece {
                    index: 1,
                    value: c2,
                    gradient: b.to_vec(),
                },
            ];
            let l = dual_simplex_qp(&pieces, &[a.to_vec(), b.to_vec()]);
            let ab = dot(&a, &b);
            let amb = [a[0] - b[0], a[1] - b[1]];
            let want = ((dot(&b, &b) - ab + c1 - c2) / dot(&amb, &amb)).clamp(0.0, 1.0);
            assert!((l[0] - want).abs() < 1e-9, "{l:?} against λ₁ = {want}");
            assert!((l[0] + l[1] - 1.0).abs() < 1e-12);
        }
    }
}
