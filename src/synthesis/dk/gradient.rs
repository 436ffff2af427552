//! The derivative of the re-optimized mixed-μ bound, from the dual matrix of its LMI.
//!
//! At one frequency, μ̄²(x) = min over P = DᴴD and G of the largest λ with
//!
//!   F(P, G, λ; Q) = Qᴴ P Q + j(G Q − Qᴴ G) − λ P ⪯ 0,   Q = Q(jω, x).
//!
//! At the optimum the top eigenvalues of the normalized matrix H = D⁻ᴴ F D⁻¹ + λ I
//! coalesce, and the derivative is not that of one eigenvector: it is ⟨Z, ∂F/∂x⟩ with
//! the dual matrix Z = V W Vᴴ, V the eigenvectors of the top cluster (orthonormal) and W ⪰ 0,
//! tr W = 1, chosen so that Z is stationary for the scalings, ⟨Z, ∂F/∂P_E⟩ = 0 and
//! ⟨Z, ∂F/∂G_E⟩ = 0 for every direction E the structure allows (in V's coordinates,
//! U = D⁻¹ V, X = Q U: ∂F/∂P_E ↦ X_iᴴ E X_i − λ U_iᴴ E U_i on block i, ∂F/∂G_E ↦
//! j(U_iᴴ E X_i − X_iᴴ E U_i) on a real block). W is the least-squares solution of those
//! conditions over the spectraplex {W ⪰ 0, tr W = 1} (accelerated projected gradient);
//! with W = e₁e₁ᵀ it is the one-eigenvector envelope gradient, used instead where the
//! least-squares W does not halve that one's residual (the search's bound |G̃| ≤ γ can be
//! active, and its multipliers are not among these conditions). Then, with
//! ℓ_a = Lᴴ Dᴴ (N − j G̃) v_a and ρ_a = R·diag(columns)·D⁻¹ v_a,
//!
//!   ∂μ̄²/∂x_i = 2 Re Σ_ab W_ab ℓ_bᴴ (∂K/∂x_i) ρ_a.
//!
//! With the scalings held (h(Q; D, G̃) of [`HeldScaling`]) the derivative is that of the top
//! eigenvalue alone, W = 1 ([`bound_gradient`]).

#![allow(non_snake_case)]

use crate::linalg::{c64, CMat};
use crate::mu::scaling::HeldScaling;
use crate::mu::BlockStructure;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::optim::fista::{minimize_projected, Fista};
use crate::synthesis::optim::simplex::project_simplex;
use crate::synthesis::plant::generalized::ClosedLoopPoint;
use crate::synthesis::SynthesisError;
use faer::Mat;

/// Eigenvalues within this fraction of the top one (in absolute value) form the cluster.
const CLUSTER: f64 = 1e-2;
/// At most this many eigenvectors in the cluster.
const MAX_CLUSTER: usize = 6;
/// Iterations of the projected gradient for W.
const ITERATIONS: usize = 400;
/// The least-squares W replaces the one-eigenvector W = e₁e₁ᵀ only where it at least
/// multiplies that one's residual by this: a W that barely improves on it is no closer to
/// the optimum's dual matrix, and e₁e₁ᵀ is the gradient of a simple top eigenvalue.
const RESIDUAL_GAIN: f64 = 0.5;
/// A stationarity condition with a Frobenius norm at most this is left out (it is 0: a
/// block whose rows do not meet the top eigenvectors).
const NEGLIGIBLE_NORM: f64 = 1e-300;

