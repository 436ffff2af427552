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
use faer::linalg::solvers::{DenseSolveCore, PartialPivLu};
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

/// An LU factorization is singular when its smallest pivot is NaN or at most `tolerance`
/// times the matrix's largest entry (or 1, whichever is larger): the one test of a loop's
/// well-posedness, here and on the frequency response.
pub fn singular_pivot(min_pivot: f64, max_entry: f64, tolerance: f64) -> bool {
    min_pivot.is_nan() || min_pivot <= tolerance * max_entry.max(1.0)
}

/// The closed-loop matrix of `plant` with the feedback law `k` (y → u, same signals).
pub fn closed_loop_matrix(
    plant: &StateSpace,
    k: &ControllerRealization,
) -> Result<ClosedLoopMatrix, SynthesisError> {
    Ok(assemble(plant, k)?.0)
}

/// The closed loop with exogenous inputs r that enter at the feedback law's outputs,
/// [ẋ_k; u] = Θ [x_k; y] + E r (e.g. a tracking controller's references):
///
///   x̄' = A_cl x̄ + B̄ W r,   y = C_y x̄ + D W_u r,   W = (I − Θ D̄)⁻¹ E,
///
/// with C_y the y rows of (I − D̄ Θ)⁻¹ C̄ and W_u the u rows of W.
#[derive(Debug, Clone)]
pub struct ClosedLoopWithInputs {
    pub matrix: ClosedLoopMatrix,
    /// B̄ W, (n + n_k) × q
    pub B: RMat,
    /// y = C_y x̄ + D_y r: p × (n + n_k)
    pub C_y: RMat,
    /// p × q
    pub D_y: RMat,
    /// D̄ W, (n_k + p) × q: with [`Self::dbar_m`] the factors of the inputs' derivatives
    dbar_w: RMat,
    /// the y rows of D̄ (I − Θ D̄)⁻¹ = D · (u rows of (I − Θ D̄)⁻¹), p × (n_k + m)
    dbar_m: RMat,
}

/// The derivative of a [`ClosedLoopWithInputs`] along (∂Θ, ∂E).
#[derive(Debug, Clone)]
pub struct LoopDerivative {
    pub A: RMat,
    pub B: RMat,
    pub C_y: RMat,
    pub D_y: RMat,
}

impl ClosedLoopWithInputs {
    /// The derivative of (A_cl, B̄W, C_y, D_y) along a derivative ∂Θ of the feedback law and
    /// ∂E of the inputs' map. With M = (I − Θ D̄)⁻¹ (so ∂M = M ∂Θ D̄ M) and
    /// Z = ∂Θ D̄ W + ∂E:
    ///
    ///   ∂A_cl = left ∂Θ right,  ∂(B̄W) = left Z,  ∂C_y = [D̄ M]_y ∂Θ right,
    ///   ∂D_y = [D̄ M]_y Z.
    pub fn derivative(&self, d: &ControllerRealization, dE: &RMat) -> LoopDerivative {
        let t = theta(d);
        let Z: RMat = &t * &self.dbar_w + dE;
        let dm_t: RMat = &self.dbar_m * &t;
        LoopDerivative {
            A: &self.matrix.left * &t * &self.matrix.right,
            B: &self.matrix.left * &Z,
            C_y: &dm_t * &self.matrix.right,
            D_y: &self.dbar_m * &Z,
        }
    }
}

/// [`ClosedLoopWithInputs`] of `plant` with the feedback law `k` and the inputs `E`
/// ((n_k + m) × q, rows: the controller's state derivatives, then the plant inputs). Ill
/// posed where [`closed_loop_matrix`] is.
pub fn closed_loop_with_inputs(
    plant: &StateSpace,
    k: &ControllerRealization,
    E: &RMat,
) -> Result<ClosedLoopWithInputs, SynthesisError> {
    let (matrix, itd, bbar) = assemble(plant, k)?;
    let (p, nk) = (plant.n_outputs(), k.A.nrows());
    let W = itd.solve(E);
    let B: RMat = &bbar * &W;
    let C_y = Mat::from_fn(p, matrix.right.ncols(), |i, j| matrix.right[(nk + i, j)]);
    let W_u = Mat::from_fn(plant.n_inputs(), W.ncols(), |i, j| W[(nk + i, j)]);
    let D_y: RMat = plant.d() * &W_u;
    let dbar_w = Mat::from_fn(nk + p, W.ncols(), |i, j| {
        if i < nk {
            0.0
        } else {
            D_y[(i - nk, j)]
        }
    });
    // (I − Θ D̄)⁻¹'s u rows, then D times them
    let Minv = itd.solve(Mat::<f64>::identity(
        nk + plant.n_inputs(),
        nk + plant.n_inputs(),
    ));
    let M_u = Mat::from_fn(plant.n_inputs(), Minv.ncols(), |i, j| Minv[(nk + i, j)]);
    let dbar_m: RMat = plant.d() * &M_u;
    Ok(ClosedLoopWithInputs {
        matrix,
        B,
        C_y,
        D_y,
        dbar_w,
        dbar_m,
    })
}

