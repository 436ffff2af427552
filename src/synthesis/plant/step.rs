//! Step responses of the tracked outputs: the closed loop of a plant ẋ = A x + B u,
//! y = C x + D u with the tunable controller, r a unit step on one tracked output (one
//! scale unit, scaled signals), e = r − y:
//!
//!   u = F (D_y C x + C_k x_k + D_r r),  F = (I − D_y D)⁻¹,
//!   ẋ = A x + B u,  ẋ_k = A_k x_k + B_y (C x + D u) + B_r r,
//!
//! sampled exactly for the constant r: x_{k+1} = Φ x_k + Γ with [Φ Γ; 0 1] the exponential
//! of [A_cl b; 0 0]·Δt (fast closed-loop poles, here near −500 rad/s, cost nothing).

#![allow(non_snake_case)]

use crate::linalg::RMat;
use crate::model::StateSpace;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::SynthesisError;
use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use serde::Serialize;

/// The response of every tracked output to a step on each tracked output's reference.
#[derive(Debug, Clone, Serialize)]
pub struct StepResponses {
    pub t_s: Vec<f64>,
    /// (tracked output, its response to a unit step on its own reference)
    pub outputs: Vec<(String, Vec<f64>)>,
}

/// e^M by scaling and squaring with a degree-16 Taylor polynomial (‖M/2^s‖₁ ≤ 1/2, where
/// the truncation error is below 1/17!·2⁻¹⁷, far under round-off).
fn expm(M: &RMat) -> RMat {
    let n = M.nrows();
    let norm = (0..n)
        .map(|j| (0..n).map(|i| M[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let A = M * faer::Scale(0.5f64.powi(s));
    let mut term: RMat = Mat::<f64>::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=16 {
        term = &term * &A * faer::Scale(1.0 / k as f64);
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

/// Step responses of `plant` (scaled signals) closed with the structure at x, from 0 to
/// `t_end_s` with `points` samples; None where the loop is ill posed.
pub fn step_responses(
    plant: &StateSpace,
    structure: &TunableStructure,
    x: &[f64],
    t_end_s: f64,
    points: usize,
) -> Result<Option<StepResponses>, SynthesisError> {
    let r = structure.realization(x)?;
    let f = structure.feedback_of(&r);
    let p = structure.n_outputs;
    let nt = structure.tracked.len();
    let (A, B, C, D) = (plant.a(), plant.b(), plant.c(), plant.d());
    let (n, m, nk) = (plant.n_states(), plant.n_inputs(), r.A.nrows());
    let Br = Mat::from_fn(nk, nt, |i, j| r.B[(i, p + j)]);
    let Dr = Mat::from_fn(m, nt, |i, j| r.D[(i, p + j)]);
    let IDD: RMat = Mat::<f64>::identity(m, m) - &f.D * D;
    let lu = IDD.partial_piv_lu();
    let F = lu.inverse();
    if !(0..m).all(|i| (0..m).all(|j| F[(i, j)].is_finite())) {
        return Ok(None);
    }
    // u = Ux x̄ + Ur r with x̄ = [x; x_k]
    let Ux = &F
        * &Mat::from_fn(m, n + nk, |i, j| {
            if j < n {
                (0..p).map(|l| f.D[(i, l)] * C[(l, j)]).sum::<f64>()
            } else {
                f.C[(i, j - n)]
            }
        });
    let Ur = &F * &Dr;
    let Cbar = Mat::from_fn(p, n + nk, |i, j| if j < n { C[(i, j)] } else { 0.0 });
    let Y_x: RMat = &Cbar + D * &Ux;
    let Y_r: RMat = D * &Ur;
    let N = n + nk;
    let Acl = Mat::from_fn(N, N, |i, j| {
        let bu = |row: usize| (0..m).map(|l| B[(row, l)] * Ux[(l, j)]).sum::<f64>();
        if i < n {
            (if j < n { A[(i, j)] } else { 0.0 }) + bu(i)
        } else {
            let k = i - n;
            (if j >= n { r.A[(k, j - n)] } else { 0.0 })
                + (0..p).map(|l| f.B[(k, l)] * Y_x[(l, j)]).sum::<f64>()
        }
    });
    let Bcl = Mat::from_fn(N, nt, |i, j| {
        if i < n {
            (0..m).map(|l| B[(i, l)] * Ur[(l, j)]).sum::<f64>()
        } else {
            let k = i - n;
            Br[(k, j)] + (0..p).map(|l| f.B[(k, l)] * Y_r[(l, j)]).sum::<f64>()
        }
    });
    let dt = t_end_s / (points.max(2) - 1) as f64;
    let mut outputs = Vec::with_capacity(nt);
    for (j, &t) in structure.tracked.iter().enumerate() {
        // x_{k+1} = Φ x_k + Γ for a constant r = 1: [Φ Γ; 0 1] = exp([A_cl b_j; 0 0] dt)
        let M = Mat::from_fn(N + 1, N + 1, |a, b| match (a < N, b < N) {
            (true, true) => Acl[(a, b)] * dt,
            (true, false) => Bcl[(a, j)] * dt,
            _ => 0.0,
        });
        let E = expm(&M);
        let mut xs = vec![0.0; N];
        let mut y = Vec::with_capacity(points);
        for _ in 0..points {
            let out = (0..N).map(|c| Y_x[(t, c)] * xs[c]).sum::<f64>() + Y_r[(t, j)];
            y.push(if out.is_finite() { out } else { f64::NAN });
            xs = (0..N)
                .map(|a| (0..N).map(|c| E[(a, c)] * xs[c]).sum::<f64>() + E[(a, N)])
                .collect();
        }
        outputs.push((structure.output_names[t].clone(), y));
    }
    let dt_out = dt;
    Ok(Some(StepResponses {
        t_s: (0..points).map(|k| k as f64 * dt_out).collect(),
        outputs,
    }))
}
