//! The nominal closed loop of the plant ẋ = A x + B u, y = C x + D u with the feedback
//! law ẋ_k = A_k x_k + B_k y, u = C_k x_k + D_k y, written as a lower LFT of the
//! augmented plant with the static "controller" Θ = [A_k B_k; C_k D_k]:
//!
//!   A_cl = Ā + B̄ (I − Θ D̄)⁻¹ Θ C̄,   Ā = diag(A, 0),  B̄ = [0 B; I 0],
//!   C̄ = [0 I; C 0],  D̄ = [0 0; 0 D],
//!
//! so that ∂A_cl = B̄ (I − Θ D̄)⁻¹ ∂Θ (I − D̄ Θ)⁻¹ C̄ in closed form. The spectral abscissa
//! α(x) = max_k Re λ_k(A_cl(x)) is the stabilization objective; where the rightmost
//! eigenvalue λ_k is simple, ∂λ_k = w_k ∂A_cl v_k with v_k its right eigenvector and w_k
//! the k-th row of V⁻¹ (so w_k v_k = 1). Where several eigenvalues share the largest real
//! part, α is not differentiable: [`Abscissa`] lists every active eigenvalue with its
//! gradient (one of each conjugate pair), whose convex hull is the subdifferential the
//! optimizer's stationarity test needs, and the condition number ‖w_k‖‖v_k‖ says where an
//! eigenvalue is close to defective (where α is not even Lipschitz).

#![allow(non_snake_case)]

use crate::linalg::{c64, RMat};
use crate::model::StateSpace;
use crate::synthesis::controller::structure::ControllerRealization;
use crate::synthesis::SynthesisError;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::Solve;
use faer::Mat;
use serde::Serialize;

/// Relative pivot size of I − D_k D below which the loop counts as ill posed.
const ILL_POSED: f64 = 1e-10;

/// Eigenvalues whose real part is within this (relative to max(1, |α|)) of the abscissa
/// count as active.
pub const ACTIVE_TOLERANCE: f64 = 1e-6;

/// A_cl with the factors of its derivative: ∂A_cl = left · ∂Θ · right.
#[derive(Debug, Clone)]
pub struct ClosedLoopMatrix {
    pub A: RMat,
    /// B̄ (I − Θ D̄)⁻¹, (n + n_k) × (n_k + m)
    pub left: RMat,
    /// (I − D̄ Θ)⁻¹ C̄, (n_k + p) × (n + n_k)
    pub right: RMat,
}

impl ClosedLoopMatrix {
    /// ∂A_cl for a derivative ∂Θ = (∂A_k, ∂B_k, ∂C_k, ∂D_k) of the feedback law.
    pub fn derivative(&self, d: &ControllerRealization) -> RMat {
        let t = theta(d);
        &self.left * &t * &self.right
    }
}

fn theta(k: &ControllerRealization) -> RMat {
    let (nk, m, p) = (k.A.nrows(), k.C.nrows(), k.B.ncols());
    Mat::from_fn(nk + m, nk + p, |i, j| match (i < nk, j < nk) {
        (true, true) => k.A[(i, j)],
        (true, false) => k.B[(i, j - nk)],
        (false, true) => k.C[(i - nk, j)],
        (false, false) => k.D[(i - nk, j - nk)],
    })
}

fn singular(lu_diag_min: f64, scale: f64) -> bool {
    lu_diag_min.is_nan() || lu_diag_min <= ILL_POSED * scale.max(1.0)
}

/// The closed-loop matrix of `plant` with the feedback law `k` (y → u, same signals).
pub fn closed_loop_matrix(
    plant: &StateSpace,
    k: &ControllerRealization,
) -> Result<ClosedLoopMatrix, SynthesisError> {
    let (A, B, C, D) = (plant.a(), plant.b(), plant.c(), plant.d());
    let (n, m, p, nk) = (
        plant.n_states(),
        plant.n_inputs(),
        plant.n_outputs(),
        k.A.nrows(),
    );
    // well-posedness: I − D_k D
    let idd = Mat::from_fn(m, m, |i, j| {
        (if i == j { 1.0 } else { 0.0 }) - (0..p).map(|l| k.D[(i, l)] * D[(l, j)]).sum::<f64>()
    });
    let scale = (0..m)
        .flat_map(|i| (0..m).map(move |j| (i, j)))
        .map(|(i, j)| idd[(i, j)].abs())
        .fold(0.0, f64::max);
    let lu = idd.partial_piv_lu();
    let umin = (0..m)
        .map(|i| lu.U()[(i, i)].abs())
        .fold(f64::INFINITY, f64::min);
    if m > 0 && singular(umin, scale) {
        return Err(SynthesisError::IllPosedLoop);
    }
    let T = theta(k);
    let Dbar = Mat::from_fn(nk + p, nk + m, |i, j| {
        if i >= nk && j >= nk {
            D[(i - nk, j - nk)]
        } else {
            0.0
        }
    });
    let Bbar = Mat::from_fn(n + nk, nk + m, |i, j| match (i < n, j < nk) {
        (true, false) => B[(i, j - nk)],
        (false, true) if i - n == j => 1.0,
        _ => 0.0,
    });
    let Cbar = Mat::from_fn(nk + p, n + nk, |i, j| match (i < nk, j < n) {
        (true, false) if j - n == i => 1.0,
        (false, true) => C[(i - nk, j)],
        _ => 0.0,
    });
    let eye = |q: usize| Mat::<f64>::identity(q, q);
    let ITD: RMat = eye(nk + m) - &T * &Dbar;
    let IDT: RMat = eye(nk + p) - &Dbar * &T;
    // left = B̄ (I − Θ D̄)⁻¹: solve (I − Θ D̄)ᵀ leftᵀ = B̄ᵀ
    let left = ITD
        .partial_piv_lu()
        .solve_transpose(Bbar.transpose().to_owned())
        .transpose()
        .to_owned();
    let right = IDT.partial_piv_lu().solve(&Cbar);
    let Abar = Mat::from_fn(
        n + nk,
        n + nk,
        |i, j| {
            if i < n && j < n {
                A[(i, j)]
            } else {
                0.0
            }
        },
    );
    let Acl: RMat = &Abar + &left * &T * &Cbar;
    if !(0..Acl.ncols()).all(|j| (0..Acl.nrows()).all(|i| Acl[(i, j)].is_finite())) {
        return Err(SynthesisError::IllPosedLoop);
    }
    Ok(ClosedLoopMatrix {
        A: Acl,
        left,
        right,
    })
}