/// A_cl with its factors, the LU of I − Θ D̄ and B̄; the one place the loop's
/// well-posedness is tested.
fn assemble(
    plant: &StateSpace,
    k: &ControllerRealization,
) -> Result<(ClosedLoopMatrix, PartialPivLu<f64>, RMat), SynthesisError> {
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
    if m > 0 && singular_pivot(umin, scale, ILL_POSED) {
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
    let itd = ITD.partial_piv_lu();
    let left = itd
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
    Ok((
        ClosedLoopMatrix {
            A: Acl,
            left,
            right,
        },
        itd,
        Bbar,
    ))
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

/// The eigenvalues λ_k of A_cl with the right eigenvectors V and the rows of V⁻¹, for
/// the derivatives ∂λ_k = w_k ∂A_cl v_k.
pub struct Eigen {
    pub lambda: Vec<c64>,
    V: Mat<c64>,
    W: Mat<c64>,
}

impl Eigen {
    pub fn of(A: &RMat) -> Result<Self, SynthesisError> {
        let N = A.nrows();
        let evd = A
            .eigen()
            .map_err(|_| crate::linalg::LinalgError::NoConvergence {
                what: "eigendecomposition",
                rows: N,
                cols: N,
            })?;
        let V = evd.U().to_owned();
        Ok(Self {
            lambda: (0..N).map(|k| evd.S()[k]).collect(),
            W: V.partial_piv_lu().inverse(),
            V,
        })
    }

    /// ∂λ_k along each feedback-law derivative ∂Θ (`thetas`, [`theta`] of each):
    /// (w_k · left) ∂Θ (right · v_k), and the condition number ‖w_k‖‖v_k‖.
    fn derivatives(&self, cl: &ClosedLoopMatrix, k: usize, thetas: &[RMat]) -> (Vec<c64>, f64) {
        let N = self.lambda.len();
        let cplx = |m: &RMat| Mat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0));
        let w = Mat::from_fn(1, N, |_, j| self.W[(k, j)]);
        let v = Mat::from_fn(N, 1, |i, _| self.V[(i, k)]);
        let wl = &w * &cplx(&cl.left);
        let rv = &cplx(&cl.right) * &v;
        let d = thetas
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
                s
            })
            .collect();
        let nw = (0..N).map(|j| w[(0, j)].norm_sqr()).sum::<f64>().sqrt();
        let nv = (0..N).map(|i| v[(i, 0)].norm_sqr()).sum::<f64>().sqrt();
        (d, nw * nv)
    }

    /// ∂λ_k of every eigenvalue along each feedback-law derivative.
    pub fn all_derivatives(
        &self,
        cl: &ClosedLoopMatrix,
        derivatives: &[ControllerRealization],
    ) -> Vec<Vec<c64>> {
        let thetas: Vec<RMat> = derivatives.iter().map(theta).collect();
        (0..self.lambda.len())
            .map(|k| self.derivatives(cl, k, &thetas).0)
            .collect()
    }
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
    let eig = Eigen::of(&cl.A)?;
    let lambda = eig.lambda.clone();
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
    let thetas: Vec<RMat> = derivatives.iter().map(theta).collect();
    let mut active = Vec::with_capacity(active_idx.len());
    for &k in &active_idx {
        let (d, condition) = eig.derivatives(cl, k, &thetas);
        active.push(ActiveEigenvalue {
            re: lambda[k].re,
            im: lambda[k].im.abs(),
            gradient: d.iter().map(|d| d.re).collect(),
            condition,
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