/// The dual gradient; None where the structure is not square (a non-square full block
/// scales Q's two sides differently) or the eigendecomposition fails.
#[allow(clippy::too_many_arguments)]
pub fn dual_gradient(
    structure: &TunableStructure,
    blocks: &BlockStructure,
    omega_rad_s: f64,
    x: &[f64],
    columns: &[f64],
    hs: &HeldScaling,
    Q: &CMat,
    pt: &ClosedLoopPoint,
) -> Result<Option<Vec<f64>>, SynthesisError> {
    if (0..blocks.len()).any(|i| blocks.q_rows(i) != blocks.q_cols(i)) {
        return Ok(None);
    }
    let j = c64::new(0.0, 1.0);
    let (H, N) = hs.hermitian(Q);
    let n = N.nrows();
    let Ok(e) = H.self_adjoint_eigen(faer::Side::Lower) else {
        return Ok(None);
    };
    let lambda = e.S()[n - 1].re;
    let m = (0..n)
        .rev()
        .take(MAX_CLUSTER)
        .take_while(|&k| e.S()[k].re >= lambda - CLUSTER * lambda.abs())
        .count()
        .max(1);
    let V = Mat::from_fn(n, m, |r, c| e.U()[(r, n - 1 - c)]);
    let U = &hs.Dinv * &V;
    let X = Q * &U;

    // the stationarity conditions, each an m×m Hermitian matrix C with Re tr(W C) = 0
    let mut conditions: Vec<CMat> = Vec::new();
    for i in 0..blocks.len() {
        let rows = blocks.q_rows(i);
        let blk = blocks.blocks()[i];
        let Xi = X.subrows(rows.start, rows.len()).to_owned();
        let Ui = U.subrows(rows.start, rows.len()).to_owned();
        if !blk.is_scalar() {
            conditions.push(
                Xi.adjoint() * &Xi - (Ui.adjoint() * &Ui) * faer::Scale(c64::new(lambda, 0.0)),
            );
            continue;
        }
        for E in hermitian_basis(rows.len()) {
            let XE = Xi.adjoint() * &E;
            let UE = Ui.adjoint() * &E;
            conditions.push(&XE * &Xi - (&UE * &Ui) * faer::Scale(c64::new(lambda, 0.0)));
            if blk.is_real() {
                conditions.push((&UE * &Xi - &XE * &Ui) * faer::Scale(j));
            }
        }
    }
    let residual = |W: &CMat| -> f64 {
        conditions
            .iter()
            .map(|C| (re_trace_product(W, C) / C.norm_l2().max(NEGLIGIBLE_NORM)).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut W = spectraplex_least_squares(&conditions, m);
    let mut top = Mat::zeros(m, m);
    top[(0, 0)] = c64::new(1.0, 0.0);
    // where no W comes near stationarity (a bound |G̃| ≤ γ active in the search, whose
    // multipliers these conditions leave out), the top eigenvector alone
    if residual(&W) > RESIDUAL_GAIN * residual(&top) {
        W = top;
    }

    Ok(Some(envelope_gradient(
        structure,
        omega_rad_s,
        x,
        columns,
        hs,
        &N,
        &V,
        &W,
        pt,
    )?))
}

/// ∂/∂x of ⟨V W Vᴴ, H(Q(jω, x))⟩ with the scalings held: 2 Re Σ_ab W_ab ℓ_bᴴ ∂K ρ_a
/// (V: n×m orthonormal, W: m×m; with m = 1 and W = 1 the one-eigenvector envelope
/// gradient).
#[allow(clippy::too_many_arguments)]
pub fn envelope_gradient(
    structure: &TunableStructure,
    omega_rad_s: f64,
    x: &[f64],
    columns: &[f64],
    hs: &HeldScaling,
    N: &CMat,
    V: &CMat,
    W: &CMat,
    pt: &ClosedLoopPoint,
) -> Result<Vec<f64>, SynthesisError> {
    let j = c64::new(0.0, 1.0);
    let (n, m) = (V.nrows(), V.ncols());
    let U = &hs.Dinv * V;
    // ℓ_a = Lᴴ Dᴴ (N − j G̃) v_a, ρ_a = R·diag(columns)·D⁻¹ v_a
    let A = N * V - (&hs.Gt * V) * faer::Scale(j);
    let ell = pt.L.adjoint() * (hs.D.adjoint() * &A);
    let cu = Mat::from_fn(n, m, |r, c| U[(r, c)] * columns[r]);
    let rho = &pt.R * &cu;
    let mut g = vec![0.0; structure.n_coordinates()];
    for part in structure.response_derivatives(x, omega_rad_s)? {
        let mut s = c64::new(0.0, 0.0);
        for a in 0..m {
            for b in 0..m {
                let w = W[(a, b)];
                if w == c64::new(0.0, 0.0) {
                    continue;
                }
                let mut t = c64::new(0.0, 0.0);
                for (r, &i) in part.rows.iter().enumerate() {
                    for (c, &jj) in part.cols.iter().enumerate() {
                        t += ell[(i, b)].conj() * part.block[(r, c)] * rho[(jj, a)];
                    }
                }
                s += w * t;
            }
        }
        g[part.coordinate] = 2.0 * s.re;
    }
    Ok(g)
}

/// ∂h/∂x of h(Q(jω, x); D, G̃) with the scalings held (envelope theorem: with v the top
/// eigenvector and a = N v − j G̃ v, ∂h = 2 Re(aᴴ D ∂Q D⁻¹ v), ∂Q = L ∂K R·diag(columns)).
pub fn bound_gradient(
    structure: &TunableStructure,
    omega_rad_s: f64,
    x: &[f64],
    columns: &[f64],
    hs: &HeldScaling,
    Q: &CMat,
    pt: &ClosedLoopPoint,
) -> Result<Vec<f64>, SynthesisError> {
    let (_, v, N) = hs.bound(Q)?;
    let V = Mat::from_fn(v.len(), 1, |i, _| v[i]);
    let W = Mat::from_fn(1, 1, |_, _| c64::new(1.0, 0.0));
    envelope_gradient(structure, omega_rad_s, x, columns, hs, &N, &V, &W, pt)
}

/// An orthonormal basis (Frobenius) of the r×r Hermitian matrices.
fn hermitian_basis(r: usize) -> Vec<CMat> {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let mut out = Vec::with_capacity(r * r);
    for p in 0..r {
        out.push(Mat::from_fn(r, r, |a, b| {
            c64::new(if a == p && b == p { 1.0 } else { 0.0 }, 0.0)
        }));
        for q in p + 1..r {
            out.push(Mat::from_fn(r, r, |a, b| match (a, b) {
                _ if (a, b) == (p, q) || (a, b) == (q, p) => c64::new(h, 0.0),
                _ => c64::new(0.0, 0.0),
            }));
            out.push(Mat::from_fn(r, r, |a, b| match (a, b) {
                _ if (a, b) == (p, q) => c64::new(0.0, h),
                _ if (a, b) == (q, p) => c64::new(0.0, -h),
                _ => c64::new(0.0, 0.0),
            }));
        }
    }
    out
}

/// min Σ_j (Re tr(W C_j))² / ‖C_j‖² over W ⪰ 0, tr W = 1 (m×m), by accelerated projected
/// gradient from W = e₁e₁ᵀ (the top eigenvector alone).
fn spectraplex_least_squares(conditions: &[CMat], m: usize) -> CMat {
    let basis = hermitian_basis(m);
    let k = basis.len();
    // A[j][l] = Re tr(B_l C_j) / ‖C_j‖ (rows of negligible conditions dropped)
    let rows: Vec<Vec<f64>> = conditions
        .iter()
        .filter_map(|C| {
            let norm = C.norm_l2();
            (norm > NEGLIGIBLE_NORM).then(|| {
                basis
                    .iter()
                    .map(|B| re_trace_product(B, C) / norm)
                    .collect()
            })
        })
        .collect();
    let to_matrix = |w: &[f64]| -> CMat {
        let mut W = Mat::zeros(m, m);
        for (B, &wl) in basis.iter().zip(w) {
            W += B * faer::Scale(c64::new(wl, 0.0));
        }
        W
    };
    let to_vector = |W: &CMat| -> Vec<f64> {
        basis
            .iter()
            .map(|B| {
                let mut t = 0.0;
                for a in 0..m {
                    for b in 0..m {
                        t += (B[(a, b)].conj() * W[(a, b)]).re;
                    }
                }
                t
            })
            .collect()
    };
    let mut w = vec![0.0; k];
    w[0] = 1.0;
    if m == 1 || rows.is_empty() {
        return to_matrix(&w);
    }
    // step 1/L with L ≥ λ_max(AᵀA): the Frobenius norm² of A
    let lipschitz: f64 = rows
        .iter()
        .flatten()
        .map(|v| v * v)
        .sum::<f64>()
        .max(NEGLIGIBLE_NORM);
    let gradient = |y: &[f64]| -> Vec<f64> {
        let r: Vec<f64> = rows
            .iter()
            .map(|row| row.iter().zip(y).map(|(a, b)| a * b).sum())
            .collect();
        let mut grad = vec![0.0; k];
        for (row, ri) in rows.iter().zip(&r) {
            for (g, a) in grad.iter_mut().zip(row) {
                *g += a * ri;
            }
        }
        grad
    };
    let w = minimize_projected(
        w,
        &Fista {
            lipschitz,
            iterations: ITERATIONS,
            fixed_point_tolerance: None,
        },
        gradient,
        |z| to_vector(&project_spectraplex(&to_matrix(z))),
    );
    to_matrix(&w)
}

/// The Frobenius projection onto {W ⪰ 0, tr W = 1}: the eigenvalues projected onto the
/// simplex.
fn project_spectraplex(W: &CMat) -> CMat {
    let m = W.nrows();
    let Wh = Mat::from_fn(m, m, |a, b| (W[(a, b)] + W[(b, a)].conj()) * 0.5);
    let Ok(e) = Wh.self_adjoint_eigen(faer::Side::Lower) else {
        let mut I = Mat::zeros(m, m);
        for a in 0..m {
            I[(a, a)] = c64::new(1.0 / m as f64, 0.0);
        }
        return I;
    };
    let lam: Vec<f64> = (0..m).map(|i| e.S()[i].re).collect();
    let p = project_simplex(&lam);
    let mut out = Mat::zeros(m, m);
    for (i, &pi) in p.iter().enumerate() {
        if pi == 0.0 {
            continue;
        }
        for a in 0..m {
            for b in 0..m {
                out[(a, b)] += e.U()[(a, i)] * e.U()[(b, i)].conj() * pi;
            }
        }
    }
    out
}

/// Re tr(A B) of two m×m matrices, summed row by row of A.
fn re_trace_product(A: &CMat, B: &CMat) -> f64 {
    let m = A.nrows();
    let mut t = 0.0;
    for a in 0..m {
        for b in 0..m {
            t += (A[(a, b)] * B[(b, a)]).re;
        }
    }
    t
}