/// One eigenvalue at the abscissa, with the gradient of its real part.
#[derive(Debug, Clone, Serialize)]
pub struct ActiveEigenvalue {
    pub re: f64,
    pub im: f64,
    /// ∂ Re λ / ∂x_i over the derivatives given
    pub gradient: Vec<f64>,
    /// ‖w‖ ‖v‖ with w v = 1 (1 for a normal matrix; large near a defective eigenvalue)
    pub condition: f64,
}

/// The spectral abscissa of A_cl with the gradients of its active eigenvalues.
#[derive(Debug, Clone, Serialize)]
pub struct Abscissa {
    /// α = max Re λ
    pub value: f64,
    /// one gradient of α: that of the rightmost eigenvalue (an element of the Clarke
    /// subdifferential; the gradient where α is differentiable)
    pub gradient: Vec<f64>,
    /// the eigenvalues with Re λ ≥ α − ACTIVE_TOLERANCE·max(1, |α|), one per conjugate pair
    pub active: Vec<ActiveEigenvalue>,
    /// all eigenvalues of A_cl
    #[serde(skip)]
    pub eigenvalues: Vec<c64>,
}

/// α(A_cl) and its gradient with respect to the feedback-law derivatives `derivatives`
/// (one per coordinate; empty for the value alone).
pub fn abscissa(
    cl: &ClosedLoopMatrix,
    derivatives: &[ControllerRealization],
) -> Result<Abscissa, SynthesisError> {
    let N = cl.A.nrows();
    if N == 0 {
        return Ok(Abscissa {
            value: f64::NEG_INFINITY,
            gradient: vec![0.0; derivatives.len()],
            active: Vec::new(),
            eigenvalues: Vec::new(),
        });
    }
    let evd =
        cl.A.eigen()
            .map_err(|_| crate::linalg::LinalgError::NoConvergence {
                what: "eigendecomposition",
                rows: N,
                cols: N,
            })?;
    let lambda: Vec<c64> = (0..N).map(|k| evd.S()[k]).collect();
    let V = evd.U().to_owned();
    let value = lambda
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = ACTIVE_TOLERANCE * value.abs().max(1.0);
    let mut active_idx: Vec<usize> = (0..N)
        .filter(|&k| lambda[k].re >= value - tol && lambda[k].im >= -tol)
        .collect();
    // rightmost first
    active_idx.sort_by(|&a, &b| lambda[b].re.total_cmp(&lambda[a].re));
    let Winv = V.partial_piv_lu().inverse();
    // w_k left, v_k right; ∂λ = (w_k · left) ∂Θ (right · v_k)
    let cplx = |m: &RMat| Mat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0));
    let (left, right) = (cplx(&cl.left), cplx(&cl.right));
    let thetas: Vec<RMat> = derivatives.iter().map(theta).collect();
    let mut active = Vec::with_capacity(active_idx.len());
    for &k in &active_idx {
        let w = Mat::from_fn(1, N, |_, j| Winv[(k, j)]);
        let v = Mat::from_fn(N, 1, |i, _| V[(i, k)]);
        let wl = &w * &left;
        let rv = &right * &v;
        let gradient = thetas
            .iter()
            .map(|t| {
                let mut s = c64::new(0.0, 0.0);
                for i in 0..t.nrows() {
                    for j in 0..t.ncols() {
                        if t[(i, j)] != 0.0 {
                            s += wl[(0, i)] * t[(i, j)] * rv[(j, 0)];
                        }
                    }
                }
                s.re
            })
            .collect();
        let nw = (0..N).map(|j| w[(0, j)].norm_sqr()).sum::<f64>().sqrt();
        let nv = (0..N).map(|i| v[(i, 0)].norm_sqr()).sum::<f64>().sqrt();
        active.push(ActiveEigenvalue {
            re: lambda[k].re,
            im: lambda[k].im.abs(),
            gradient,
            condition: nw * nv,
        });
    }
    let gradient = active
        .first()
        .map(|a| a.gradient.clone())
        .unwrap_or_else(|| vec![0.0; derivatives.len()]);
    if !value.is_finite() || gradient.iter().any(|g| !g.is_finite()) {
        return Err(SynthesisError::Linalg(
            crate::linalg::LinalgError::NoConvergence {
                what: "eigenvectors",
                rows: N,
                cols: N,
            },
        ));
    }
    Ok(Abscissa {
        value,
        gradient,
        active,
        eigenvalues: lambda,
    })
}
