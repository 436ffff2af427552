//! Q22(s) as a state-space model: the closed loop from the uncertainty inputs d to the
//! uncertainty outputs z of the LFT P ([`super::lft`]) under a state-space feedback law
//! u = K_u(s) y (ẋ_k = A_k x_k + B_k y, u = C_k x_k + D_k y; K_u = −K of
//! [`super::q22`], the form of the synthesis' feedback realization). The frequency
//! response of the result is Q22 = P22 − P21 [I + K P11]⁻¹ K P12 of [`super::q22`] at every
//! ω; the μ certificate over the whole axis needs it as (A, B, C, D).
//!
//! With the interconnection
//!
//!   ẋ = A x + B u + U1 d,  y = C x + D u + U2 d,  z = V1ᵀ x + V2ᵀ u + D22 d,
//!
//! the algebraic loop y = C x + D (C_k x_k + D_k y) + U2 d gives y = E (C x + D C_k x_k + U2 d)
//! with E = (I − D D_k)⁻¹, then u = D_k E C x + F C_k x_k + D_k E U2 d with
//! F = I + D_k E D, and
//!
//!   A_Q = [ A + B D_k E C    B F C_k            ]   B_Q = [ U1 + B D_k E U2 ]
//!         [ B_k E C          A_k + B_k E D C_k  ]         [ B_k E U2        ]
//!
//!   C_Q = [ V1ᵀ + V2ᵀ D_k E C    V2ᵀ F C_k ],   D_Q = D22 + V2ᵀ D_k E U2.
//!
//! The states are the plant's, then the controller's. Q = Q22·R (the parameter ranges on
//! its columns, [`super::analysis`]) is `q22.scaled(range, ones)`.

#![allow(non_snake_case)]

use faer::linalg::solvers::Solve;
use faer::Mat;

use super::{LftModel, UncertaintyError};
use crate::linalg::RMat;
use crate::model::StateSpace;
use crate::mu::{Block, BlockStructure};

/// Smallest |pivot| of I − D D_k, relative to its largest entry, below which the loop is
/// taken as not well posed (the same test as the frequency-domain Q22's return difference).
const SINGULAR: f64 = 1e-13;

