//! Step responses of the tracked outputs: the closed loop of a plant ẋ = A x + B u,
//! y = C x + D u with the tunable controller, r a unit step on one tracked output (one
//! scale unit, scaled signals), e = r − y. The references enter at the controller's
//! outputs beside its feedback law Θ, [ẋ_k; u] = Θ [x_k; y] + [B_r; D_r] r, so the loop is
//! the nominal A_cl of [`crate::synthesis::plant::poles`] with its input and output maps
//! ([`closed_loop_with_inputs`]: one A_cl, one test of well-posedness, for the poles and
//! the responses), sampled exactly for the constant r: x_{k+1} = Φ x_k + Γ with [Φ Γ; 0 1]
//! the exponential of [A_cl b; 0 0]·Δt (fast closed-loop poles, here near −500 rad/s,
//! cost nothing).

#![allow(non_snake_case)]

use crate::linalg::RMat;
use crate::model::StateSpace;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::poles::{closed_loop_with_inputs, ClosedLoopWithInputs};
use crate::synthesis::SynthesisError;
use faer::Mat;
use serde::Serialize;

/// The response of every tracked output to a step on each tracked output's reference.
#[derive(Debug, Clone, Serialize)]
pub struct StepResponses {
    pub t_s: Vec<f64>,
    /// (tracked output, its response to a unit step on its own reference)
    pub outputs: Vec<(String, Vec<f64>)>,
}

/// e^M is computed on M/2^s with ‖M/2^s‖₁ at most this…
const EXPM_NORM: f64 = 0.5;
/// …by a Taylor polynomial of this degree, whose truncation error there is below
/// 1/17!·2⁻¹⁷, far under round-off.
const EXPM_DEGREE: usize = 16;

/// e^M by scaling and squaring: on M/2^s with ‖M/2^s‖₁ ≤ 0.5, a Taylor polynomial of degree
/// 16 (truncation far under round-off), squared s times.
pub fn expm(M: &RMat) -> RMat {
    let n = M.nrows();
    let norm = (0..n)
        .map(|j| (0..n).map(|i| M[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > EXPM_NORM {
        (norm / EXPM_NORM).log2().ceil() as i32
    } else {
        0
    };
    let A = M * faer::Scale(0.5f64.powi(s));
    let mut term: RMat = Mat::<f64>::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=EXPM_DEGREE {
        term = &term * &A * faer::Scale(1.0 / k as f64);
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

/// The closed loop of `plant` with the structure's realization `r` (K_v, [`TunableStructure::realization`])
/// and the references r as its inputs, one column per tracked output; None where the loop
/// is ill posed.
pub fn reference_loop(
    plant: &StateSpace,
    structure: &TunableStructure,
    r: &crate::synthesis::controller::structure::ControllerRealization,
) -> Result<Option<ClosedLoopWithInputs>, SynthesisError> {
    let f = structure.feedback_of(r);
    let E = reference_map(structure, r, plant.n_inputs());
    match closed_loop_with_inputs(plant, &f, &E) {
        Ok(cl) => Ok(Some(cl)),
        Err(SynthesisError::IllPosedLoop) => Ok(None),
        Err(e) => Err(e),
    }
}

/// E of [`reference_loop`]: [ẋ_k; u] = Θ [x_k; y] + [B_r; D_r] r, the realization's reference
/// columns ((n_k + m) × n_tracked; linear in the realization, so also of its derivatives).
pub fn reference_map(
    structure: &TunableStructure,
    r: &crate::synthesis::controller::structure::ControllerRealization,
    n_inputs: usize,
) -> RMat {
    let p = structure.n_outputs;
    let nk = r.A.nrows();
    Mat::from_fn(nk + n_inputs, structure.tracked.len(), |i, j| {
        if i < nk {
            r.B[(i, p + j)]
        } else {
            r.D[(i - nk, p + j)]
        }
    })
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
    let Some(cl) = reference_loop(plant, structure, &r)? else {
        return Ok(None);
    };
    let nt = structure.tracked.len();
    let (Acl, Bcl, Y_x, Y_r) = (&cl.matrix.A, &cl.B, &cl.C_y, &cl.D_y);
    let N = Acl.nrows();
    let dt = t_end_s / (points.max(2) - 1) as f64;
    let mut outputs = Vec::with_capacity(nt);
    for (j, &t) in structure.tracked.iter().enumerate() {
        // x_{k+1} = Φ x_k + Γ for a constant r = 1: [Φ Γ; 0 1] = exp([A_cl b_j; 0 0] dt)
        let M = Mat::from_fn(N + 1, N + 1, |a, b| match (a < N, b < N) {
            (true, true) => Acl[(a, b)] * dt,
            (true, false) => Bcl[(a, j)] * dt,
            _ => 0.0,
        });
        let step = expm(&M);
        let mut xs = vec![0.0; N];
        let mut y = Vec::with_capacity(points);
        for _ in 0..points {
            let out = (0..N).map(|c| Y_x[(t, c)] * xs[c]).sum::<f64>() + Y_r[(t, j)];
            y.push(if out.is_finite() { out } else { f64::NAN });
            xs = (0..N)
                .map(|a| (0..N).map(|c| step[(a, c)] * xs[c]).sum::<f64>() + step[(a, N)])
                .collect();
        }
        outputs.push((structure.output_names[t].clone(), y));
    }
    Ok(Some(StepResponses {
        t_s: (0..points).map(|k| k as f64 * dt).collect(),
        outputs,
    }))
}