/// Q22(s) of `lft` closed by the feedback law `feedback` (inputs: the plant's outputs y,
/// outputs: the plant's inputs u, u = K_u(s) y), in the LFT's signals.
pub fn q22_realization(
    lft: &LftModel,
    feedback: &StateSpace,
) -> Result<StateSpace, UncertaintyError> {
    let g = &lft.nominal;
    let (n, m, p) = (g.n_states(), g.n_inputs(), g.n_outputs());
    if feedback.n_inputs() != p || feedback.n_outputs() != m {
        return Err(UncertaintyError::GainDimension {
            which: "K",
            rows: feedback.n_outputs(),
            cols: feedback.n_inputs(),
            expected_rows: m,
            expected_cols: p,
            omega_rad_s: 0.0,
        });
    }
    let (A, B, C, D) = (g.a(), g.b(), g.c(), g.d());
    let (Ak, Bk, Ck, Dk) = (feedback.a(), feedback.b(), feedback.c(), feedback.d());
    let nk = feedback.n_states();
    let V1t = lft.V1.transpose().to_owned();
    let V2t = lft.V2.transpose().to_owned();
    // E = (I − D D_k)⁻¹, applied by solves
    let loop_matrix: RMat = Mat::<f64>::identity(p, p) - D * Dk;
    let lu = loop_matrix.partial_piv_lu();
    let scale = loop_matrix.norm_max().max(f64::MIN_POSITIVE);
    let u_diag = lu.U().diagonal();
    if (0..p).any(|i| u_diag[i].abs().is_nan() || u_diag[i].abs() <= SINGULAR * scale) {
        return Err(UncertaintyError::IllPosedLoop);
    }
    let EC = lu.solve(C);
    let EDCk = lu.solve(D * Ck);
    let EU2 = lu.solve(&lft.U2);
    let DkEC: RMat = Dk * &EC;
    let DkEU2: RMat = Dk * &EU2;
    // F C_k = C_k + D_k E D C_k
    let FCk: RMat = Ck + Dk * &EDCk;
    let Aq = Mat::from_fn(n + nk, n + nk, |i, j| match (i < n, j < n) {
        (true, true) => A[(i, j)] + (0..m).map(|l| B[(i, l)] * DkEC[(l, j)]).sum::<f64>(),
        (true, false) => (0..m).map(|l| B[(i, l)] * FCk[(l, j - n)]).sum::<f64>(),
        (false, true) => (0..p).map(|l| Bk[(i - n, l)] * EC[(l, j)]).sum::<f64>(),
        (false, false) => {
            Ak[(i - n, j - n)]
                + (0..p)
                    .map(|l| Bk[(i - n, l)] * EDCk[(l, j - n)])
                    .sum::<f64>()
        }
    });
    let kd = lft.U1.ncols();
    let Bq = Mat::from_fn(n + nk, kd, |i, j| {
        if i < n {
            lft.U1[(i, j)] + (0..m).map(|l| B[(i, l)] * DkEU2[(l, j)]).sum::<f64>()
        } else {
            (0..p).map(|l| Bk[(i - n, l)] * EU2[(l, j)]).sum::<f64>()
        }
    });
    let Cq = Mat::from_fn(kd, n + nk, |i, j| {
        if j < n {
            V1t[(i, j)] + (0..m).map(|l| V2t[(i, l)] * DkEC[(l, j)]).sum::<f64>()
        } else {
            (0..m).map(|l| V2t[(i, l)] * FCk[(l, j - n)]).sum::<f64>()
        }
    });
    let Dq = Mat::from_fn(kd, kd, |i, j| {
        lft.D22[(i, j)] + (0..m).map(|l| V2t[(i, l)] * DkEU2[(l, j)]).sum::<f64>()
    });
    Ok(StateSpace::new(Aq, Bq, Cq, Dq)?)
}

/// Q22's μ structure on `lft` (one repeated real scalar δ̃_i I_{k_i} per parameter with a
/// block, in block order) and R's column ranges (range_i repeated k_i times): with
/// δ_i = range_i·δ̃_i, μ(Q22·R) < 1 is robust stability on the whole box.
pub fn q22_structure(
    lft: &LftModel,
    parameters: &[crate::model::Parameter],
) -> Result<(BlockStructure, Vec<f64>), UncertaintyError> {
    let used: Vec<_> = lft.blocks.iter().filter(|b| b.size > 0).collect();
    let structure = BlockStructure::new(
        used.iter()
            .map(|b| Block::RealScalar { repeat: b.size })
            .collect(),
    )?;
    let ranges = used
        .iter()
        .flat_map(|b| std::iter::repeat_n(parameters[b.parameter].range, b.size))
        .collect();
    Ok((structure, ranges))
}

/// The static law u = −K y as a state space without states (the form [`q22_realization`]
/// takes).
pub fn static_law(k: &RMat) -> Result<StateSpace, UncertaintyError> {
    Ok(StateSpace::new(
        RMat::zeros(0, 0),
        RMat::zeros(0, k.ncols()),
        RMat::zeros(k.nrows(), 0),
        -k,
    )?)
}

/// Q22(s)·R of `lft` under `feedback` ([`q22_realization`], columns scaled by the ranges of
/// [`q22_structure`]), with its structure: the closed loop the axis certificate takes.
pub fn q22_scaled_realization(
    lft: &LftModel,
    parameters: &[crate::model::Parameter],
    feedback: &StateSpace,
) -> Result<(StateSpace, BlockStructure), UncertaintyError> {
    let (structure, ranges) = q22_structure(lft, parameters)?;
    let q = q22_realization(lft, feedback)?.scaled(&ranges, &vec![1.0; ranges.len()])?;
    Ok((q, structure))
}
